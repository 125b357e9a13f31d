"""The result set, rerun at the current commit, and every results table written from the run's own files.

    .venv/bin/python -m benchmarks.results --out docs/results.md [--workers 2] [--bench-seeds 5] [--speed-objects 30]

It runs, in one go and resumably (rerun the same command after a stop; episodes of other simulator code are
never mixed in):
- the headline: the default cell (GraspVDN) and the analytic baseline, 30 objects, on the report seeds 300-304,
  beside the old stop-and-go cycle on the same seeds (the cycle table);
- the bench suite (`binpick bench`, seeds 1000-1004, or its first `--bench-seeds`) for both proposers;
- the physics speed ratios (`benchmarks/physics_speed.py`'s variants, seed 0), one episode at a time with
  nothing else running, since they are wall-clock ratios.

A 30-object episode takes about a minute of one core here (benchmarks/speed.py); the head of results.md says
how long the set took.

It writes docs/results.md (its head gives the command as run), the result files behind it under records/results/
(the episode rows, both bench.json and the speed runs), and the README's headline table between its markers.
tests/benchmarks/test_results.py checks that the README's figures are those of records/results/headline.json.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from binpick.core.errors import script_main
from binpick.experiments import outdir, provenance
from binpick.experiments.aggregate import by_config, pooled_success
from binpick.experiments.bench import SEEDS as BENCH_SEEDS
from binpick.experiments.bench import (
    compare_table,
    format_interval,
    machine,
    proposer_settings,
    run_bench,
    spec_for,
    summarise,
    t_interval,
)
from binpick.experiments.sweep import SweepSpec, load_rows, run_sweep
from binpick.observe.metrics import PHASES

ROOT = Path(__file__).resolve().parent.parent

REPORT_SEEDS = list(range(300, 305))
# The headline is on the held-out objects (issue 45): parts GraspVDN never saw in training.
HELD_OUT = "scene.object_set=random_test"
HEADLINE = {"graspvdn": [HELD_OUT], "analytic": [HELD_OUT, "perception.proposer=analytic"],
            "old_cycle": [HELD_OUT, "motion.picks_per_view=1"]}  # fmt: skip
HEADLINE_NAMES = {"graspvdn": "default cell (GraspVDN)", "analytic": "analytic baseline"}
BEGIN, END = "<!-- headline:begin -->", "<!-- headline:end -->"
TUNING = "seeds 400-419 (tuning) chose every default; 300-304 and 1000-1004 were never tuned on"


def code_id() -> str:
    return provenance.code_id(ROOT)


def commit() -> str:
    return provenance.commit(ROOT)


def headline_stats(rows: list[dict]) -> dict:
    """The headline figures of one configuration's episodes: success pooled over attempts with the episodes as
    the units (core/stats.pooled), the rest means over episodes (Student t)."""
    ok = [r for r in rows if r["status"] == "ok"]
    attempts = sum(r["attempts"] for r in ok)
    p, lo, hi = pooled_success(ok)
    looks = sum((r.get("empty_looks") or 0) for r in ok)
    return {
        "episodes": len(ok),
        "attempts": attempts,
        "success": {"mean": p, "lo": lo, "hi": hi},
        "clearance": t_interval([r["clearance"] for r in ok], 0.0, 1.0),
        "mpph": t_interval([r["mpph"] for r in ok], 0.0),
        "ideal_mpph": t_interval([r["ideal_mpph"] for r in ok if r.get("ideal_mpph")], 0.0),
        "bound_mpph": t_interval([r["bound_mpph"] for r in ok if r.get("bound_mpph")], 0.0),
        "empty_looks": looks,
    }


def headline_table(headline: dict) -> list[str]:
    """The README's table, from records/results/headline.json alone."""
    lines = [
        "| cell | episodes | success per attempt | clearance | MPPH | ideal-cycle MPPH | physical bound (MPPH) |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, name in HEADLINE_NAMES.items():
        s = headline_stats(headline["rows"][key])
        cells = [name, str(s["episodes"]), format_interval(s["success"], 3), format_interval(s["clearance"], 3)]
        cells += [format_interval(s[k], 0) for k in ("mpph", "ideal_mpph", "bound_mpph")]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _head(title: str, seeds: str, wall_s: float, info: dict) -> list[str]:
    """A table's head: commit, machine, seeds, and its wall time (episodes: their own wall time, summed over
    episodes that ran two at a time, so that it holds when a rerun reused finished episodes)."""
    return [f"## {title}", "", f"Commit `{info['commit']}` on {info['machine']['cpu']} ({info['machine']['cores']} "
            f"cores); {seeds}; {wall_s / 60:.1f} min of wall time.", ""]  # fmt: skip


def episodes_wall_s(rows) -> float:
    return sum(r.get("wall_time_s") or 0.0 for r in rows if r.get("status") == "ok")


def run_headline(runs: Path, workers: int) -> tuple[dict, float]:
    spec = SweepSpec(seeds=REPORT_SEEDS, variants=HEADLINE, record=False)
    run_sweep(spec, runs / "headline", workers)
    rows = [r for r in load_rows(runs / "headline").values() if r["seed"] in REPORT_SEEDS]
    split = {name: [r for r in rows if r["config"] == name] for name in HEADLINE}
    return split, episodes_wall_s([*split["graspvdn"], *split["analytic"]])


def cycle_section(rows: dict, wall_s: float, info: dict) -> list[str]:
    lines = _head("The cycle: stop-and-go against the default", "seeds 300-304 (report seeds, not tuned on), "
                  "30 held-out objects, GraspVDN; the default's episodes are the headline's; the old cycle's own",
                  episodes_wall_s(rows["old_cycle"]), info)  # fmt: skip
    lines += ["| cycle | episodes | success per attempt | clearance | MPPH | ideal-cycle MPPH | sim s per wall s |",
              "|---|---|---|---|---|---|---|"]  # fmt: skip
    stats = {}
    for name, label in (("old_cycle", "old: one pick per view, stops"), ("graspvdn", "default: two picks per view")):
        ok = [r for r in rows[name] if r["status"] == "ok"]
        s = headline_stats(rows[name])
        sim_per_wall = sum(r["sim_time_s"] for r in ok) / max(1e-9, sum(r["wall_time_s"] for r in ok))
        stats[name] = (s, sim_per_wall)
        lines.append(f"| {label} | {s['episodes']} | {format_interval(s['success'], 3)} | "
                     f"{format_interval(s['clearance'], 3)} | {format_interval(s['mpph'], 0)} | "
                     f"{format_interval(s['ideal_mpph'], 0)} | {sim_per_wall:.2f} |")  # fmt: skip
    (new, _), (old, _) = stats["graspvdn"], stats["old_cycle"]
    lines += ["", f"Ratio default/old: MPPH {new['mpph']['mean'] / old['mpph']['mean']:.2f}x, ideal-cycle MPPH "
              f"{new['ideal_mpph']['mean'] / old['ideal_mpph']['mean']:.2f}x.", "",
              "Seconds per attempt, by phase:", "", "| cycle | " + " | ".join(PHASES) + " |",
              "|---|" + "---|" * len(PHASES)]  # fmt: skip
    aggs = by_config([*rows["old_cycle"], *rows["graspvdn"]])
    for name in ("old_cycle", "graspvdn"):
        per = aggs[name]["cycle_s_per_attempt"]
        lines.append(f"| {name} | " + " | ".join(f"{per[p]:.3f}" for p in PHASES) + " |")
    return lines + [""]


def run_benches(runs: Path, workers: int, seeds: int) -> tuple[dict, float]:
    """The suite for both proposers; on its first `seeds` seeds when fewer than all five are asked for."""
    benches, wall = {}, 0.0
    for p in ("graspvdn", "analytic"):
        out = runs / f"bench_{p}"
        if seeds >= len(BENCH_SEEDS):
            benches[p] = run_bench(out, p, workers=workers)
            continue
        spec = spec_for(proposer_settings(p, None), False, False)
        run_sweep(SweepSpec(base=spec.base, seeds=list(BENCH_SEEDS[:seeds]), variants=spec.variants, record=False),
                  out, workers)  # fmt: skip
        bench = summarise(out, p, False) | {"seeds": list(BENCH_SEEDS[:seeds]), "quick": f"{seeds} of 5 seeds"}
        outdir.write_json(out / "bench.json", bench)
        benches[p] = bench
    for p in benches:
        wall += episodes_wall_s(load_rows(runs / f"bench_{p}").values())
    return benches, wall


def bench_section(benches: dict, wall_s: float, info: dict) -> list[str]:
    ran = benches["graspvdn"]["seeds"]
    seeds = (
        f"seeds {', '.join(map(str, ran))} of the suite's {BENCH_SEEDS[0]}-{BENCH_SEEDS[-1]} (not tuned on), suite "
        f"v{benches['graspvdn']['suite_version']}"
    )
    if len(ran) < 2:
        seeds += "; one episode per scenario, so clearance and MPPH carry no interval"
    lines = _head("The bench suite, both proposers", seeds + "; the episodes' own", wall_s, info)
    if len(ran) < 2:  # a t interval needs two episodes; the clipped [0, inf] of one would read as a figure
        for bench in benches.values():
            for stats in bench["scenarios"].values():
                for key in ("clearance", "mpph"):
                    stats[key] = {"mean": stats[key]["mean"]}
    head, rows = compare_table(benches["graspvdn"], benches["analytic"])
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    lines += ["", "Success is pooled over attempts (95%, the episodes as the units; Wilson's for one episode); "
              "clearance and MPPH are means over episodes (Student t, 95%). Scenarios: `binpick bench --help`.",
              ""]  # fmt: skip
    return lines


def run_speed(runs: Path, objects: int) -> tuple[list[dict], float]:
    from benchmarks import physics_speed

    out = []
    for name in physics_speed.VARIANTS:
        path = runs / "speed" / f"{name}_{objects}.json"
        if not path.is_file():  # resumable: a finished variant is kept
            path.parent.mkdir(parents=True, exist_ok=True)
            result = physics_speed.measure(name, physics_speed.VARIANTS[name], objects, 0, str(runs / "speed"))
            outdir.write_text(path, json.dumps(result, indent=2))
        out.append(json.loads(path.read_text()))
    return out, sum(r["wall_s"] for r in out)  # the runs' own wall time, whether run now or reused


def speed_section(speed: list[dict], objects: int, wall_s: float, info: dict) -> list[str]:
    lines = _head("Physics speed", f"seed 0, {objects} objects, GraspVDN, one episode per variant with nothing else "
                  "running (`benchmarks/physics_speed.py`)", wall_s, info)  # fmt: skip
    lines += ["| physics | wall s | cell s | cell s per wall s | binpick's speed against it |", "|---|---|---|---|---|"]
    base = speed[0]["sim_per_wall"]
    for r in speed:
        lines.append(f"| {r['label']} | {r['wall_s']:.1f} | {r['sim_s']:.1f} | {r['sim_per_wall']:.2f} | "
                     f"{base / r['sim_per_wall']:.2f}x |")  # fmt: skip
    return lines + ["", "The picks differ once the physics does; the comparable figure is cell seconds per wall "
                    "second. Absolute times hold for this machine only.", ""]  # fmt: skip


def kept_speed_bench(path: Path) -> str:
    """benchmarks/speed.py's block of the old file, kept as it was: that script writes it, not this one."""
    from benchmarks import speed

    text = path.read_text() if path.is_file() else ""
    if speed.BEGIN not in text or speed.END not in text:
        return ""
    return "\n" + speed.BEGIN + text.split(speed.BEGIN, 1)[1].split(speed.END, 1)[0] + speed.END + "\n"


def write_readme(lines: list[str], readme: Path) -> None:
    text = readme.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{readme} has no {BEGIN} ... {END} markers for the headline table")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    outdir.write_text(readme, head + BEGIN + "\n" + "\n".join(lines) + "\n" + END + tail)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results.md")
    ap.add_argument("--runs", type=Path, default=ROOT / "logs" / "results", help="where the episodes run")
    ap.add_argument("--records", type=Path, default=ROOT / "records" / "results", help="where the result files go")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="episodes at a time (default: cores)")
    ap.add_argument("--readme", type=Path, default=ROOT / "README.md")
    ap.add_argument("--bench-seeds", type=int, default=5, help="run the bench on its first N seeds (5: all)")
    ap.add_argument("--speed-objects", type=int, default=30, help="objects in the physics speed episodes")
    args = ap.parse_args()
    t0 = time.perf_counter()
    command = " ".join(["python -m benchmarks.results", *sys.argv[1:]])
    info = {"commit": commit(), "machine": machine(), "started": datetime.now(UTC).isoformat(timespec="seconds")}
    info["code"] = code_id()
    runs = args.runs / info["code"]
    files_dir = args.records
    files_dir.mkdir(parents=True, exist_ok=True)
    rows, headline_s = run_headline(runs, args.workers)
    headline = {**info, "seeds": REPORT_SEEDS, "objects": 30, "rows": rows, "wall_s": headline_s}
    outdir.write_text(files_dir / "headline.json", json.dumps(headline, indent=1))
    benches, bench_s = run_benches(runs, args.workers, args.bench_seeds)
    for p in benches:
        shutil.copy(runs / f"bench_{p}" / "bench.json", files_dir / f"bench_{p}.json")
    speed, speed_s = run_speed(runs, args.speed_objects)
    outdir.write_text(files_dir / "speed.json", json.dumps({**info, "runs": speed, "wall_s": speed_s}, indent=1))
    total = time.perf_counter() - t0
    table = headline_table(headline)
    spent = headline_s + episodes_wall_s(rows["old_cycle"]) + bench_s + speed_s
    reused = ", reusing episodes an earlier invocation on the same code had finished" if total < 0.8 * spent / 2 else ""
    md = ["# Results", "", f"Written by `{command}` at commit `{info['commit']}` "
          f"on {info['machine']['cpu']} ({info['machine']['cores']} cores), started {info['started']}; "
          f"{spent / 60:.0f} min of episode wall time in all, two episodes at a time (about {spent / 120:.0f} min "
          f"on 2 cores); this invocation took {total / 60:.0f} min{reused}. {TUNING}. The files behind every "
          "table are in records/results/. Absolute times hold for this machine only; compare ratios.", ""]  # fmt: skip
    md += _head("Headline: the default cell and the analytic baseline", "seeds 300-304 (report seeds, not tuned "
                "on), 30 held-out objects (random_test), records/results/headline.json; the episodes' own", headline_s,
                info)  # fmt: skip
    md += table + ["", "Success is pooled over attempts, its 95% interval with the episodes as the units (never "
                   "narrower than Wilson's); the rest are means over episodes (Student t, 95%). The ideal cycle is "
                   "this cell's fastest perfect cycle at its nominal costs (motion as it "
                   "blends, gripper strokes, frame latency, the compute slots); the bound is the physical lower bound "
                   "of a cycle in this layout (time-optimal motion, stopping only to close and let go; "
                   "docs/sweeps.md).", ""]  # fmt: skip
    md += cycle_section(rows, headline_s, info)
    md += bench_section(benches, bench_s, info)
    md += speed_section(speed, args.speed_objects, speed_s, info)
    outdir.write_text(args.out, "\n".join(md) + kept_speed_bench(args.out))
    stamp = (
        f"Commit `{info['commit']}`, {info['machine']['cpu']}, the held-out objects (`random_test`), seeds 300-304 "
        "(never tuned on); from "
        f"[records/results/headline.json](records/results/headline.json), written by `{command}`."
    )
    write_readme([stamp, "", *table], args.readme)
    print(f"wrote {args.out}, {files_dir}/ and the README's headline in {total / 60:.1f} min")


if __name__ == "__main__":
    sys.exit(script_main("results.py", main))

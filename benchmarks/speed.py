"""Speed: `binpick run` on the report seeds, this tree beside a baseline commit in the same run, one process per core.

    .venv/bin/python -m benchmarks.speed [--seeds 300:305] [--objects 30] [--baseline e8e14aa] [--workers N]

Every episode is a whole `binpick run` process, timed from launch to exit with its own CPU time (wait4), so the
figures are the ones a user waits for. Both commits (the baseline, and this tree's HEAD) are checked out into
temporary git worktrees, so that edits made while it runs do not leak in, and run with this tree's virtual
environment; baseline and this tree alternate in one queue, so that a machine that slows
down mid-run slows both. Three kinds of run:

- `norec`: each seed with `--no-record`, in both trees; its picks are compared seed by seed (the same-picks
  check: every pick's object, outcome, reason and end time, and the cell time);
- `rec`: each seed with the recording on, this tree only;
- `demo`: the README's demo command (`binpick run --objects 30`, seed 0, recording on) on a fresh machine's
  cache (an empty BINPICK_CACHE), in both trees: its wall time and its time from the command to the first attempt;
- `alone`: the first seed with `--no-record`, one process at a time with nothing else running, after the rest, in
  both trees: issue 47's figure (seed 300 alone on one core, start-up included).

`norec`, `rec` and `alone` run the held-out objects (`--object-set`, default random_test, the headline's) and share
one cache per tree: `norec` forms each seed's pile, and `rec` and `alone` read it back (a warm cache).

The breakdown (setup, physics, perception, planning, recording, other) comes from the report's `timing`, the
cell's own timers; a baseline from before those timers shows none. Each process gets one thread
(OMP_NUM_THREADS=1), as one process per core should. The table goes to stdout, records/results/speed_bench.json and
the speed block of docs/results.md (between its markers, which benchmarks/results.py keeps).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from benchmarks.cpu_paths import signature  # the same-picks check's signature: every pick, and the cell time

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- speed-bench:begin -->", "<!-- speed-bench:end -->"
KINDS = ("norec", "rec", "demo", "alone")
PARTS = ("setup_s", "physics_s", "perception_s", "planning_s", "recording_s", "other_s")


def episode(job: dict, objects: int, tmp: Path) -> dict:
    tree, out = Path(job["tree"]), tmp / f"{job['label']}_{job['kind']}_{job['seed']}"
    cmd = [sys.executable, "-m", "binpick.cli", "run", "--objects", str(objects), "--seed", str(job["seed"]), "--quiet"]
    cmd += ["--out", str(out)] + (["--no-record"] if job["kind"] in ("norec", "alone") else [])
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    tag = job["label"].replace(" ", "_")
    if job["kind"] == "demo":
        env["BINPICK_CACHE"] = str(tmp / f"cache_{tag}")  # empty: a fresh machine's first run
    else:
        cmd += ["--object-set", job["object_set"]]
        env["BINPICK_CACHE"] = str(tmp / f"cache_warm_{tag}")
    launched, t0 = time.time(), time.perf_counter()
    proc = subprocess.Popen(cmd, cwd=tree, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = proc.stderr.read().decode(errors="replace").strip().splitlines()
    if proc.returncode != 0:
        raise SystemExit(f"{job['label']} seed {job['seed']} ({job['kind']}) failed: {err[-1] if err else '?'}")
    report = json.loads((out / "report.json").read_text())
    timing = report.get("timing")
    row = dict(job, wall_s=wall, cpu_s=usage.ru_utime + usage.ru_stime, sim_s=report["sim_time_s"])
    row.update(successes=report["successes"], attempts=report["attempts"], clearance=report["clearance"])
    row.update(mpph=report["mpph"], signature=signature(report), timing=timing)
    row["to_first_attempt_s"] = timing["first_attempt_unix"] - launched if timing else None
    return row


def show(row: dict) -> dict:
    print(f"{row['label']:<9} {row['kind']:<5} seed {row['seed']}: {row['wall_s']:6.1f} s wall, "
          f"{row['sim_s'] / row['wall_s']:5.2f}x real time, {row['successes']}/{row['attempts']} "
          f"picks, clearance {row['clearance']:.3f}", flush=True)  # fmt: skip
    return row


def median(values) -> float | None:
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def summarise(rows: list[dict], label: str, kind: str) -> dict | None:
    rs = [r for r in rows if r["label"] == label and r["kind"] == kind]
    if not rs:
        return None
    s = {
        "episodes": len(rs),
        "real_time_x": median(r["sim_s"] / r["wall_s"] for r in rs),
        "sim_per_cpu_s": median(r["sim_s"] / r["cpu_s"] for r in rs),
        "wall_s": median(r["wall_s"] for r in rs),
        "to_first_attempt_s": median(r["to_first_attempt_s"] for r in rs),
        "success": sum(r["successes"] for r in rs) / max(1, sum(r["attempts"] for r in rs)),
        "clearance": statistics.mean(r["clearance"] for r in rs),
        "mpph": statistics.mean(r["mpph"] for r in rs),
    }
    timed = [r["timing"] for r in rs if r["timing"]]
    if timed:
        total = sum(sum(t[p] for p in PARTS) for t in timed)
        s["shares"] = {p: sum(t[p] for t in timed) / total for p in PARTS}
    return s


def same_picks(rows: list[dict]) -> dict[int, bool]:
    by = {(r["label"], r["seed"]): r["signature"] for r in rows if r["kind"] == "norec"}
    return {seed: by[("baseline", seed)] == sig for (label, seed), sig in by.items() if label == "this tree"}


def fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def table(result: dict) -> list[str]:
    rows, commits = result["rows"], result["commits"]
    lines = [
        f"Baseline `{commits['baseline']}` beside this tree `{commits['this tree']}`, on {result['cpu']} "
        f"({result['cores']} cores, {result['workers']} processes at a time, one thread each); seeds "
        f"{result['seeds']}, {result['objects']} objects of {result.get('object_set', 'the default set')} (the demo: "
        f"the default set, seed 0); `{result['command']}`; {result['wall_s'] / 60:.1f} min of wall time. Medians over "
        "seeds; success pooled, clearance and MPPH means. `alone`: one process, nothing else running.",
        "",
        "| tree | run | episodes | x real time | sim s per CPU s | wall s | command to first attempt s | success "
        "| clearance | MPPH |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label in ("baseline", "this tree"):
        for kind in ("norec", "rec", "demo", "alone"):
            s = summarise(rows, label, kind)
            if s is None:
                continue
            lines.append(
                f"| {label} | {kind} | {s['episodes']} | {s['real_time_x']:.2f} | {s['sim_per_cpu_s']:.2f} | "
                f"{s['wall_s']:.1f} | {fmt(s['to_first_attempt_s'], '.1f')} | {s['success']:.3f} | "
                f"{s['clearance']:.3f} | {s['mpph']:.0f} |"
            )
    lines += ["", "Where this tree's wall time went (shares of the episodes' wall time, the cell's own timers):", ""]
    lines += ["| run | " + " | ".join(p[:-2] for p in PARTS) + " |", "|---|" + "---|" * len(PARTS)]
    for kind in ("norec", "rec", "demo", "alone"):
        s = summarise(rows, "this tree", kind)
        if s and "shares" in s:
            lines.append(f"| {kind} | " + " | ".join(f"{s['shares'][p]:.1%}" for p in PARTS) + " |")
    same = result["same_picks"]
    if same:
        ok = [str(k) for k, v in same.items() if v]
        lines += ["", f"The same picks as the baseline (norec): {len(ok)} of {len(same)} seeds"
                  + (f" ({', '.join(ok)})" if ok and len(ok) < len(same) else "") + "."]  # fmt: skip
    base, this = summarise(rows, "baseline", "norec"), summarise(rows, "this tree", "norec")
    if base and this:
        ratio = this["real_time_x"] / base["real_time_x"]
        lines.append(f"Real-time factor, this tree against the baseline (norec): {ratio:.2f}x.")
    alone = {label: summarise(rows, label, "alone") for label in ("baseline", "this tree")}
    if all(alone.values()):
        ratio = alone["this tree"]["real_time_x"] / alone["baseline"]["real_time_x"]
        lines.append(f"Alone on one core (seed {rows[-1]['seed']}): {ratio:.2f}x the baseline.")
    return lines + agreement_lines(result.get("agreement"))


def agreement(path: Path, config: str) -> dict | None:
    """The lever's agreement with the full model, as benchmarks/agreement.py wrote it, to print beside the speed."""
    try:
        found = json.loads(path.read_text())
        return {"file": str(path.relative_to(ROOT)), "config": config, "seeds": found["seeds"],
                "full": found["configs"]["full"], "lever": found["configs"][config]}  # fmt: skip
    except (OSError, ValueError, KeyError):
        return None


def agreement_lines(found: dict | None) -> list[str]:
    if not found:
        return []
    full, lever, seeds = found["full"], found["lever"], found["seeds"]

    def pair(key: str, digits: int) -> str:
        f, v = full[key], lever[key]
        return f"{v['mean']:.{digits}f} against {f['mean']:.{digits}f} [{f['lo']:.{digits}f}, {f['hi']:.{digits}f}]"

    verdict = "each inside its 95 % interval" if all(lever["inside"].values()) else "NOT all inside the intervals"
    return ["", f"The physics this tree runs (`{found['config']}`) beside the full model on the tuning seeds "
            f"{seeds[0]}-{seeds[-1]} ({found['file']}, benchmarks/agreement.py): success {pair('success', 3)}, "
            f"clearance {pair('clearance', 3)}, MPPH {pair('mpph', 0)}; {verdict}."]  # fmt: skip


def write_block(path: Path, lines: list[str]) -> None:
    text = path.read_text() if path.exists() else "# Results\n"
    block = "\n".join([BEGIN, "## Speed: this tree beside its baseline", "", *lines, END])
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + block + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(text)


def git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, check=True, capture_output=True, text=True).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="300:305", help="A:B, end exclusive (default the report seeds 300:305)")
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--baseline", default="e8e14aa", help="the commit to compare with (default: before issue 34)")
    ap.add_argument("--this", default="HEAD", help="the commit measured as this tree (default HEAD)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes at a time (default: cores)")
    ap.add_argument("--kinds", nargs="+", choices=KINDS, default=list(KINDS))
    ap.add_argument("--object-set", default="random_test", help="the objects of norec, rec and alone")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "results.md")
    ap.add_argument("--records", type=Path, default=ROOT / "records" / "results", help="where speed_bench.json goes")
    ap.add_argument(
        "--agreement",
        default="records/issue49/levers_gate_400-439.json:default",
        metavar="FILE:CONFIG",
        help="the levers' agreement with the full model, printed beside the speed",
    )
    ap.add_argument("--render", action="store_true", help="rewrite the block from records/results/speed_bench.json")
    args = ap.parse_args()
    path, config = args.agreement.rsplit(":", 1)
    if args.render:
        result = json.loads((args.records / "speed_bench.json").read_text())
        result["agreement"] = agreement(ROOT / path, config)
        (args.records / "speed_bench.json").write_text(json.dumps(result, indent=1))
        write_block(args.out, table(result))
        return
    a, b = (int(x) for x in args.seeds.split(":"))
    seeds = list(range(a, b))
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="binpick_speed_") as tmp:
        base, here = Path(tmp) / "baseline", Path(tmp) / "this"
        for path, commit in ((base, args.baseline), (here, args.this)):
            subprocess.run(["git", "worktree", "add", "--detach", str(path), commit], cwd=ROOT, check=True,
                           capture_output=True)  # fmt: skip
        try:
            jobs = []
            for kind in args.kinds:
                for seed in {"demo": [0], "alone": seeds[:1]}.get(kind, seeds):
                    for label, tree in (("baseline", base), ("this tree", here)):
                        if kind != "rec" or label == "this tree":
                            jobs.append({"label": label, "tree": str(tree), "kind": kind, "seed": seed,
                                         "object_set": args.object_set})  # fmt: skip
            rows = []
            shared, alone = [j for j in jobs if j["kind"] != "alone"], [j for j in jobs if j["kind"] == "alone"]
            with ThreadPoolExecutor(args.workers) as pool:
                for row in pool.map(lambda j: episode(j, args.objects, Path(tmp)), shared):
                    rows.append(show(row))
            rows += [show(episode(j, args.objects, Path(tmp))) for j in alone]  # after the rest, one at a time
        finally:
            for tree in (base, here):  # not `path`: that names the agreement file, read below
                subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT, check=False)
    result = {
        "commits": {"baseline": git("rev-parse", "--short", args.baseline), "this tree": git("rev-parse", "--short", args.this)},  # noqa: E501
        "cpu": next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                     if ln.startswith("model name")), "unknown CPU"),  # fmt: skip
        "cores": os.cpu_count(), "workers": args.workers, "seeds": args.seeds, "objects": args.objects,
        "object_set": args.object_set,
        "command": " ".join(["python -m benchmarks.speed", *sys.argv[1:]]), "wall_s": time.perf_counter() - t0,
        "rows": rows, "same_picks": same_picks(rows), "agreement": agreement(ROOT / path, config),
    }  # fmt: skip
    lines = table(result)
    print("\n".join(lines))
    files = args.records
    files.mkdir(parents=True, exist_ok=True)
    (files / "speed_bench.json").write_text(json.dumps(result, indent=1))
    write_block(args.out, lines)


if __name__ == "__main__":
    main()

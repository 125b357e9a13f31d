"""Grasp proposers (or any named configurations) over the same seeds, side by side: one table.

    .venv/bin/python -m benchmarks.compare_proposers --seeds 101 102 --objects 30 \
        --variant graspvdn-rgbd= --variant analytic=perception.proposer=analytic

A thin layer over `binpick sweep --variant ...`: the episodes run as a sweep (resumable, in parallel) into
`--out`, and this prints the table the README uses from their reports. A variant is NAME=KEY=VALUE[,...]
(empty: the defaults). Per seed: success and MPPH; then the pooled success rate (successes over attempts of
all seeds), the success of executed grasps alone (leaving out attempts that found no grasp) and their mean
cycle, the mean MPPH, the measured perception time per attempt, the cycle time charged to perception per
attempt, and with re-perception the picks it refined (of those that looked again) and how far it moved them.
A seed that errored for any variant (a pile that does not fit) leaves every row, to keep the rows paired.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from binpick.experiments.schema import EpisodeReport
from binpick.experiments.sweep import SweepSpec, load_rows, parse_variants, run_sweep


def row(name: str, reps: list[EpisodeReport]) -> tuple[str, dict]:
    succ, att = sum(r.successes for r in reps), sum(r.attempts for r in reps)
    executed = [p for r in reps for p in r.picks if p.executed]
    held = sum(p.outcome == "success" for p in executed)
    looked = [p for r in reps for p in r.picks if p.looks]
    moved = [(p.moved_mm, p.moved_deg) for p in looked if p.refined]
    mm, deg = (sum(m for m, _ in moved) / len(moved), sum(d for _, d in moved) / len(moved)) if moved else (0, 0)
    s = dict(
        successes=succ,
        attempts=att,
        success_rate=succ / max(att, 1),
        mean_mpph=sum(r.mpph for r in reps) / len(reps),
        perception_ms_per_attempt=1e3 * sum(r.perception_measured_s for r in reps) / max(att, 1),
        perception_s_per_cycle=sum(r.cycle_breakdown_s["perception"] for r in reps) / max(att, 1),
        executed=len(executed),
        executed_success_rate=held / max(len(executed), 1),
        executed_cycle_s=sum(p.cycle_s for p in executed) / max(len(executed), 1),
        refined=sum(p.refined for p in looked),
        looked=len(looked),
        per_seed={r.seed: r.success_rate for r in reps},
    )
    refined = f"{s['refined']}/{len(looked)}" if looked else "-"
    moved_text = f"{mm:.1f}, {deg:.1f}" if looked else "-"
    cells = " | ".join(f"{r.success_rate:.2f} ({r.successes}/{r.attempts}), {r.mpph:.0f}" for r in reps)
    text = (
        f"| {name} | {cells} | {s['success_rate']:.3f} ({succ}/{att}) "
        f"| {s['executed_success_rate']:.3f} ({held}/{len(executed)}) | {s['executed_cycle_s']:.2f} "
        f"| {s['mean_mpph']:.0f} | {s['perception_ms_per_attempt']:.0f} | {s['perception_s_per_cycle']:.2f} "
        f"| {refined} | {moved_text} |"
    )
    return text, s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[101, 102])
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--variant", action="append", required=True, help="NAME=KEY=VALUE,KEY=VALUE")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("logs/compare"))
    args = ap.parse_args()
    variants = parse_variants(args.variant)
    spec = SweepSpec(objects=args.objects, seeds=args.seeds, variants=variants, record=False)
    counts = run_sweep(spec, args.out, args.workers, progress=lambda d, t, c: print(f"{d}/{t} episodes", flush=True))
    print(f"{counts['ok']} ran, {counts['skipped']} were already done, {counts['error']} errored")
    rows = load_rows(args.out)
    errored = sorted({r["seed"] for r in rows.values() if r["status"] == "error" and r["config"] in variants})
    seeds = [s for s in args.seeds if s not in errored]
    if errored:
        print(f"seeds {errored} errored for some variant and are left out of every row, to keep the rows paired")
    if not seeds:
        raise SystemExit("no seed ran for every variant; nothing to compare")
    head = " | ".join(f"seed {s}" for s in seeds)
    print(
        f"\n| variant | {head} | success (pooled) | executed grasps | cycle s | mean MPPH | perception ms/attempt "
        "| perception s/cycle | refined | moved mm, deg |"
    )
    print("|" + "---|" * (len(seeds) + 9))
    summary = {}
    for name in variants:
        reps = [
            EpisodeReport.model_validate_json((args.out / rows[f"{name}/seed_{s}"]["dir"] / "report.json").read_text())
            for s in seeds
        ]
        text, summary[name] = row(name, reps)
        print(text)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()

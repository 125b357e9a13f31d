"""Success rate and MPPH of grasp proposers over the same seeds, side by side, in one run.

    .venv/bin/python benchmarks/compare_proposers.py --seeds 101 102 103 --objects 30 \
        --variant graspvdn-rgbd= --variant analytic=perception.proposer=analytic

A variant is NAME=KEY=VALUE[,KEY=VALUE...] of config overrides (empty: the defaults). Episodes run over
`--workers` processes with one torch thread each; every report lands in <out>/<variant>/<seed>/.
Prints one markdown table: per-seed success and MPPH, then the pooled success rate (successes over
attempts of all seeds), the success of executed grasps alone (leaving out attempts that found no grasp)
and their mean cycle time, the mean MPPH, GraspVDN's measured perception time per attempt, the cycle
time charged to perception per attempt, and with re-perception the picks it refined (of those that
looked again) and how far it moved them on average.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
from pathlib import Path


def _job(args):
    name, overrides, objects, seed, out = args
    import torch

    torch.set_num_threads(1)
    from binpick.config import load_config
    from binpick.errors import BinpickError
    from binpick.runner import run_episode

    cfg = load_config(overrides=[f"scene.objects={objects}", f"seed={seed}", *overrides])
    try:
        return name, seed, run_episode(cfg, Path(out) / name / str(seed), record=False)
    except BinpickError as exc:  # e.g. a pile that does not fit: that seed leaves the comparison
        return name, seed, {"error": str(exc)}


def parse_variant(text: str) -> tuple[str, list[str]]:
    name, _, rest = text.partition("=")
    return name, [kv for kv in rest.split(",") if kv]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[101, 102, 103])
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--variant", action="append", required=True, help="NAME=KEY=VALUE,KEY=VALUE")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="logs/compare")
    args = ap.parse_args()
    variants = [parse_variant(v) for v in args.variant]
    jobs = [(n, o, args.objects, s, args.out) for n, o in variants for s in args.seeds]
    results: dict[tuple[str, int], dict] = {}
    with mp.get_context("spawn").Pool(args.workers) as pool:
        for name, seed, report in pool.imap_unordered(_job, jobs):
            results[(name, seed)] = report
            if "picks" not in report:
                print(f"error {name} seed {seed}: {report['error']}", flush=True)
                continue
            print(
                f"done {name} seed {seed}: success {report['success_rate']:.2f} MPPH {report['mpph']:.0f}", flush=True
            )
    failed = sorted({s for (_, s), r in results.items() if "picks" not in r})
    if failed:
        print(f"seeds {failed} errored for some variant and are left out of every row, to keep the rows paired")
        args.seeds = [s for s in args.seeds if s not in failed]
        if not args.seeds:
            raise SystemExit("no seed ran for every variant; nothing to compare")
    head = (
        "| variant | "
        + " | ".join(f"seed {s}" for s in args.seeds)
        + " | success (pooled) | executed grasps | cycle s | mean MPPH | perception ms/attempt | perception s/cycle"
        + " | refined | moved mm, deg |"
    )
    print()
    print(head)
    print("|" + "---|" * (len(args.seeds) + 9))
    summary = {}
    for name, _ in variants:
        reps = [results[(name, s)] for s in args.seeds]
        succ, att = sum(r["successes"] for r in reps), sum(r["attempts"] for r in reps)
        mpph = sum(r["mpph"] for r in reps) / len(reps)
        ms = 1e3 * sum(r["perception_measured_s"] for r in reps) / max(att, 1)
        cells = " | ".join(f"{r['success_rate']:.2f} ({r['successes']}/{r['attempts']}), {r['mpph']:.0f}" for r in reps)
        executed = [p for r in reps for p in r["picks"] if p["grasp"] is not None]
        held = sum(p["outcome"] == "success" for p in executed)
        cycle_s = sum(p["cycle_s"] for p in executed) / max(len(executed), 1)
        cycle = sum(r["cycle_breakdown_s"]["perception"] for r in reps) / max(att, 1)
        picks = [p for r in reps for p in r["picks"] if p.get("looks")]
        refined = sum(p["refined"] for p in picks)
        moved = [(p["moved_mm"], p["moved_deg"]) for p in picks if p["refined"]]
        mm, deg = (sum(m for m, _ in moved) / len(moved), sum(d for _, d in moved) / len(moved)) if moved else (0, 0)
        looked = f"{refined}/{len(picks)}" if picks else "-"
        print(
            f"| {name} | {cells} | {succ / max(att, 1):.3f} ({succ}/{att}) "
            f"| {held / max(len(executed), 1):.3f} ({held}/{len(executed)}) | {cycle_s:.2f} | {mpph:.0f} "
            f"| {ms:.0f} | {cycle:.2f} "
            f"| {looked} | {mm:.1f}, {deg:.1f} |"
        )
        summary[name] = dict(
            successes=succ,
            attempts=att,
            success_rate=succ / max(att, 1),
            mean_mpph=mpph,
            perception_ms_per_attempt=ms,
            perception_s_per_cycle=cycle,
            executed=len(executed),
            executed_success_rate=held / max(len(executed), 1),
            executed_cycle_s=cycle_s,
            refined=refined,
            looked=len(picks),
            per_seed={s: results[(name, s)]["success_rate"] for s in args.seeds},
        )
    Path(args.out).mkdir(parents=True, exist_ok=True)
    (Path(args.out) / "summary.json").write_text(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()

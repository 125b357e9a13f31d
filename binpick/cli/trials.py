"""binpick trials: grasp trials in piles, judged by the simulator."""

from __future__ import annotations

import json
from pathlib import Path

from binpick.cli.common import add_pile_options, out_dir, pile_fields, positive_int, under_progress


def add(sub) -> None:
    tr = sub.add_parser(
        "trials",
        help="grasp trials in piles, judged by the simulator (data for the grasp-quality network)",
        description="Drop piles as binpick dataset does; on each view, try grasps drawn from GraspVDN's, the analytic "
        "baseline's and the ground-truth labeller's candidates with the cell's own hand (descend, close, lift, "
        "shake, under the cell's collision reflex) and keep the image, the grasp and the outcome with its cause. "
        "One .npz per scene under --out; rerunning the same command resumes.",
        epilog="Example: binpick trials --trials 3000 --out data/trials --workers 2",
    )
    tr.add_argument("--trials", type=positive_int, required=True, help="about this many trials in all")
    tr.add_argument("--out", type=out_dir, required=True, help="output directory")
    add_pile_options(tr)
    tr.add_argument("--per-source", type=positive_int, default=3, help="trials per proposer per view (default 3)")
    tr.add_argument(
        "--top-k", type=positive_int, default=10, help="draw from each proposer's best K (default 10; more: harder)"
    )
    tr.add_argument(
        "--per-part",
        action="store_true",
        help="instead: on every part in view, its best label and each proposer's best grasp aimed at it (the label "
        "coverage check of benchmarks/round.py)",
    )
    tr.add_argument("--ray", metavar="local|auto|ADDRESS", help="run on Ray instead: local, or join a cluster")
    tr.add_argument("--json", type=Path, help="also write the summary to this JSON file")
    tr.set_defaults(handler=trials)


def trials(args) -> int:
    from binpick.config import load_config
    from binpick.learn.trials import TrialSpec, build_trials

    cfg = load_config(args.config, args.set)
    spec = TrialSpec(*pile_fields(args), args.per_source, args.top_k, per_part=args.per_part)
    summary, stopped = under_progress(
        "trial scenes",
        lambda bar: build_trials(cfg, spec, args.out, args.trials, args.workers, progress=bar, ray=args.ray),
        f"the finished scenes are in {args.out}; rerun the same command to go on",
    )
    if stopped:
        return stopped
    rate = f", {summary['trials_per_s']} trials/s" if summary.get("trials_per_s") else ""
    per = ", ".join(f"{s} {v['success']} of {v['trials']}" for s, v in summary["by_source"].items() if v["trials"])
    print(f"{summary['trials']} trials in {args.out}{rate}; success {summary['success']} ({per})")
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    return 0

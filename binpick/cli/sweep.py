"""binpick sweep: a grid of configurations x seeds, in parallel and resumable."""

from __future__ import annotations

import os
from pathlib import Path

from binpick.cli.common import episode_counts, out_dir, positive_int, under_progress


def add(sub) -> None:
    from binpick.experiments.sweep import PROTOCOLS

    sw = sub.add_parser(
        "sweep",
        help="run a grid of configurations x seeds in parallel; resumable",
        description="Run every configuration of the grid (--set KEY=V1,V2 is an axis, --set KEY=V a fixed "
        "setting) for every seed, over worker processes or a Ray cluster. Each episode's report.json and run.rrd "
        "land under <out>/<config>/seed_<s>/, and one line per episode in <out>/episodes.jsonl. Rerunning the same "
        "command skips finished episodes; an episode whose worker crashed is recorded as an error and runs again.",
        epilog="Example: binpick sweep --objects 30 --seeds 0:50 --set motion.speed_frac=0.5,1.0 "
        "--set perception.modality=rgb,depth --workers 2 --out logs/sweep. Then: binpick report logs/sweep",
    )
    sw.add_argument("--seeds", required=True, help="A:B (A to B-1), a comma list, or one seed")
    sw.add_argument("--objects", type=positive_int, help="objects per pile (default: the config's 30)")
    sw.add_argument("--set", action="append", default=[], metavar="KEY=V[,V...]", help="a setting or a grid axis")
    sw.add_argument(
        "--variant",
        action="append",
        default=[],
        metavar="NAME=KEY=V[,KEY=V...]",
        help="a named configuration (repeat for several; combined with any grid); NAME= alone is the defaults",
    )
    sw.add_argument("--config", type=Path, help="YAML config: a file, or a packaged one by name (default cell_default)")
    sw.add_argument(
        "--protocol",
        choices=sorted(PROTOCOLS),
        help="pile5: the VGN/GIGA clutter-removal protocol, rounds of 5 objects ending after 2 failures in a row",
    )
    sw.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1, help="worker processes")
    sw.add_argument("--ray", metavar="local|auto|ADDRESS", help="run on Ray instead: local, or join a cluster")
    sw.add_argument("--out", type=out_dir, required=True, help="sweep directory")
    sw.add_argument("--no-record", action="store_true", help="do not write rerun recordings")
    sw.set_defaults(handler=sweep)


def sweep(args) -> int:
    from binpick.experiments.sweep import SweepSpec, parse_seeds, parse_sets, parse_variants, run_sweep

    base, grid = parse_sets(args.set)
    spec = SweepSpec(
        objects=args.objects,
        config=str(args.config) if args.config else None,
        base=base,
        grid=grid,
        seeds=parse_seeds(args.seeds),
        variants=parse_variants(args.variant),
        protocol=args.protocol,
        record=not args.no_record,
    )
    counts, stopped = under_progress(
        "episodes",
        lambda bar: run_sweep(spec, args.out, args.workers, args.ray, lambda d, t, c: bar(d, t, episode_counts(c))),
        f"finished episodes are in {args.out / 'episodes.jsonl'}; rerun to resume",
    )
    if stopped:
        return stopped
    print(
        f"{counts['ok']} episodes ran, {counts['skipped']} were already done, {counts['error']} errored; "
        f"table: {args.out / 'episodes.jsonl'}; next: binpick report {args.out}"
    )
    return 1 if counts["error"] else 0

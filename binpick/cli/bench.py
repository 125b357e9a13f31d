"""binpick bench: the fixed, versioned suite of scenarios for one proposer."""

from __future__ import annotations

import os

from binpick.cli.common import episode_counts, out_dir, positive_int, print_table, under_progress


def add(sub) -> None:
    bn = sub.add_parser(
        "bench",
        help="run the standard suite of scenarios for a proposer and write bench.json",
        description="Run the fixed, versioned binpick suite (clutter, the held-out test split, small objects at the "
        "far view, packed upright primitives, a pile of primitives, the straight-walled tote of the cell before) over "
        "fixed seeds, and write <out>/bench.json "
        "(success, clearance and MPPH with 95% intervals per scenario, the suite and binpick versions, this "
        "machine's CPU) and the HTML report. Resumable: rerun the same command to finish.",
        epilog="Compare two runs with: binpick report --compare A/bench.json B/bench.json",
    )
    bn.add_argument("--proposer", metavar="NAME|MODULE:FACTORY", help="the policy to measure (default graspvdn)")
    bn.add_argument("--policy-url", metavar="tcp://HOST:PORT", help="measure a served policy instead")
    bn.add_argument("--quick", action="store_true", help="2 seeds per scenario instead of 5, for CI and first tries")
    bn.add_argument("--workers", type=positive_int, default=os.cpu_count() or 1, help="worker processes")
    bn.add_argument("--out", type=out_dir, required=True, help="bench directory")
    bn.add_argument("--record", action="store_true", help="also write rerun recordings (off: they are large)")
    bn.set_defaults(handler=bench)


def bench(args) -> int:
    from binpick.experiments.bench import SCENARIOS, format_interval, run_bench
    from binpick.experiments.report import write

    def work(bar):
        progress = lambda d, t, c: bar(d, t, episode_counts(c))  # noqa: E731
        return run_bench(args.out, args.proposer, args.policy_url, args.quick, args.workers, args.record, progress)

    kept = f"finished episodes are in {args.out / 'episodes.jsonl'}; rerun to resume"
    result, stopped = under_progress("episodes", work, kept)
    if stopped:
        return stopped
    paths = write(args.out)
    head = ["scenario", "episodes", "success per attempt", "clearance", "MPPH"]
    rows = []
    for s in SCENARIOS:
        r = result["scenarios"][s.name]
        rows.append([s.name, str(r["episodes"]), format_interval(r["success"], 3), format_interval(r["clearance"], 3),
                     format_interval(r["mpph"], 0)])  # fmt: skip
    print_table(head, rows)
    print(f"wrote {args.out / 'bench.json'} and {paths['html']}")
    return 1 if result["counts"]["error"] else 0

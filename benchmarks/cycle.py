"""The cycle: the old stop-and-go cycle beside the default and the other options, on the same seeds, in one run.

"old" is the cycle before motion.picks_per_view: one top view per pick, stops at the pre-grasp, the grasp, the
lift's end and the release, a 0.2 s planning slot. "default" is the default cell: two picks per top view, the
second planned during the first one's transfer. "view3" plans three picks per view. "new" is "old" with the hand
turning with the base on the way to the release and the measured 0.1 s planning slot; "blend" is "new" with
motion.blend (no stops at the pre-grasp and the lift's end). "fast" is the quickest ideal cycle measured: four
picks per view, the release turn, the 0.1 s planning slot, blending with 3 cm gentle legs at 10 cm/s. All run
GraspVDN with recovery on, through the sweep machinery.

    .venv/bin/python -m benchmarks.cycle --seeds 300:305 --workers 2 [--cycles default view3 new blend] [--record]
        [--out logs/bench_cycle]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from binpick.experiments.aggregate import by_config
from binpick.experiments.sweep import SweepSpec, load_rows, parse_seeds, run_sweep
from binpick.observe.metrics import PHASES

NEW = ["motion.release_turn=true", "compute.planning_budget_s=0.1"]
ONE = "motion.picks_per_view=1"
OLD_SLOT = "compute.planning_budget_s=0.2"  # the slot before issue 49 made 0.1 s the default
VARIANTS = {
    "old": [ONE, OLD_SLOT],
    "default": [],
    "view3": ["motion.picks_per_view=3"],
    "new": [ONE, *NEW],
    "blend": [ONE, *NEW, "motion.blend=true"],
    "fast": [
        "motion.picks_per_view=4",
        *NEW,
        "motion.blend=true",
        "motion.contact_m=0.03",
        "motion.contact_speed_mps=0.1",
    ],
}


def pooled(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["status"] == "ok"]
    attempts = sum(r["attempts"] for r in ok)
    successes = sum(r["successes"] for r in ok)
    cell_s = sum(r["sim_time_s"] for r in ok)
    wall_s = sum(r["wall_time_s"] for r in ok)
    objects = sum(r["objects"] for r in ok)
    return {
        "episodes": len(ok),
        "success": successes / attempts if attempts else math.nan,
        "clearance": sum(r["delivered"] for r in ok) / objects if objects else math.nan,
        "mpph": 3600.0 * successes / cell_s if cell_s else math.nan,
        "ideal_mpph": sum(r["ideal_mpph"] for r in ok) / len(ok) if ok else math.nan,
        "bound_mpph": sum(r.get("bound_mpph") or math.nan for r in ok) / len(ok) if ok else math.nan,
        "sim_per_wall": cell_s / wall_s if wall_s else math.nan,
        "wall_s": wall_s / len(ok) if ok else math.nan,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="300:305")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--record", action="store_true", help="write rerun recordings, as binpick run does")
    ap.add_argument("--out", type=Path, default=Path("logs/bench_cycle"))
    ap.add_argument("--cycles", nargs="+", choices=list(VARIANTS), default=["default"], help="old always runs")
    args = ap.parse_args()
    variants = {name: VARIANTS[name] for name in VARIANTS if name == "old" or name in args.cycles}
    spec = SweepSpec(seeds=parse_seeds(args.seeds), variants=variants, record=args.record)
    run_sweep(spec, args.out, args.workers)
    rows = list(load_rows(args.out).values())
    rows = [r for r in rows if r["seed"] in spec.seeds]
    stats = {name: pooled([r for r in rows if r["config"] == name]) for name in variants}
    aggs = by_config(rows)
    print(f"seeds {args.seeds}, pooled over episodes (success per attempt, clearance, MPPH = picks per cell hour)")
    keys = ("episodes", "success", "clearance", "mpph", "ideal_mpph", "bound_mpph", "sim_per_wall", "wall_s")
    print(f"{'cycle':<6}" + "".join(f"{k:>13}" for k in keys))
    for name, s in stats.items():
        print(f"{name:<6}" + "".join(f"{s[k]:13.3f}" if k != "episodes" else f"{s[k]:13d}" for k in keys))
    old = stats["old"]
    for name in [n for n in variants if n != "old"]:
        s = stats[name]
        ratios = {k: s[k] / old[k] for k in ("mpph", "ideal_mpph", "sim_per_wall")}
        print(f"ratio {name}/old: MPPH {ratios['mpph']:.2f}x, ideal {ratios['ideal_mpph']:.2f}x, "
              f"sim/wall {ratios['sim_per_wall']:.2f}x")  # fmt: skip
    print("seconds per attempt, by phase:")
    print(f"{'cycle':<6}" + "".join(f"{p:>12}" for p in PHASES))
    for name in variants:
        per = aggs[name]["cycle_s_per_attempt"]
        print(f"{name:<6}" + "".join(f"{per[p]:12.3f}" for p in PHASES))


if __name__ == "__main__":
    main()

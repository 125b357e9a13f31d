"""The cell an integrator would build: each tote shape and finger side by side, over the same seeds, with
clearance, success per attempt and MPPH (with intervals), the worst episode's clearance, the parts dropped
outside both totes by cause, and where the parts left lie.

    .venv/bin/python -m benchmarks.tote_shapes --seeds 400:412 --workers 2 [--cells straight slope15 ...]
        [--out logs/tote_tuning] [--markdown logs/tote_tuning.md]

Every cell is the default cell with its tote and fingers set as named below, so a change of the default
does not change what a name means. Episodes resume from their files (the sweep's).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from binpick.experiments.aggregate import mean_ci, pooled_success, side_by_side
from binpick.experiments.bench import STRAIGHT_TOTE
from binpick.experiments.sweep import SweepSpec, parse_seeds

STRAIGHT = list(STRAIGHT_TOTE)  # the cell before issue 23, as the bench's deep_straight
CELLS = {
    "default": [],
    # Issue 37: the stock draft of a moulded tote beside the 15 degrees of issue 23, both with the corner inserts.
    "draft3": ["source.wall_slope_deg=3", "source.corner_m=0.06"],
    "draft15": ["source.wall_slope_deg=15", "source.corner_m=0.06"],
    # The default cell lifting straight up, as before the lift leaned toward the tote's centre.
    "vertical_lift": ["motion.lift_inward_m=0"],
    "straight": STRAIGHT,
    "slope15": [*STRAIGHT, "source.wall_slope_deg=15"],
    "slope15_corners": [*STRAIGHT, "source.wall_slope_deg=15", "source.corner_m=0.06"],
    "slope15_corners_fillet": [*STRAIGHT, "source.wall_slope_deg=15", "source.corner_m=0.06", "source.fillet_m=0.02"],
    "slope15_corners_long": [*STRAIGHT, "source.wall_slope_deg=15", "source.corner_m=0.06",
                             "robot.gripper.fingers=long"],
    "slope20_corners": [*STRAIGHT, "source.wall_slope_deg=20", "source.corner_m=0.06"],
    "slope15_corners8": [*STRAIGHT, "source.wall_slope_deg=15", "source.corner_m=0.08"],
    # Where parts leave both totes: the destination, 0.40 x 0.28 m, is nearly full at 30 parts.
    "slope15_corners_dest44": [*STRAIGHT, "source.wall_slope_deg=15", "source.corner_m=0.06",
                               "destination.inner_size_m=[0.44,0.34,0.15]"],
    "slope15_corners_low": [*STRAIGHT, "source.wall_slope_deg=15", "source.corner_m=0.06",
                            "motion.release_clearance_m=0.03"],
    "slope15_corners_long_dest44": [*STRAIGHT, "source.wall_slope_deg=15", "source.corner_m=0.06",
                                    "robot.gripper.fingers=long", "destination.inner_size_m=[0.44,0.34,0.15]"],
    "slope15_corners_long_dest44_low": [*STRAIGHT, "source.wall_slope_deg=15", "source.corner_m=0.06",
                                        "robot.gripper.fingers=long", "destination.inner_size_m=[0.44,0.34,0.15]",
                                        "motion.release_clearance_m=0.03"],
    "slope20_corners_long_dest44": [*STRAIGHT, "source.wall_slope_deg=20", "source.corner_m=0.06",
                                    "robot.gripper.fingers=long", "destination.inner_size_m=[0.44,0.34,0.15]"],
}  # fmt: skip


def _interval(values: list[float]) -> tuple[float, float, float]:
    mean, half = mean_ci(values)
    return mean, mean - half, mean + half


def summarise(out: Path, rows: list[dict]) -> dict:
    reports = [json.loads((out / r["dir"] / "report.json").read_text()) for r in rows]
    attempts = sum(r["attempts"] for r in reports)
    clearance = [r["clearance"] for r in reports]
    mpph = [r["mpph"] for r in reports]
    drops = Counter(c for r in reports for c, n in r.get("dropped_by", {}).items() for _ in range(n))
    left = Counter(w["place"] for r in reports for w in r["left_where"])
    return {
        "episodes": len(reports),
        "objects": sum(r["objects"] for r in reports),
        "attempts": attempts,
        "success": pooled_success(reports),
        "clearance": _interval(clearance),
        "worst_clearance": min(clearance),
        "mpph": _interval(mpph),
        "dropped": sum(r["dropped"] for r in reports),
        "dropped_by": dict(drops),
        "left": dict(left),
        "recovery_share": sum(r["cycle_breakdown_s"].get("recovery", 0.0) for r in reports)
        / max(sum(r["sim_time_s"] for r in reports), 1e-9),
    }


def table(summaries: dict[str, dict], seeds: list[int]) -> list[str]:
    lines = [
        f"Seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} episodes a cell), 30 objects, GraspVDN. Intervals: 95%, "
        "success per attempt pooled with the episodes as the units, t over episodes for clearance and MPPH.",
        "",
        "| cell | clearance | worst episode | success per attempt | MPPH | dropped (by cause) | left: corner / wall / open | recovery share |",  # noqa: E501
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, s in summaries.items():
        c, clo, chi = s["clearance"]
        p, plo, phi = s["success"]
        m, mlo, mhi = s["mpph"]
        drops = ", ".join(f"{k} {v}" for k, v in sorted(s["dropped_by"].items())) or "-"
        left = s["left"]
        lines.append(
            f"| {name} | {c:.3f} [{clo:.3f}, {chi:.3f}] | {s['worst_clearance']:.3f} | "
            f"{p:.3f} [{plo:.3f}, {phi:.3f}] ({s['attempts']}) | {m:.0f} [{mlo:.0f}, {mhi:.0f}] | "
            f"{s['dropped']} ({drops}) | {left.get('corner', 0)} / {left.get('wall', 0)} / {left.get('open', 0)} | "
            f"{s['recovery_share']:.2f} |"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="400:412")
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--cells", nargs="+", default=list(CELLS), choices=list(CELLS))
    ap.add_argument("--proposer", default="graspvdn")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("logs/tote_tuning"))
    ap.add_argument("--markdown", type=Path, default=None)
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    spec = SweepSpec(
        objects=args.objects,
        base=[f"perception.proposer={args.proposer}"],
        seeds=seeds,
        variants={name: CELLS[name] for name in args.cells},
        record=False,
    )
    side_by_side(spec, args.out, args.workers, summarise, table, args.markdown)


if __name__ == "__main__":
    main()

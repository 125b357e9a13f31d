"""The default cell with each perception setup side by side, over the same seeds: clearance, success per attempt
and MPPH with intervals, the share of looks that found nothing, the recovery ladder's share of cell time and
what each rung delivered per second it took, and what the second look (re-perception) changed.

    .venv/bin/python -m benchmarks.cell_perception --seeds 400:420 --workers 2 [--setups graspvdn analytic ...]
        [--out logs/cell_perception_400] [--markdown logs/cell_perception_400.md]

Episodes resume from their files (the sweep's).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

from binpick.experiments.aggregate import mean_ci, pooled_success, side_by_side
from binpick.experiments.sweep import SweepSpec, parse_seeds

SETUPS = {
    "graspvdn": [],
    "graspvdn_reperceive": ["perception.reperceive.enabled=true"],
    # Shorter ladders (issue 24: each rung judged by the picks per minute of its own time, tuning seeds).
    "graspvdn_rungs_ft": ["recovery.rungs=[fallback,tilted]"],
    "graspvdn_cross": ["perception.cross=true"],
    "graspvdn_fd_reperceive": ["recovery.rungs=[fallback,drag]", "perception.reperceive.enabled=true"],
    "graspvdn_fd": ["recovery.rungs=[fallback,drag]"],
    "graspvdn_rerank": ["perception.rerank=quality", "perception.quality_min=0.3"],
    "analytic": ["perception.proposer=analytic"],
    # Every candidate re-ranked (quality_top=50: the proposer's whole list, the default).
    "analytic_rerank": [
        "perception.proposer=analytic",
        "perception.rerank=quality",
        "perception.quality_min=0.3",
        "perception.quality_top=50",
    ],
    "analytic_rerank_q90": [
        "perception.proposer=analytic",
        "perception.rerank=quality",
        "perception.quality_min=0.9",
        "perception.quality_top=50",
    ],
    "graspvdn_rerank_q90": ["perception.rerank=quality", "perception.quality_min=0.9"],
    # Only the proposer's ten best re-ranked, the range the trials sampled.
    "analytic_rerank_q90_top10": [
        "perception.proposer=analytic",
        "perception.rerank=quality",
        "perception.quality_min=0.9",
        "perception.quality_top=10",
    ],
}
MOVED_BINS_MM = ((0, 5), (5, 20), (20, 1e9))


def _interval(values: list[float]) -> tuple[float, float, float]:
    mean, half = mean_ci(values)
    return mean, mean - half, mean + half


def _second_look(picks: list[dict]) -> dict:
    """Picks that looked again on the way down: how often the look moved the grasp, how far, and the outcome."""
    looked = [p for p in picks if p.get("looks")]
    out = {"looked": len(looked), "refined": sum(bool(p.get("refined")) for p in looked)}
    for lo, hi in MOVED_BINS_MM:
        mine = [p for p in looked if p.get("moved_mm") is not None and lo <= p["moved_mm"] < hi]
        out[f"moved {lo}-{hi:.0f} mm" if hi < 1e9 else f"moved {lo}+ mm"] = (
            len(mine), sum(p["outcome"] == "success" for p in mine))  # fmt: skip
    return out


def summarise(out: Path, rows: list[dict]) -> dict:
    reports = [json.loads((out / r["dir"] / "report.json").read_text()) for r in rows]
    attempts = sum(r["attempts"] for r in reports)
    rungs: dict[str, list[float]] = {}
    for r in reports:
        for kind, s in (r.get("recoveries") or {}).items():
            acc = rungs.setdefault(kind, [0, 0, 0.0])
            acc[0] += s["count"]
            acc[1] += s["delivered"]
            acc[2] += s["time_s"]
    picks = [p for r in reports for p in r["picks"]]
    return {
        "episodes": len(reports),
        "attempts": attempts,
        "success": pooled_success(reports),
        "clearance": _interval([r["clearance"] for r in reports]),
        "mpph": _interval([r["mpph"] for r in reports]),
        "dropped": sum(r["dropped"] for r in reports),
        "empty_looks": (sum(r["empty_looks"] for r in reports), len(picks)),
        "recovery_share": sum(r["cycle_breakdown_s"].get("recovery", 0.0) for r in reports)
        / max(sum(r["sim_time_s"] for r in reports), 1e-9),
        "rungs": rungs,
        "from_recovery": dict(Counter(p["from_recovery"] for p in picks if p.get("from_recovery"))),
        "second_look": _second_look(picks),
    }


def table(summaries: dict[str, dict], seeds: list[int]) -> list[str]:
    lines = [
        f"Seeds {seeds[0]}-{seeds[-1]} ({len(seeds)} episodes a setup), 30 objects, the default cell. Intervals: 95%, "
        "success per attempt pooled with the episodes as the units, t over episodes for clearance and MPPH.",
        "",
        "| setup | clearance | success per attempt | MPPH | looks that found nothing | recovery share | dropped |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, s in summaries.items():
        c, clo, chi = s["clearance"]
        p, plo, phi = s["success"]
        m, mlo, mhi = s["mpph"]
        empty, looks = s["empty_looks"]
        lines.append(
            f"| {name} | {c:.3f} [{clo:.3f}, {chi:.3f}] | {p:.3f} [{plo:.3f}, {phi:.3f}] ({s['attempts']}) | "
            f"{m:.0f} [{mlo:.0f}, {mhi:.0f}] | {empty / max(looks, 1):.2f} ({empty}/{looks}) | "
            f"{s['recovery_share']:.2f} | {s['dropped']} |"
        )
    lines += [
        "",
        "| setup | rung | passes | delivered | time (s) | picks per minute of its time |",
        "|---|---|---|---|---|---|",
    ]
    for name, s in summaries.items():
        for kind, (count, delivered, time_s) in s["rungs"].items():
            if count:
                rate = f"{60 * delivered / time_s:.2f}" if time_s else "-"
                lines.append(f"| {name} | {kind} | {count:.0f} | {delivered:.0f} | {time_s:.0f} | {rate} |")
    looked = {n: s["second_look"] for n, s in summaries.items() if s["second_look"]["looked"]}
    if looked:
        lines += ["", "| setup | picks that looked again | refined | moved: picks (delivered) |", "|---|---|---|---|"]
        for name, sl in looked.items():
            bins = ", ".join(
                f"{k}: {n} ({ok})" for k, (n, ok) in ((k, v) for k, v in sl.items() if k.startswith("moved"))
            )
            lines.append(f"| {name} | {sl['looked']} | {sl['refined']} | {bins} |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="400:420")
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--setups", nargs="+", default=["graspvdn", "analytic"], choices=list(SETUPS))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("logs/cell_perception"))
    ap.add_argument("--markdown", type=Path, default=None)
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    spec = SweepSpec(
        objects=args.objects, base=[], seeds=seeds, variants={n: SETUPS[n] for n in args.setups}, record=False
    )
    side_by_side(spec, args.out, args.workers, summarise, table, args.markdown)


if __name__ == "__main__":
    main()

"""Every failed attempt explained: run episodes for one or more cells side by side and tabulate each failed
grasp's cause (from the judge's notes, cell/referee/forensics.py), with the same features on the delivered grasps
beside them, since a cause must separate failures from successes. Three recordings per cause are listed as a
file and a time.

    .venv/bin/python -m benchmarks.forensics --seeds 400:406 --workers 2 [--cells before after] [--proposer analytic]
        [--out logs/bench_forensics] [--markdown docs/forensics.md]

"before" is the cell as it was before the holding-grasps issue (position-controlled fingers, the stock finger
hulls without pad patches, no shared checks, no sensing of the hold, 50 solver iterations, no guarded
descent; only the tote floor's thicker collision slab stays); "after" is the default cell; "noted" is the
default cell with the checks noting every verdict and dropping nothing. Episodes resume from their files.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
from collections import Counter
from pathlib import Path

from binpick.cell.referee.forensics import CAUSES, WEAK_FRAC, grip_force_n, pad_friction, worst_cone_deg
from binpick.config import load_config
from binpick.core.stats import pooled
from binpick.experiments.aggregate import mean_ci
from binpick.experiments.sweep import SweepSpec, load_rows, parse_seeds, run_sweep
from binpick.perception.checks import CHECKS

CELLS = {
    "before": [
        "robot.gripper.grasp=position",
        "robot.urdf=robots/franka_panda/panda_stock_pads.urdf",
        "checks.mode=none",
        "hold.enabled=false",
        "physics.solver_iterations=50",
        "motion.guard_force_n=null",
    ],
    "after": [],
    "noted": ["checks.mode=note"],  # the checks judge every grasp but drop none: what they would have caught
}
EMBED_MM = 2.0


def _median(xs) -> float:
    xs = [x for x in xs if x is not None]
    return statistics.median(xs) if xs else math.nan


def _share(picks, test) -> str:
    n = sum(1 for p in picks if test(p["forensics"] or {}))
    return f"{n / len(picks):.2f}" if picks else "-"


FEATURES = {  # name: test on the judge's notes, given the friction cone's half-angle and the commanded force
    "outside the friction cone": lambda f, cone, force: (worst_cone_deg(f) or 0.0) > cone,
    "weak grip (<90% of the force)": lambda f, cone, force: (grip_force_n(f) or 0.0) < WEAK_FRAC * force,
    "off the centre of mass (>15 mm)": lambda f, cone, force: abs(f.get("com_across_mm") or 0.0) > 15.0,
    "pinned under a neighbour": lambda f, cone, force: bool(f.get("under_neighbour")),
    "holds more than the target": lambda f, cone, force: f.get("holds") in ("two", "neighbour"),
    "part embedded >2 mm": lambda f, cone, force: (f.get("embedded_mm") or 0.0) > EMBED_MM,
    "one point on a pad": lambda f, cone, force: any(x["contacts"] == 1 for x in f.get("fingers", [])),
    "hand touched a neighbour on the way down": lambda f, cone, force: (f.get("hit") or {}).get("what") == "neighbour",
}


def picks_of(out: Path, rows) -> list[dict]:
    found = []
    for r in rows:
        if r["status"] != "ok":
            continue
        report = json.loads((out / r["dir"] / "report.json").read_text())
        for p in report["picks"]:
            if p.get("grasp") is not None:
                p["seed"], p["recording"] = r["seed"], report.get("recording")
                found.append(p)
    return found


def table(name: str, picks: list[dict], episodes: list[dict], cone: float, force: float) -> list[str]:
    failed = [p for p in picks if p["outcome"] != "success"]
    delivered = [p for p in picks if p["outcome"] == "success"]
    n = len(picks)
    objects = sum(r["objects"] for r in episodes)
    cell_s = sum(r["sim_time_s"] for r in episodes)
    # Attempts in one episode share its pile: the episodes are the units of the interval (core/stats.pooled).
    seeds = [r["seed"] for r in episodes]
    won, tried = Counter(p["seed"] for p in delivered), Counter(p["seed"] for p in picks)
    rate, lo, hi = pooled([won[s] for s in seeds], [tried[s] for s in seeds])
    mpph, half = mean_ci([r["mpph"] for r in episodes])
    share = Counter(p["reason"] for p in failed)
    lines = [
        f"### {name}: {len(episodes)} episodes, {n} attempts",
        "",
        f"Success per attempt {rate:.3f} (95% CI {lo:.3f}-{hi:.3f}); slips {share['slipped'] / max(n, 1):.3f}, "
        f"approach collisions {share['collision'] / max(n, 1):.3f}; clearance "
        f"{sum(r['delivered'] for r in episodes) / max(objects, 1):.3f} (worst episode "
        f"{min((r['clearance'] for r in episodes), default=math.nan):.3f}); MPPH pooled "
        f"{3600 * len(delivered) / cell_s if cell_s else math.nan:.0f}, per episode {mpph:.0f} +- {half:.0f}.",
        "",
        "| cause | attempts | share of attempts | recordings (file @ close time) |",
        "|---|---|---|---|",
    ]
    causes = Counter(p["cause"] for p in failed)
    for cause in [c for c in CAUSES if causes[c]] + [c for c in causes if c not in CAUSES]:
        examples = [p for p in failed if p["cause"] == cause][:3]
        links = ", ".join(
            f"{p['recording']} @ {(p['forensics'] or {}).get('closed_s') or p['start_s']:.1f} s" for p in examples
        )
        lines.append(f"| {cause} | {causes[cause]} | {causes[cause] / n:.3f} | {links} |")
    reasons = Counter(p["reason"] for p in failed)
    lines += ["", "By reason: " + ", ".join(f"{k} {v} ({v / n:.3f})" for k, v in reasons.most_common()), ""]
    slips = [p for p in failed if p["reason"] == "slipped"]
    lines += [
        "| feature at the close | slipped | all failed | delivered |",
        "|---|---|---|---|",
    ]
    for feature, test in FEATURES.items():
        shares = [_share(group, lambda f, t=test: t(f, cone, force)) for group in (slips, failed, delivered)]
        lines.append(f"| {feature} | " + " | ".join(shares) + " |")
    checked = [p for p in picks if p.get("check")]
    if any(p["check"] != "pass" for p in checked):
        # A grasp may fail several checks: each row counts the executed grasps that failed that one.
        head = "| shared check (executed grasps failing it) | delivered | failed | success |"
        lines += ["", head, "|---|---|---|---|"]
        for v in ["pass", *CHECKS.values()]:
            group = [p for p in checked if v in p["check"].split("; ")]
            if group:
                won = sum(p["outcome"] == "success" for p in group)
                lines.append(f"| {v} | {won} | {len(group) - won} | {won / len(group):.2f} |")
    regrasps = [p["regrasp"] for p in picks if p.get("regrasp")]
    if regrasps:
        after = Counter(p["outcome"] for p in picks if p.get("regrasp"))
        lines += ["", f"Re-grasps after a felt slip: {len(regrasps)}, delivered {after['success']}, "
                      f"failed {after['failure']}."]  # fmt: skip
    held = [p["forensics"] for p in picks if (p["forensics"] or {}).get("holds") in ("target", "two")]
    embedded = [(p["forensics"] or {}).get("embedded_any_mm") or 0.0 for p in picks]
    mean_force = [statistics.fmean(x["force_n"] for x in f["fingers"]) for f in held]
    lines += [
        "",
        f"Pads on a held part (median over {len(held)} attempts): force at the close {_median(mean_force):.1f} N a pad "
        f"(weaker pad {_median(grip_force_n(f) for f in held):.1f} N), through the lift "
        f"{_median(f.get('lift_force_n') for f in held):.1f} N; contacts a pad "
        f"{_median(x['contacts'] for f in held for x in f['fingers']):.0f}, patch "
        f"{_median(x['patch_mm'] for f in held for x in f['fingers']):.1f} mm. Parts embedded in the tote at a close: "
        f"deepest {max(embedded, default=0.0):.1f} mm, over {EMBED_MM:.0f} mm at {sum(e > EMBED_MM for e in embedded)} "
        "closes.",
        "",
    ]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="400:406", help="A:B, seeds A to B-1 (tuning seeds by default)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--proposer", default="graspvdn")
    ap.add_argument("--cells", nargs="+", choices=list(CELLS), default=list(CELLS))
    ap.add_argument("--set", action="append", default=[], help="a config override KEY=V for every cell")
    ap.add_argument("--out", type=Path, default=None, help="default logs/bench_forensics_<proposer>")
    ap.add_argument("--markdown", type=Path, default=None, help="also write the tables here")
    args = ap.parse_args()
    out = args.out or Path(f"logs/bench_forensics_{args.proposer.replace(':', '_')}")
    spec = SweepSpec(
        objects=args.objects,
        seeds=parse_seeds(args.seeds),
        base=[f"perception.proposer={args.proposer}", *args.set],
        variants={name: CELLS[name] for name in args.cells},
    )
    run_sweep(spec, out, args.workers)
    rows = [r for r in load_rows(out).values() if r["seed"] in spec.seeds]
    cfg = load_config(None, spec.base)
    cone = math.degrees(math.atan(pad_friction(cfg)))
    lines = [f"## Forensics: {args.proposer}, seeds {args.seeds}, {args.objects} objects", ""]
    for name in args.cells:
        episodes = [r for r in rows if r["config"] == name and r["status"] == "ok"]
        lines += table(name, picks_of(out, episodes), episodes, cone, cfg.robot.gripper.force_n)
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        args.markdown.write_text(text + "\n")


if __name__ == "__main__":
    main()

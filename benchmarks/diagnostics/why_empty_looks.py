"""Why looks find nothing: every look of the pick cycle that ended without a grasp to carry out, traced through the
cell's own stages (GraspVDN's peaks, the shared checks, the spots of earlier failures, IK), beside what the
simulator knows was there (parts left in the source tote, parts in view, how far each lies from a wall).

    .venv/bin/python -m benchmarks.diagnostics.why_empty_looks --seeds 400 401 402 403 \
        [--set robot.reflex.enabled=false ...]
        [--checkpoint FILE] [--out logs/why_empty_looks.jsonl]

A diagnostic: it watches the cell from outside (a subclass that notes each stage) and changes no decision; the
ground truth it reads (the segmentation mask, the parts' poses) is for this table only.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

import numpy as np

from binpick.cell.episode import Cell
from binpick.cell.referee import labeller
from binpick.config import load_config
from binpick.experiments.runner import make_proposer_from
from binpick.learn.trials import VISIBLE_PX
from binpick.perception.checks import screen
from binpick.sim import camera

WALL_NEAR_M = 0.03  # a part whose footprint comes this close to a wall "lies at a wall"


class Watched(Cell):
    """The cell, noting for each look of the cycle what every stage kept."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.empty: list[dict] = []
        self._look: dict | None = None
        # Every room reaches the cell's senses through the one Sensing: watching its two calls watches them all.
        self._propose, self._plan_pick = self.sense.propose, self.sense.plan_pick
        self.sense.propose, self.sense.plan_pick = self.propose, self.plan_pick

    def propose(self, frame, proposer=None):
        proposal, measured = self._propose(frame, proposer)
        if self._look is not None and proposer is None:
            req = self.sense.request(frame, self.cfg.perception.max_grasps)
            raw = self.proposer(req).grasps
            _, failed = screen(req, raw, self.cfg.checks)
            heat = (proposal.maps or {}).get("heatmap")
            self._look.update(
                raw=len(raw), screened=len(proposal.grasps), failed_checks=failed,
                heat_max=None if heat is None else round(float(np.max(heat)), 3),
                raw_pixels=[g.pixel for g in raw if g.pixel is not None],
            )  # fmt: skip
        return proposal, measured

    def plan_pick(self, grasps, avoid_failures: bool = True):
        result, reason = self._plan_pick(grasps, avoid_failures)
        if self._look is not None and "planned" not in self._look:
            self._look.update(
                offered=len(grasps), candidates=len(self.planner.candidates(grasps, avoid_failures)),
                planned=result is not None,
            )  # fmt: skip
        return result, reason

    def attempt(self):
        self._look = {}
        try:
            ev = super().attempt()
        finally:
            look, self._look = self._look, None
        if not ev.executed and "planned" in look:
            look.update(self._truth(look.pop("raw_pixels")), reason=ev.reason, at_s=round(ev.start_s, 2))
            self.empty.append(look)
        return ev

    def _truth(self, pixels) -> dict:
        """What was there, from the simulator: parts left, parts in view, their distance to a wall, and the
        bodies the raw grasps' pixels land on."""
        wc = self.wc
        mask = camera.body_mask(wc.world.client, self.cfg.camera, wc.camera_pose())
        lo, hi = wc.roi()
        parts = self.referee.in_source()
        seen = [o for o in parts if (mask == o.body).sum() >= VISIBLE_PX]
        walls = []
        for o in seen:
            a, b = self.referee.bounds(o)
            walls.append(float(min(a[0] - lo[0], a[1] - lo[1], hi[0] - b[0], hi[1] - b[1])))
        h, w = mask.shape
        bodies = {o.body for o in parts}
        landed = Counter()
        for u, v in pixels:
            body = int(mask[min(max(int(round(v)), 0), h - 1), min(max(int(round(u)), 0), w - 1)])
            landed["part" if body in bodies else "tote or floor"] += 1
        totes = list(wc.source.bodies)
        labels = labeller(wc).label([o.body for o in seen], totes, np.random.default_rng(0)) if seen else []
        clear = {g.body for g in labels if not g.nudges}
        nudge = {g.body for g in labels} - clear
        return dict(left=len(parts), in_view=len(seen), at_wall=sum(d < WALL_NEAR_M for d in walls),
                    wall_m=[round(d, 3) for d in walls], landed=dict(landed), clear=len(clear),
                    nudge_only=len(nudge))  # fmt: skip


def watch(cls, seed: int, overrides: list[str], at_end):
    """One episode of a watching cell class: (the closed cell, the stop rule, at_end(cell) before it closed)."""
    cfg = load_config(overrides=overrides)
    cfg.seed = seed
    cell = cls(cfg, make_proposer_from(cfg))
    try:
        stop = cell.run()
        cell.wrap_up()
        found = at_end(cell)
    finally:
        cell.close()
    return cell, stop, found


def stage_of(look: dict) -> str:
    """The first stage that left nothing."""
    if look["in_view"] == 0:
        return "no part in view"
    if look["raw"] == 0:
        return "no peak (GraspVDN)"
    if look["screened"] == 0:
        return "all failed the checks"
    if look["candidates"] == 0:
        return "all at failed spots"
    return "none reachable (IK)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[400, 401, 402, 403])
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--object-set", default="random_test")
    ap.add_argument("--checkpoint", type=Path, default=None)
    ap.add_argument("--set", nargs="*", default=[], help="config overrides, as binpick run --set")
    ap.add_argument("--out", type=Path, default=Path("logs/why_empty_looks.jsonl"))
    args = ap.parse_args()
    overrides = [f"scene.objects={args.objects}", f"scene.object_set={args.object_set}", *args.set]
    if args.checkpoint:
        overrides.append(f"perception.checkpoint={args.checkpoint.resolve()}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in args.seeds:
        cell, stop, left = watch(Watched, seed, overrides, lambda c: len(c.referee.in_source()))
        m = cell.metrics
        for look in cell.empty:
            rows.append(dict(seed=seed, stage=stage_of(look), **look))
        print(f"seed {seed}: {stop}, {m.attempts} attempts, {m.successes} successes, {len(cell.empty)} empty looks, "
              f"{left} parts left", flush=True)  # fmt: skip
    with args.out.open("w") as fh:
        for r in rows:
            fh.write(json.dumps(r) + "\n")
    report(rows, args)


def report(rows: list[dict], args) -> None:
    print(f"\nseeds {args.seeds}, {args.objects} objects ({args.object_set}), set {args.set or '-'}: "
          f"{len(rows)} looks found nothing")  # fmt: skip
    print("\n| first stage left empty | looks | parts left | in view | at a wall | with a clear label | nudge only |")
    print("|---|---|---|---|---|---|---|")
    for stage, n in Counter(r["stage"] for r in rows).most_common():
        sub = [r for r in rows if r["stage"] == stage]
        cols = " | ".join(
            f"{np.mean([r[k] for r in sub]):.1f}" for k in ("left", "in_view", "at_wall", "clear", "nudge_only")
        )
        print(f"| {stage} | {n} | {cols} |")
    print("(means per look)")
    checks = Counter()
    for r in rows:
        checks.update(r.get("failed_checks") or {})
    landed = Counter()
    for r in rows:
        landed.update(r.get("landed") or {})
    print(f"\nchecks failed by the raw grasps of those looks: {dict(checks.most_common())}")
    heat = np.median([r["heat_max"] or 0 for r in rows]) if rows else 0.0
    print(f"raw grasps landed on: {dict(landed)}; heat max (median) {heat:.3f}")
    walls = [d for r in rows for d in r["wall_m"]]
    if walls:
        print(f"parts in view at those looks: {len(walls)}, {np.mean(np.array(walls) < WALL_NEAR_M):.2f} within "
              f"{WALL_NEAR_M} m of a wall")  # fmt: skip


if __name__ == "__main__":
    main()

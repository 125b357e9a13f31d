"""Why parts in view get no label: for each part with 30 or more pixels in the observation view, the furthest step
its candidate grasps reach in the labeller (sim/grasp_truth.py), and whether its labels land clear or nudge.

    .venv/bin/python -m benchmarks.diagnostics.why_unlabelled --seeds 400 401 [--yaws 8] [--points 24]

30-part piles of the training objects, each seen full and after two thinnings (as the dataset thins them). Steps:
no_top (no point of its top seen from above), no_line (no closing line at a depth the palm allows reaches it), a
line blocked by a neighbour, too wide, outside the friction cone (mu 1), no opening where the hand fits, labelled.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from binpick.cell.referee import Referee
from binpick.cell.referee import labeller as make_labeller
from binpick.cell.workcell import Workcell
from binpick.config import load_config
from binpick.learn.scenes import thin
from binpick.learn.trials import VISIBLE_PX
from binpick.sim import camera
from binpick.sim import grasp_truth as gt

STEPS = ("no_top", "no_line", "line_blocked", "too_wide", "cone", "hand_blocked", "labelled")


class Traced(gt.GraspLabeller):
    """The labeller, noting how far each part's candidates got."""

    def label(self, objects, obstacles, rng):
        self.reached, self.kinds = Counter(), {}
        return super().label(objects, obstacles, rng)

    def _object_grasps(self, body, aabbs, bodies, rng):
        self.body = body
        self.reached[body] = 0
        found = super()._object_grasps(body, aabbs, bodies, rng)
        if found:
            self.kinds[body] = "clear" if any(not g.nudges for g in found) else "nudge only"
        return found

    def _reach(self, step: str) -> None:
        self.reached[self.body] = max(self.reached[self.body], STEPS.index(step))

    def _surface(self, body, aabb, rng):
        pts = super()._surface(body, aabb, rng)
        if len(pts):
            self._reach("no_line")
        return pts

    def _antipodal(self, body, c, d, aabbs, bodies):
        if len(c):
            reach = self.hand.max_width_m / 2 + 0.01
            a, b = c - reach * d, c + reach * d
            for h1, h2 in zip(self.c.rayTestBatch(a.tolist(), b.tolist()), self.c.rayTestBatch(b.tolist(), a.tolist())):
                if body not in (h1[0], h2[0]):
                    continue
                self._reach("line_blocked")
                if h1[0] != body or h2[0] != body:
                    continue
                self._reach("too_wide")
                p1, p2, n1, n2 = (np.asarray(v) for v in (h1[3], h2[3], h1[4], h2[4]))
                w = float(np.linalg.norm(p2 - p1))
                if not 0.004 < w <= self.hand.max_width_m - gt.OPEN_MARGINS_M[0]:
                    continue
                self._reach("cone")
                cos = min(float(-n1 @ (p2 - p1)) / w, float(n2 @ (p2 - p1)) / w)
                if cos > 0.1 and np.tan(np.arccos(min(cos, 1.0))) <= gt.MU_GRID[-1] + 1e-9:
                    self._reach("hand_blocked")
        out = super()._antipodal(body, c, d, aabbs, bodies)
        if any(g is not None for g in out):
            self._reach("labelled")
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[400, 401])
    ap.add_argument("--yaws", type=int, default=gt.YAWS, help="closing directions per point")
    ap.add_argument("--points", type=int, default=gt.POINTS_PER_OBJECT, help="top points per part")
    args = ap.parse_args()
    gt.YAWS, gt.POINTS_PER_OBJECT = args.yaws, args.points
    steps, kinds = Counter(), Counter()
    for seed in args.seeds:
        cfg = load_config(overrides=["scene.objects=30", "scene.object_set=random_train"])
        cfg.seed = seed
        wc = Workcell(cfg)
        rng = np.random.default_rng(seed)
        try:
            for state in range(3):
                if state:
                    thin(wc, rng)
                parts = [o.body for o in Referee(wc).in_source()]
                labeller = Traced(wc.world.client, make_labeller(wc).hand)
                labeller.label(parts, list(wc.source.bodies), rng)
                wc.reset_arm(wc.q_observe)
                mask = camera.body_mask(wc.world.client, cfg.camera, wc.camera_pose())
                for b in parts:
                    if (mask == b).sum() >= VISIBLE_PX:
                        steps[STEPS[labeller.reached[b]]] += 1
                        kinds[labeller.kinds.get(b, "none")] += 1
        finally:
            wc.close()
    n = sum(steps.values())
    print(f"seeds {args.seeds}, {args.yaws} directions, {args.points} points: {n} parts in view")
    print("| furthest step | parts |\n|---|---|")
    for s in STEPS:
        print(f"| {s} | {steps[s]} |")
    print(f"labelled {steps['labelled']} ({steps['labelled'] / max(n, 1):.2f}): clear {kinds['clear']}, "
          f"nudge only {kinds['nudge only']}")  # fmt: skip


if __name__ == "__main__":
    main()

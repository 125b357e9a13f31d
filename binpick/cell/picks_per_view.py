"""More than one pick from a top view (motion.picks_per_view).

While the arm carries a part to the destination, the next pick is planned from the same top view, among the
grasps away from every grasp tried since that view, so the planning slot overlaps the transfer. The arm then
returns straight to that pre-grasp instead of the observation pose, and a frame taken there checks that the
target is still where the view saw it. Everything here is what the cell senses: the view's grasps, where
its own grasps were, and the depth at the target.
"""

from __future__ import annotations

import math
import time

import numpy as np

from binpick.perception.refine import still_there, surface_offset


class Views:
    def __init__(self, motion, planning_budget_s: float, clock, executor, planner):
        """`motion`: the motion section (picks_per_view, reuse_clearance_m, max_plan_grasps)."""
        self.m, self.planning_budget_s = motion, planning_budget_s
        self.clock, self.executor, self.planner = clock, executor, planner
        self.grasps: list = []
        self.tried: list[np.ndarray] = []
        self.left = 0  # picks still to plan from this view
        self.next = None  # the plan made during the last transfer

    def seen(self, grasps) -> None:
        """A new top view: its grasps, nothing tried from it yet."""
        self.grasps, self.tried, self.left, self.next = list(grasps), [], self.m.picks_per_view - 1, None

    def forget(self) -> None:
        """The pile changed in ways the view does not show (a recovery action, a part dropped)."""
        self.grasps, self.left, self.next = [], 0, None

    def tried_at(self, position) -> None:
        self.tried.append(np.asarray(position, dtype=float))

    def take(self):
        plan, self.next = self.next, None
        return plan

    def plan_during(self, seg) -> int:
        """Plan the next pick from this view while the arm tracks seg (the transfer); returns the step of
        seg reached. Nothing to plan: 0, and the arm has not moved."""
        if self.left <= 0 or not self.grasps:
            return 0
        t0 = time.perf_counter()
        far = [g for g in self.grasps if all(_apart(g.position, p) >= self.m.reuse_clearance_m for p in self.tried)]
        tries = self.planner.candidates(far)[: self.m.max_plan_grasps]
        self.next = self.planner.plan(tries) if tries else None
        measured = time.perf_counter() - t0
        if self.next is not None:
            self.left -= 1
        self.clock.ledger.planning_measured_s += measured
        with self.clock.phase("planning"):
            return self.executor.charge_moving(seg, 0, measured, self.planning_budget_s)

    def check(self, plan):
        """At the pre-grasp, at rest: a frame, and whether the depth at the target says it is still there."""
        with self.clock.phase("perception"):
            frame = self.executor.capture()
            t0 = time.perf_counter()
            there = still_there(surface_offset(plan.grasp, frame))
            measured = time.perf_counter() - t0
            self.clock.ledger.perception_measured_s += measured
            self.executor.charge(measured, 0.0)  # a median over a few pixels: its measured time, no slot
        return there, frame


def _apart(a, b) -> float:
    """Distance in the tote's plane (plain floats: the same on every CPU)."""
    return math.hypot(float(a[0]) - float(b[0]), float(a[1]) - float(b[1]))

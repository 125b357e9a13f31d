"""More than one pick from a top view: the next pick is planned during the transfer, away from the grasps
tried since the view, and checked with one frame at its pre-grasp."""

from types import SimpleNamespace

import numpy as np

from binpick.cell.picks_per_view import Views
from binpick.config import load_config
from binpick.experiments.runner import run_episode


def _grasp(x, y):
    return SimpleNamespace(position=np.array([x, y, 0.05]))


class FakeCell:
    """What Views reads of a cell: the motion config, a planner that plans whatever it is given first, a
    clock with a ledger, and an executor that moves along a segment through the slot."""

    def __init__(self, picks_per_view=3):
        self.cfg = load_config(overrides=[f"motion.picks_per_view={picks_per_view}"])
        self.planned = []
        self.planner = SimpleNamespace(candidates=lambda gs: [(g, None) for g in gs], plan=self._plan)
        ledger = SimpleNamespace(planning_measured_s=0.0)
        self.clock = SimpleNamespace(ledger=ledger, phase=lambda name: _Nothing())
        self.executor = SimpleNamespace(charge_moving=lambda seg, k, measured, budget: 48)

    def _plan(self, tries):
        self.planned.append([g for g, _ in tries])
        return SimpleNamespace(grasp=tries[0][0])


class _Nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def test_the_next_pick_comes_from_grasps_away_from_every_grasp_tried_since_the_view():
    cell = FakeCell(picks_per_view=3)
    views = Views(cell.cfg.motion, cell.cfg.compute.planning_budget_s, cell.clock, cell.executor, cell.planner)
    near, far, farther = _grasp(0.05, 0.0), _grasp(0.2, 0.0), _grasp(-0.2, 0.1)
    views.seen([_grasp(0.0, 0.0), near, far, farther])
    views.tried_at([0.0, 0.0, 0.05])
    assert views.plan_during(seg=None) == 48  # the arm moved on through the planning slot
    assert cell.planned[-1] == [far, farther]  # 5 cm away is too close to the grasp just tried
    assert views.take().grasp is far and views.take() is None
    views.tried_at(far.position)
    views.plan_during(seg=None)
    assert cell.planned[-1] == [farther]
    assert views.left == 0 and views.plan_during(seg=None) == 0  # three picks from this view: look again
    views.seen([near])
    views.forget()  # a recovery action moved the pile
    assert views.plan_during(seg=None) == 0 and views.take() is None


def test_one_pick_per_view_never_plans_during_the_transfer():
    cell = FakeCell(picks_per_view=1)
    views = Views(cell.cfg.motion, cell.cfg.compute.planning_budget_s, cell.clock, cell.executor, cell.planner)
    views.seen([_grasp(0.2, 0.0)])
    assert views.plan_during(seg=None) == 0 and cell.planned == []


def test_an_episode_picks_from_a_reused_view_with_one_frame_and_no_inference(tmp_path):
    # No ladder: the reused views come from the first picks, the stuck tail after them only costs time.
    overrides = ["scene.objects=10", "seed=3", "motion.picks_per_view=3", "recovery.enabled=false"]
    report = run_episode(load_config(overrides=overrides), tmp_path, record=False)
    picks = report["picks"]
    reused = [i for i, p in enumerate(picks) if p["reused_view"]]
    assert reused, "no pick came from a reused view"
    latency = load_config().camera.frame_latency_s
    for i in reused:
        pick, before = picks[i], picks[i - 1]
        assert pick["grasp"] is not None and pick["candidates"] == 0
        assert pick["phases_s"].get("perception", 0.0) < latency + 0.01  # one frame, no inference slot
        # Planned during the last pick's transfer: at most the next pick's slot, planned during this one's.
        assert pick["phases_s"].get("planning", 0.0) <= load_config().compute.planning_budget_s + 1e-6
        # Some pick of the same view carried this one's slot with its own: planned during its transfer.
        start = i - 1
        while picks[start]["reused_view"]:
            start -= 1
        slots = 2 * load_config().compute.planning_budget_s - 0.01
        assert before["felt_at_release"] and max(p["phases_s"]["planning"] for p in picks[start:i]) >= slots
        gap = np.hypot(*np.subtract(pick["grasp"]["position_m"][:2], before["grasp"]["position_m"][:2]))
        assert gap >= load_config().motion.reuse_clearance_m

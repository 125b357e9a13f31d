"""cell/rim.py: the fingers' sweep on the fast move to a pre-grasp, against the source tote as installed."""

import numpy as np
import pytest
from _helpers import first_plan

from binpick.cell import rim
from binpick.config import load_config
from binpick.description.hand import HandGeometry
from binpick.description.tote import ToteShape


class Tote:
    def __init__(self, cfg):
        self.cfg, self.center, self.shape = cfg, np.asarray(cfg.center_m, dtype=float), ToteShape.of(cfg)


@pytest.fixture(scope="module")
def tote():
    return Tote(load_config().source)


def _at(tote, x, y, z):
    return np.array([tote.center + [x, y, z]])


def test_a_point_just_over_the_rim_is_within_the_margin_and_one_well_over_it_is_not(tote):
    (ax, ay), h = tote.shape.rim, tote.shape.height_m
    assert rim.into_tote(tote, _at(tote, 0.0, ay + 0.005, h + 0.01))
    assert not rim.into_tote(tote, _at(tote, 0.0, ay + 0.005, h + 0.03))
    assert rim.into_tote(tote, _at(tote, ax - 0.01, 0.0, h - 0.02))  # a finger inside, 1 cm from the wall


def test_the_open_floor_and_the_air_outside_the_tote_are_clear(tote):
    h = tote.shape.height_m
    assert not rim.into_tote(tote, _at(tote, 0.0, 0.0, 0.005))  # the floor is the checks' business
    assert not rim.into_tote(tote, _at(tote, 0.0, 0.0, h - 0.02))
    ax = tote.shape.rim[0]
    assert not rim.into_tote(tote, _at(tote, ax + tote.shape.wall_m + 0.05, 0.0, 0.5 * h))


def test_the_finger_corners_lie_on_both_sides_of_the_opening_down_to_the_tips():
    hand = HandGeometry()
    pts = rim.finger_points(hand, 0.06)
    assert pts.shape == (16, 3)
    assert np.abs(pts[:, 1]).min() == pytest.approx(0.03)
    assert np.abs(pts[:, 1]).max() == pytest.approx(0.03 + hand.finger_thick_m)
    assert pts[:, 2].max() == pytest.approx(hand.finger_below_tcp_m)
    assert pts[:, 2].min() == pytest.approx(hand.finger_below_tcp_m - hand.finger_length_m)


def test_a_move_from_the_release_that_sweeps_the_rim_goes_clear_of_it_through_the_pose_over_the_rim():
    """Tuning seed 402: the move from the release straight to the first grasp's pre-grasp (as a pick from the last
    pick's view makes it) brings the fingers within 2 cm of the source tote's wall; the way over the rim does not."""
    from binpick.cell import Cell
    from binpick.experiments.runner import make_proposer_from
    from binpick.planning.motion import plan

    cfg = load_config(overrides=["scene.objects=5", "scene.object_set=random_test", "seed=402"])
    cell = Cell(cfg, make_proposer_from(cfg))
    try:
        chosen = first_plan(cell, cfg)
        p, wc, fast = cell.ports, cell.workcell, cell.moves.fast
        wide = p.hand.max_width_m
        assert rim.sweeps_into(wc, p.hand, plan(chosen.q_release, chosen.q_pre, fast), wide, wc.source)
        q_over, dq_over = rim.over_rim(wc, p.planner, p.hand, chosen, wc.source, fast.velocity)
        lowest = rim.finger_points(p.hand, 0.0) @ chosen.rotation.T
        T = wc.fk(q_over)
        assert T[2, 3] + lowest[:, 2].min() == pytest.approx(
            wc.source.center[2] + wc.source.shape.height_m + rim.RIM_MARGIN_M, abs=1e-3
        )
        assert dq_over.any()  # passed on the way down, not stopped at
        there = plan(chosen.q_release, q_over, fast, dq1=dq_over)
        assert not rim.sweeps_into(wc, p.hand, there, wide, wc.source)
        assert not rim.sweeps_into(wc, p.hand, plan(q_over, chosen.q_pre, fast, dq0=dq_over), wide, wc.source)
    finally:
        cell.close()


def test_the_rim_check_is_billed_as_planning_compute_without_moving_the_clock_in_budget_mode():
    """The check's measured time goes to the pick's planning compute and, with clock=budget, to its overrun; the
    cell time (and so the picks) stay as they were."""
    from binpick.cell import Cell
    from binpick.experiments.runner import make_proposer_from
    from binpick.observe.metrics import PickEvent

    cfg = load_config(overrides=["scene.objects=5", "scene.object_set=random_test", "seed=402"])
    cell = Cell(cfg, make_proposer_from(cfg))
    try:
        chosen = first_plan(cell, cfg)
        p = cell.ports
        ev = PickEvent(0, "failure", "no_grasp", 0.0, 0.0)
        before = p.clock.now_s
        with p.clock.attempt(ev):
            seg = rim.to_pregrasp(p, chosen, cell.moves.fast)
        assert seg.duration_s > 0
        assert ev.planning_measured_s > 0 and ev.overrun_s == pytest.approx(ev.planning_measured_s)
        assert p.clock.now_s == before
    finally:
        cell.close()

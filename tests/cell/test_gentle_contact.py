"""motion.gentle_contact: the stop-and-go descent slows for its last contact_m, at contact_speed_mps."""

import numpy as np
import pytest
from _helpers import first_plan

from binpick.cell import Cell
from binpick.cell.legs import timed
from binpick.config import load_config
from binpick.experiments.runner import make_proposer_from
from binpick.planning.motion import plan


def _tcp_speeds(wc, seg, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """The planned TCP's speed along a segment, and its distance to the segment's end."""
    ts = np.linspace(0.0, seg.duration_s, n)
    ps = np.array([wc.fk(seg.at(t)[0])[:3, 3] for t in ts])
    return np.linalg.norm(np.diff(ps, axis=0), axis=1) / np.diff(ts), np.linalg.norm(ps[1:] - ps[-1], axis=1)


@pytest.fixture(scope="module")
def gentle_cell():
    cfg = load_config(overrides=["scene.objects=10", "scene.object_set=random_test", "seed=400",
                                 "motion.contact_from=grasp"])  # fmt: skip
    cell = Cell(cfg, make_proposer_from(cfg))
    yield cfg, cell
    cell.close()


def test_the_last_leg_meets_the_pile_at_the_contact_speed_where_the_slow_limits_meet_it_fast(gentle_cell):
    cfg, cell = gentle_cell
    chosen = first_plan(cell, cfg)
    assert chosen is not None and chosen.q_near is not None and not chosen.blends
    m = cfg.motion
    fast, near = _tcp_speeds(cell.workcell, plan(chosen.q_pre, chosen.q_grasp, cell.moves.slow))
    gentle_limits = timed(cell.moves.slow, chosen.q_near, chosen.q_grasp, m.contact_m / m.contact_speed_mps)
    gentle, near_g = _tcp_speeds(cell.workcell, plan(chosen.q_near, chosen.q_grasp, gentle_limits))
    assert fast[near < 0.02].max() > 3 * m.contact_speed_mps  # the slow limits, all the way down
    assert gentle.max() < 1.3 * m.contact_speed_mps and gentle[near_g < 0.02].max() > 0.5 * m.contact_speed_mps
    assert cell.looks.contact_speed_mps == m.contact_speed_mps and chosen.near_m == m.contact_m


def test_the_default_descent_slows_above_the_surface_the_image_shows():
    m = load_config().motion
    assert m.gentle_contact and m.contact_from == "surface" and not m.blend


def test_from_the_surface_the_slow_leg_starts_above_what_the_image_shows_and_is_passed_at_the_contact_speed():
    """motion.contact_from "surface": q_near lies contact_margin_m above the checks' first contact (at most
    contact_m), and the descent passes it at the contact speed, both legs guarded."""
    from binpick.planning.motion import plan_legs

    cfg = load_config(overrides=["scene.objects=10", "scene.object_set=random_test", "seed=400",
                                 "motion.gentle_contact=true", "motion.contact_from=surface"])  # fmt: skip
    cell = Cell(cfg, make_proposer_from(cfg))
    try:
        chosen = first_plan(cell, cfg)
        m = cfg.motion
        first = chosen.grasp.info["first_contact_m"]
        assert chosen.near_m == pytest.approx(min(max(first + m.contact_margin_m, m.contact_margin_m), m.contact_m))
        assert chosen.near_m < m.contact_m  # the part's top lies well under 6 cm above the fingertips
        calls = []
        through = cell.executor.through

        def spy(legs, start=None, until=None, guard_all=False):
            calls.append((legs, until, guard_all))
            return through(legs, start, until, guard_all)

        cell.executor.through = spy
        with cell.clock.phase("motion"):
            cell.looks.approach(chosen, [])
        ((legs, until, guard_all),) = calls
        assert until is not None and guard_all and len(legs) == 2
        segs, _ = plan_legs(chosen.q_pre, legs)
        speed, near = _tcp_speeds(cell.workcell, segs[1])
        assert speed[0] == pytest.approx(m.contact_speed_mps, rel=0.3)  # passed at speed, not from rest
        assert speed.max() < 1.3 * m.contact_speed_mps
    finally:
        cell.close()


def test_the_ideal_cycle_times_the_gentle_descent_from_the_part_top_the_checks_would_see():
    """The ideal's grasp carries the first contact a deep grasp has (grasp depth plus the fingertips below the
    TCP), so its slow leg starts contact_margin_m above that, and it is timed at the contact speed."""
    from binpick.cell.cycle_bounds import GRASP_HEIGHT_M, ideal_cycle_s
    from binpick.perception import Grasp
    from binpick.perception.grasp import top_down_rotation

    ideals = {}
    for on in (True, False):
        cfg = load_config(overrides=["scene.objects=1", "scene.object_set=procedural", f"motion.gentle_contact={on}"])
        cell = Cell(cfg, make_proposer_from(cfg))
        try:
            ideals[on] = ideal_cycle_s(cell.bounds)
            if on:
                hand, m = cell.ports.hand, cfg.motion
                first = hand.grasp_depths_m[0] + hand.finger_below_tcp_m
                s = cell.workcell.source
                g = Grasp(s.center + [0.0, 0.0, GRASP_HEIGHT_M], top_down_rotation((1.0, 0.0)), 0.05, 1.0,
                          info={"first_contact_m": first})  # fmt: skip
                chosen = cell.planner.plan([(g, None)])
                assert chosen.near_m == pytest.approx(first + m.contact_margin_m)
                (legs,) = cell.looks.gentle_moves(chosen)  # passed at speed: one move
                slow_leg_s = chosen.near_m / m.contact_speed_mps
        finally:
            cell.close()
    assert ideals[True] > ideals[False] + 0.5 * slow_leg_s


def test_where_the_guard_stops_the_descent_the_pick_says_how_far_short_of_the_grasp(gentle_cell):
    """The event's short_mm: the encoders' TCP against the planned grasp, along the approach (last in this file:
    it moves the fixture's arm)."""
    cfg, cell = gentle_cell
    chosen = first_plan(cell, cfg)
    wc = cell.workcell
    T = wc.fk(chosen.q_grasp)
    T[:3, 3] -= chosen.rotation[:, 2] * 0.02  # 2 cm back up the approach
    q_short = wc.ik(T, chosen.q_grasp)
    assert q_short is not None
    wc.robot.reset_state(q_short, wc.robot.gripper_width())
    assert cell.cycle._short_mm(chosen) == pytest.approx(20.0, abs=3.0)
    wc.robot.reset_state(chosen.q_grasp, wc.robot.gripper_width())
    assert abs(cell.cycle._short_mm(chosen)) < 1.0

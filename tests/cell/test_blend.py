"""The blended cycle: the arm passes the pre-grasp and the lift's end at speed, the ideal and the physical
bound are computed for it, and the hand may turn with the base on the way to the release."""

import numpy as np
import pytest

from binpick.cell import Cell
from binpick.cell.cycle_bounds import GRASP_HEIGHT_M, bound_cycle_s, ideal_cycle_s
from binpick.cell.legs import lift_legs
from binpick.config import load_config
from binpick.experiments.runner import make_proposer_from
from binpick.perception import Grasp
from binpick.perception.grasp import top_down_rotation
from binpick.planning.motion import plan


@pytest.fixture(scope="module")
def cells():
    out = {}
    one = "motion.picks_per_view=1"
    variants = (
        ("new", ["motion.blend=true", "motion.release_turn=true", one]),
        ("old", [one]),
        ("view2", ["motion.picks_per_view=2"]),
    )
    for name, overrides in variants:
        cfg = load_config(overrides=["scene.objects=1", "scene.object_set=procedural", *overrides])
        out[name] = Cell(cfg, make_proposer_from(cfg))
    yield out
    for cell in out.values():
        cell.close()


def _plan(cell):
    s = cell.wc.source
    grasp = Grasp(s.center + [0.0, 0.0, GRASP_HEIGHT_M], top_down_rotation((1.0, 0.0)), 0.05, 1.0)
    return cell.planner.plan([(grasp, None)])


def test_the_blended_ideal_is_quicker_and_the_bound_quicker_still(cells):
    new, old = cells["new"], cells["old"]
    # 0.13 s in the default cell of issue 23; 0.056 s since issue 45, as the blended cycle stops where the reflex's
    # thresholds change (contact_m above the grasp, both ways)
    assert ideal_cycle_s(new.bounds) < ideal_cycle_s(old.bounds) - 0.03
    assert bound_cycle_s(new.bounds) < ideal_cycle_s(new.bounds)
    assert bound_cycle_s(new.bounds) == pytest.approx(
        bound_cycle_s(old.bounds)
    )  # the bound is the layout's, not the cycle's


def test_a_second_pick_from_the_same_view_skips_the_top_view_and_the_bound_bounds_it(cells):
    old, view2 = cells["old"], cells["view2"]
    chosen = _plan(old)
    # The reused pick goes straight from the release to the pre-grasp and pays one frame, no inference slot.
    full, both = ideal_cycle_s(old.bounds), ideal_cycle_s(view2.bounds)
    assert both < full - 0.3
    assert bound_cycle_s(view2.bounds) < both and bound_cycle_s(view2.bounds) == pytest.approx(
        bound_cycle_s(old.bounds)
    )
    assert chosen is not None


def test_a_blended_plan_has_its_contact_poses_and_passes_the_pre_grasp_moving_down(cells):
    cell = cells["new"]
    chosen = _plan(cell)
    assert chosen.blends and not _plan(cells["old"]).blends
    [(q_pre, dq_pre, _), (q_near, dq_near, _)], (q_grasp, dq_grasp, last) = cell.looks.descent_legs(chosen)
    _, J = cell.wc.chain.jacobian(q_pre)
    v = cell.wc.base_from_world[:3, :3].T @ (J @ dq_pre)[:3]  # TCP velocity in the world frame
    m = cell.cfg.motion
    assert v[2] == pytest.approx(-m.descent_speed_mps, rel=0.05) and np.hypot(v[0], v[1]) < 0.02
    # At rest where the contact phase begins and ends: the reflex's thresholds change only there.
    assert not np.any(dq_near) and not np.any(dq_grasp)
    # The last leg at the gentle descent's speed (motion.gentle_contact), from where it slows (contact_from).
    assert chosen.near_m == cell.planner.slows_at(chosen.grasp)
    assert plan(q_near, q_grasp, last).duration_s >= 0.95 * chosen.near_m / m.contact_speed_mps
    (_, dq_clear, _), (_, dq_lift, _) = lift_legs(cell.moves, chosen)
    assert not np.any(dq_clear)
    toward = chosen.q_release - chosen.q_lift
    assert float(dq_lift @ toward) > 0  # already heading for the release at the lift's end


def test_the_executor_carries_the_arm_through_a_waypoint_without_stopping(cells):
    cell = cells["new"]
    chosen = _plan(cell)
    ex = cell.executor
    ex.move(cell.wc.q_observe, cell.moves.fast)
    legs = cell.looks.descent_legs(chosen)[0][:1]  # observation pose -> pre-grasp, passing it moving down
    ex.through(legs)
    speed = np.linalg.norm(cell.wc.robot.dq())
    assert speed > 0.5 * np.linalg.norm(legs[0][1])


def test_the_release_turn_never_makes_the_transfer_slower(cells):
    new, old = cells["new"], cells["old"]
    a, b = _plan(new), _plan(old)
    assert new.planner._transfer_s(a.q_lift, a.q_release) <= old.planner._transfer_s(b.q_lift, b.q_release) + 1e-6


def test_the_ideal_pays_for_the_looks_of_re_perception():
    one = ["scene.objects=1", "scene.object_set=procedural", "motion.picks_per_view=1"]
    ideals = {}
    for name, extra in (
        ("none", []),
        ("move", ["perception.reperceive.enabled=true"]),
        ("stop", ["perception.reperceive.enabled=true", "perception.reperceive.capture=stop"]),
    ):
        cfg = load_config(overrides=[*one, *extra])
        cell = Cell(cfg, make_proposer_from(cfg))
        ideals[name] = ideal_cycle_s(cell.bounds)
        cell.close()
    # A look on the move costs its slots beyond the motion they overlap; one that stops costs them all, and the brake.
    assert ideals["none"] + 0.05 < ideals["move"] < ideals["stop"]

"""The blended cycle: the arm passes the pre-grasp and the lift's end at speed, the ideal and the physical
bound are computed for it, and the hand may turn with the base on the way to the release."""

import numpy as np
import pytest

from binpick.cell import Cell
from binpick.cell.ideal import GRASP_HEIGHT_M
from binpick.cell.looks import descent_legs, lift_legs
from binpick.config import load_config
from binpick.perception import Grasp
from binpick.perception.grasp import top_down_rotation
from binpick.runner import make_proposer_from


@pytest.fixture(scope="module")
def cells():
    out = {}
    variants = (("new", ["motion.blend=true", "motion.release_turn=true"]), ("old", []))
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
    assert new.ideal_cycle_s() < old.ideal_cycle_s() - 0.15
    assert new.bound_cycle_s() < new.ideal_cycle_s()
    assert new.bound_cycle_s() == pytest.approx(old.bound_cycle_s())  # the bound is the layout's, not the cycle's


def test_a_blended_plan_has_its_contact_poses_and_passes_the_pre_grasp_moving_down(cells):
    cell = cells["new"]
    chosen = _plan(cell)
    assert chosen.blends and not _plan(cells["old"]).blends
    (q_pre, dq_pre, _), (q_near, dq_near, _), (q_grasp, dq_grasp, _) = descent_legs(cell, chosen)
    _, J = cell.wc.chain.jacobian(q_pre)
    v = cell.wc.base_from_world[:3, :3].T @ (J @ dq_pre)[:3]  # TCP velocity in the world frame
    m = cell.cfg.motion
    assert v[2] == pytest.approx(-m.descent_speed_mps, rel=0.05) and np.hypot(v[0], v[1]) < 0.02
    assert np.linalg.norm(dq_near) < np.linalg.norm(dq_pre) and not np.any(dq_grasp)
    (_, dq_clear, _), (_, dq_lift, _) = lift_legs(cell, chosen)
    toward = chosen.q_release - chosen.q_lift
    assert float(dq_lift @ toward) > 0  # already heading for the release at the lift's end


def test_the_executor_carries_the_arm_through_a_waypoint_without_stopping(cells):
    cell = cells["new"]
    chosen = _plan(cell)
    ex = cell.executor
    ex.move(cell.wc.q_observe, cell.fast)
    legs = descent_legs(cell, chosen)[:1]  # observation pose -> pre-grasp, passing it moving down
    ex.through(legs)
    speed = np.linalg.norm(cell.wc.robot.dq())
    assert speed > 0.5 * np.linalg.norm(legs[0][1])


def test_the_release_turn_never_makes_the_transfer_slower(cells):
    new, old = cells["new"], cells["old"]
    a, b = _plan(new), _plan(old)
    assert new.planner._transfer_s(a.q_lift, a.q_release) <= old.planner._transfer_s(b.q_lift, b.q_release) + 1e-6

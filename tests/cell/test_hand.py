"""The hand and the reflex as a real cell has them (issue 45): the reflex stops the arm at a wall in free space,
the coupled fingers stall together on a pinned part and press it with no more than the motor's force, the
contact threshold bears that press, and the rubber pads cover the bars' faces and give like rubber."""

import xml.etree.ElementTree as ET

import numpy as np
import pybullet as p
import pytest

from binpick.cell import Cell
from binpick.cell.reflex import Reflex
from binpick.cell.workcell import top_down_tcp
from binpick.config import load_config
from binpick.description.hardware import (
    CARTESIAN_ACCEL_MPS2,
    HEAVIEST_PART_KG,
    GripperConfig,
    RobotConfig,
    grasp_force_rule_n,
)
from binpick.description.materials import pair_friction
from binpick.experiments.runner import make_proposer_from
from binpick.planning.motion import plan
from binpick.sim.fingers import robot_urdf


def _cell(*overrides):
    cfg = load_config(
        overrides=[
            "scene.objects=1",
            "scene.object_set=procedural",
            "seed=1",
            "perception.proposer=analytic",
            *overrides,
        ]
    )
    cell = Cell(cfg, make_proposer_from(cfg))
    c = cell.wc.world.client
    for o in cell.wc.objects:  # the tote to the test alone
        c.resetBasePositionAndOrientation(o.body, list(cell.wc.destination.center + [0, 0, 0.05]), [0, 0, 0, 1])
    return cell


def _pinned_box(cell, y_offset_m: float):
    """A fixed 30 mm wide box on the source floor, and the open hand straddling it `y_offset_m` off its centre
    along the closing line (so one finger meets it first), contact threshold set."""
    wc, ex, c = cell.wc, cell.executor, cell.wc.world.client
    floor = float(wc.roi()[0][2])
    cx, cy = wc.source.center[:2]
    box = c.createMultiBody(0, c.createCollisionShape(p.GEOM_BOX, halfExtents=[0.02, 0.015, 0.03]),
                            basePosition=[cx, cy, floor + 0.03])  # fmt: skip
    with cell.clock.phase("motion"):
        T = top_down_tcp([cx, cy + y_offset_m, floor + 0.15], (0.0, 1.0))
        q = wc.ik(T, wc.q_observe)
        ex.move(q, cell.moves.slow)
        T[2, 3] = floor + 0.035
        ex.move(wc.ik(T, q), cell.moves.slow)
        cell.reflex.start()
        cell.ports.reflex_phase("contact")
    cell.reflex.stage = "close"
    return box


def test_the_reflex_stops_the_arm_driven_into_the_tote_wall_at_carry_speed():
    cell = _cell()
    wc, ex = cell.wc, cell.executor
    floor = float(wc.roi()[0][2])
    cx, cy = wc.source.center[:2]
    wall_x = cx + wc.source.half_inner[0]
    q0 = wc.ik(top_down_tcp([wall_x - 0.12, cy, floor + 0.10], (0.0, 1.0)), wc.q_observe)
    ex.move(q0, cell.moves.fast)
    q1 = wc.ik(top_down_tcp([wall_x + 0.03, cy, floor + 0.10], (0.0, 1.0)), q0)
    seg = plan(wc.robot.q(), q1, cell.moves.carry)
    cell.reflex.start()
    cell.reflex.stage = "carry"
    touched = []
    steps = [0]

    def note() -> None:
        steps[0] += 1
        if not touched and wc.robot.touching(wc.source.body):
            touched.append(steps[0])

    cell.wc.world.before_step.append(note)
    with pytest.raises(Reflex) as stop:
        ex.follow(seg)
    assert cell.reflex.phase == "free" and stop.value.threshold_n == 20.0 and stop.value.force_n > 20.0
    assert touched and steps[0] - touched[0] <= 6  # the wall stopped it, within 25 ms of the first touch
    assert stop.value.stage == "carry"
    cell.close()


def test_the_coupled_fingers_stall_on_a_pinned_part_and_the_contact_threshold_bears_the_press():
    cell = _cell()
    box = _pinned_box(cell, 0.02)  # the -y finger meets the box after 5 mm, the other is 40 mm from it
    robot, c = cell.wc.robot, cell.wc.world.client
    with cell.clock.phase("gripper"):
        cell.executor.grip(0.0)  # no Reflex: 100 N bears it
    left, right = (s[0] for s in c.getJointStates(robot.body, robot.fingers))
    assert abs(left - right) < 0.001 and left > 0.03  # stalled together, short of the far side
    press = sum(cp[9] for cp in c.getContactPoints(robot.body, box))
    force = cell.cfg.robot.gripper.force_n
    # One finger carries the motor's whole force (both fingers' share), and the arm feels it.
    assert 1.6 * force < press <= 2.05 * force
    assert cell.reflex.pressed_n == pytest.approx(press, rel=0.1) and cell.reflex.pressed_n < 100.0
    assert cell.reflex.pressed_by_stage["close"] == cell.reflex.pressed_n  # the report names the close
    cell.close()


def test_the_same_press_trips_the_free_space_threshold():
    cell = _cell()
    _pinned_box(cell, 0.02)
    cell.ports.reflex_phase("free")
    with pytest.raises(Reflex) as stop:
        cell.executor.grip(0.0)
    assert stop.value.threshold_n == 20.0 and stop.value.stage == "close"
    cell.close()


def _squeezed_depth(*overrides) -> tuple[list, list, list, float]:
    """Close on a fixed box (both fingers together), squeeze, and watch 0.75 s: forces, widths, pad depths."""
    cell = _cell("robot.reflex.enabled=false", *overrides)
    box = _pinned_box(cell, 0.0)
    robot, c = cell.wc.robot, cell.wc.world.client
    with cell.clock.phase("gripper"):
        cell.executor.grip(0.0)
    forces, widths, depths = [], [], []
    for _ in range(180):
        cell.clock.step()
        cps = c.getContactPoints(robot.body, box)
        forces.append(sum(cp[9] for cp in cps))
        widths.append(robot.gripper_width())
        depths.append(max((-cp[8] for cp in cps), default=0.0))
    k = cell.cfg.robot.gripper.pad_stiffness_n_m
    cell.close()
    return forces, widths, depths, k


def test_the_pads_give_like_rubber_and_rest_without_jitter():
    forces, widths, depths, k = _squeezed_depth()
    force = 2 * GripperConfig().force_n  # both pads on the box
    assert np.mean(forces[-60:]) == pytest.approx(force, rel=0.02)
    # Each pad sinks as its spring says (30 N / 6.5e5 N/m = 0.046 mm), not the rigid contact's next to nothing.
    sink = np.mean(depths[-60:])
    assert 0.5 * force / 2 / k < sink < 2 * force / 2 / k
    assert np.ptp(forces[-60:]) < 0.01 * force and np.ptp(widths[-60:]) < 2e-5  # at rest: no jitter
    _, _, rigid, _ = _squeezed_depth("robot.gripper.pad_stiffness_n_m=null")
    assert np.mean(rigid[-60:]) < 0.5 * sink


def test_the_long_fingers_are_padded_over_their_whole_inner_face():
    def pads(**gripper):
        urdf = robot_urdf(RobotConfig(gripper=GripperConfig(**gripper)))
        root = ET.parse(urdf).getroot()
        return [
            [float(v) for v in c.find("geometry/box").get("size").split()]
            for link in root.iter("link")
            if link.get("name", "").endswith("_pad")
            for c in link.findall("collision")
        ]

    face, tip = pads(), pads(pads="tip")
    assert len(face) == 2 and all(s[0] == pytest.approx(0.020) and s[2] == pytest.approx(0.05) for s in face)
    assert all(s[0] == pytest.approx(0.018) and s[2] == pytest.approx(0.02) for s in tip)


def test_the_grasp_force_follows_the_sizing_rule_and_the_hands_least():
    mu = pair_friction("rubber_pad", "abs")
    needed = grasp_force_rule_n(HEAVIEST_PART_KG, CARTESIAN_ACCEL_MPS2, mu, 2.0)
    assert needed == pytest.approx(0.22 * (9.81 + 13.0) * 2 / (2 * 1.162), rel=1e-3)  # 4.3 N
    assert GripperConfig().force_n == 30.0  # the Franka Hand's least: the rule asks for less
    with pytest.raises(ValueError):
        GripperConfig(force_n=10.0)  # below what the hand's grasp() applies

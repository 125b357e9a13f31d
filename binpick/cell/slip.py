"""Sensing the hold: the finger width through the first centimetres of the lift tells a real cell that the part
is slipping, before it carries nothing to the destination.

With force-controlled fingers the pads follow a part that slides: the width shrinks as the jaw closes on a
narrower section, or falls to nothing when the part is gone. When it drops by `hold.slip_width_m` while the
hand is still within `hold.sense_m` of the grasp, the cell stops the lift and grasps again from where the hand
is: back down to the grasp, `hold.deeper_m` deeper (pads lower on the part, nearer its widest section),
open, close, and lift again. Once per pick. Only the width and the arm's own joint states are read.
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from binpick.cell.legs import out_legs
from binpick.cell.workcell import HELD_MIN_WIDTH_M
from binpick.core.base_config import Strict
from binpick.core.geometry import pose_matrix
from binpick.description.hand import HandGeometry
from binpick.planning.motion import plan


def lift(p, hc: HoldConfig, chosen, ev) -> None:
    """The lift from the grasp to the lift pose, watching the width; one re-grasp where the part slips (the
    referee notes what the re-grasp holds). `p`: the cell's ports; `hc`: the hold section."""
    ex, robot, slow, up = p.executor, p.wc.robot, p.moves.slow, p.moves.lift
    if not hc.enabled or robot.gripper_width() < HELD_MIN_WIDTH_M:
        if chosen.q_out is None:
            ex.move(chosen.q_lift, up)
        else:
            ex.through(out_legs(p.moves, p.planner, chosen))
            ex.settle(chosen.q_lift)
        return
    closed_m = robot.gripper_width()
    grasp_z = float(robot.tcp_pose()[0][2])

    def slipping() -> bool:
        near = float(robot.tcp_pose()[0][2]) - grasp_z <= hc.sense_m
        return near and robot.gripper_width() < closed_m - hc.slip_width_m

    felt = out_straight(p, OUT_M, slipping)
    if not felt:
        _, felt = ex.follow(plan(robot.q(), chosen.q_lift, up, dq0=robot.dq()), until=slipping)
    if not felt:
        ex.settle(chosen.q_lift)
        return
    width = robot.gripper_width()
    ev.regrasp = {
        "felt_above_grasp_mm": round((float(robot.tcp_pose()[0][2]) - grasp_z) * 1000, 1),
        "width_drop_mm": round((closed_m - width) * 1000, 1),
    }
    hand = p.hand
    q_again = _deeper(p.wc, hand, chosen, hc.deeper_m)
    with p.clock.phase("gripper"):
        ex.grip(min(chosen.grasp.width_m + hand.open_margin_m, hand.max_width_m))
    with p.clock.phase("motion"):
        ex.descend(q_again, slow, chosen.rotation[:, 2])
    with p.clock.phase("gripper"):
        ex.grip(0.0)
    p.referee.closed(ev)
    ev.regrasp["felt_after"] = robot.gripper_width() >= HELD_MIN_WIDTH_M
    ev.closed_width_m = round(robot.gripper_width(), 4)
    with p.clock.phase("motion"):
        ex.move(chosen.q_lift, up)


OUT_M = 0.005  # the first lift leg: along the joint-space line to a pose this far straight up


def out_straight(p, up_m: float, until) -> bool:
    """Up out of the grasp by up_m along the straight line in joint space, watched by `until`; True where it
    fired. The lift to the lift pose, a time-synchronised joint move, starts by dipping the hand 0.2 mm: into a
    part squeezed against the floor that is a press of 38 N on rigid pads, where no real cell's Cartesian move
    out of a pile presses at all. Over 5 mm the joint line bows by microns (over 3 cm by 0.06 mm: 23 N)."""
    ex, robot = p.executor, p.wc.robot
    pos, quat = robot.tcp_pose()
    T0 = pose_matrix(pos, quat)
    T1 = T0.copy()
    T1[2, 3] += up_m
    q_up = p.wc.ik(T1, robot.q())
    if q_up is None:
        return False
    _, fired = ex.follow(plan(robot.q(), q_up, p.moves.lift, dq0=robot.dq(), straight=True), until=until)
    return fired


def _deeper(wc, hand: HandGeometry, chosen, deeper_m: float) -> np.ndarray:
    """The grasp pose lowered along the approach, where IK reaches it and the fingertips stay above the floor."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = chosen.rotation, chosen.grasp.position + chosen.rotation[:, 2] * deeper_m
    floor = float(wc.roi()[0][2]) + hand.finger_below_tcp_m + 0.003
    if T[2, 3] < floor:
        return chosen.q_grasp
    q = wc.ik(T, chosen.q_grasp)
    return chosen.q_grasp if q is None else q


class HoldConfig(Strict):
    """Sensing the hold in the lift by the finger width, and grasping again where the part slips (cell/slip.py)."""

    enabled: bool = Field(
        False,
        description="Watch the width in the lift and re-grasp once where it falls. Off since issue 45: under the "
        "reflex's contact threshold the re-grasp's second descent lands a finger on a part that has moved, and the "
        "width falls in the first millimetres of the lift as the grip settles, not only where a part slips "
        "(docs/tuning.md, seeds 400-403).",
    )
    slip_width_m: float = Field(0.003, gt=0, le=0.04, description="A fall of the width this large is a slip.")
    sense_m: float = Field(0.03, gt=0, le=0.25, description="How far above the grasp the lift is watched.")
    deeper_m: float = Field(
        0.005, ge=0, le=0.03, description="The re-grasp goes this much deeper along the approach than the first."
    )

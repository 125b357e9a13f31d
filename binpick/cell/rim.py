"""The fast move to the pre-grasp, checked against the source tote as it was installed.

The joint-space move from the observation pose to a pre-grasp near a wall can swing a finger over the rim
and into it (pile5 300-319: five reflexes, each a finger on the rim 12-14 cm above the grasp). The shared checks
clear the descent from the pre-grasp down, not the move to it. Here the fingers' sweep along that move is tested
against the tote's own surface (description/tote.py, the drawing an integrator enters at commissioning). Where
it comes within RIM_MARGIN_M, the arm goes through a pose straight above the pre-grasp, its fingertips that far
over the rim, and down from there, as a teach-pendant program adds an approach point above a bin.
"""

from __future__ import annotations

import time

import numpy as np

from binpick.planning.motion import Segment, plan

RIM_MARGIN_M = 0.02  # a placement tolerance of the tote, and the fingers' 1-2 cm bow off the planned path
SAMPLES = 40  # along the move: 2.5 cm apart at 1 m/s over a second
DOWN_SPEED_MPS = 0.25  # the TCP's speed straight down through the pose over the rim (then the move goes on to rest)


def finger_points(hand, width_m: float) -> np.ndarray:
    """Corners of both fingers in the TCP frame (x across, y the opening, z the approach), at an opening."""
    half = width_m / 2
    xs = (-hand.finger_width_m / 2, hand.finger_width_m / 2)
    zs = (hand.finger_below_tcp_m, hand.finger_below_tcp_m - hand.finger_length_m)
    return np.array(
        [[x, s * y, z] for s in (1, -1) for y in (half, half + hand.finger_thick_m) for x in xs for z in zs]
    )


def into_tote(tote, points_world: np.ndarray, margin_m: float = RIM_MARGIN_M) -> bool:
    """Whether any point lies within margin_m of the tote's walls or rim (the floor is the checks' business):
    below the tote's inner surface where it stands within margin_m, sideways, of the point, and inside its outer
    walls, grown by the margin."""
    shape = tote.shape
    rel = np.asarray(points_world, dtype=float) - tote.center
    (ax, ay), w = shape.rim, shape.wall_m
    near = (np.abs(rel[:, 0]) < ax + w + margin_m) & (np.abs(rel[:, 1]) < ay + w + margin_m)
    if not near.any():
        return False
    xy = rel[near, :2]
    steps = [(0.0, 0.0), (margin_m, 0.0), (-margin_m, 0.0), (0.0, margin_m), (0.0, -margin_m)]
    wall = np.max([shape.surface_z(xy + d) for d in steps], axis=0)
    rises = wall > shape.surface_z(np.zeros((1, 2)))[0] + 1e-6  # a wall, not the floor
    return bool(np.any(rises & (rel[near, 2] < wall + margin_m)))


def sweeps_into(wc, hand, seg, width_m: float, tote) -> bool:
    """Whether the fingers, opened to width_m, come within RIM_MARGIN_M of the tote anywhere on seg."""
    pts = finger_points(hand, width_m)
    for t in np.linspace(0.0, seg.duration_s, SAMPLES):
        T = wc.fk(seg.at(t)[0])
        if into_tote(tote, pts @ T[:3, :3].T + T[:3, 3]):
            return True
    return False


def over_rim(wc, planner, hand, chosen, tote, cap) -> tuple[np.ndarray, np.ndarray] | None:
    """The pose straight above the pre-grasp whose lowest fingertip is RIM_MARGIN_M over the rim, moving straight
    down at DOWN_SPEED_MPS, as (q, dq); None where the pre-grasp already lies that high or IK fails."""
    T = chosen.pose(wc.cfg.motion.pregrasp_m)
    pts = finger_points(hand, 0.0) @ chosen.rotation.T
    lowest = T[2, 3] + float(pts[:, 2].min())
    rise = float(tote.center[2]) + tote.shape.height_m + RIM_MARGIN_M - lowest
    if rise <= 0:
        return None
    T[2, 3] += rise
    q = wc.ik(T, chosen.q_pre)
    if q is None:
        return None
    return q, planner.joint_velocity(q, [0.0, 0.0, -DOWN_SPEED_MPS], cap)


def to_pregrasp(p, chosen, limits) -> Segment:
    """The move from the arm's state to chosen's pre-grasp. Where the fingers would sweep within RIM_MARGIN_M of
    the source tote, the arm first tracks the way to the pose over the rim, and the move returned goes on from
    there; else it is the direct move. The fingers count open to the wider of what the gripper reads and the
    grasp's opening."""
    ex, wc = p.executor, p.wc
    robot = wc.robot
    seg = plan(robot.q(), chosen.q_pre, limits, dq0=robot.dq())
    if not wc.cfg.motion.rim_check:
        return seg
    t0 = time.perf_counter()
    width = max(robot.gripper_width(), chosen.grasp.width_m + p.hand.open_margin_m)
    over = (
        over_rim(wc, p.planner, p.hand, chosen, wc.source, limits.velocity)
        if sweeps_into(wc, p.hand, seg, width, wc.source)
        else None
    )
    _bill(p, time.perf_counter() - t0)
    if over is None:
        return seg
    ex.follow(plan(robot.q(), over[0], limits, dq0=robot.dq(), dq1=over[1]))
    return plan(over[0], chosen.q_pre, limits, dq0=over[1])


def _bill(p, measured_s: float) -> None:
    """The check is planning compute with no slot of its own: with clock=budget its measured time is an overrun
    (reported, and charged in mpph_with_overrun), so the picks stay the same on every machine; with
    clock=measured it is clock time."""
    clock = p.clock
    if clock.ledger is None:  # outside an attempt time passes unbilled (clock.py)
        return
    clock.ledger.planning_measured_s += measured_s
    with clock.phase("planning"):
        clock.charge_unstepped(clock.split(measured_s, 0.0)[1])  # no physics steps: the arm's command stands

"""The blended cycle's legs: the descent from the observation pose through the pre-grasp, and the lift out of the
pile on toward the release, as joint targets with velocities and limits (the cycle, the looks and the cycle
bounds take them from here)."""

from __future__ import annotations

import numpy as np

from binpick.core.geometry import snap
from binpick.planning.motion import Limits


def descent_legs(moves, planner, descent_speed_mps: float, chosen, contact_speed_mps: float | None = None):
    """(position, velocity, limits) targets from the observation pose down to rest at q_near (near_m above the
    grasp), blended through the pre-grasp; and the last leg, to the grasp, on its own (the reflex's thresholds
    change between the two, with the arm at rest): at the TCP's contact_speed_mps where given (gentle_contact),
    else at the slow limits. `moves`: the cell's MotionLimits."""
    approach, fast = chosen.rotation[:, 2], moves.fast
    dq_pre = planner.joint_velocity(chosen.q_pre, approach * descent_speed_mps, fast.velocity)
    zero = np.zeros_like(chosen.q_grasp)
    last = moves.slow
    if contact_speed_mps is not None:
        last = timed(moves.slow, chosen.q_near, chosen.q_grasp, chosen.near_m / contact_speed_mps)
    return [(chosen.q_pre, dq_pre, fast), (chosen.q_near, zero, fast)], (chosen.q_grasp, zero, last)


def lift_legs(moves, chosen) -> tuple[tuple, tuple]:
    """Targets from the grasp to the lift's end: slowly out of the pile to rest at contact_m (where the reflex's
    thresholds go back to free space), then at full speed, passing the lift's end already heading for the
    release."""
    # Half speed toward the release at the lift's end: ruckig carries the arm on without a stop.
    dq_lift = heading(chosen.q_lift, chosen.q_release, moves.fast.velocity, 0.5)
    return (chosen.q_clear, np.zeros_like(chosen.q_clear), moves.lift), (chosen.q_lift, dq_lift, moves.fast)


OUT_SPEED_MPS = 0.2  # the TCP's speed up through q_out: well inside what the lift's limits reach over a few cm


def out_legs(moves, planner, chosen) -> list[tuple]:
    """The stop-and-go lift with motion.lift_slow_m: at the lift's limits up to q_out, passed moving straight up,
    then at the carry's limits to rest at the lift's end."""
    dq_out = planner.joint_velocity(chosen.q_out, [0.0, 0.0, OUT_SPEED_MPS], moves.lift.velocity)
    return [(chosen.q_out, dq_out, moves.lift), (chosen.q_lift, np.zeros_like(chosen.q_lift), moves.carry)]


def heading(q_from: np.ndarray, q_to: np.ndarray, cap: np.ndarray, frac: float) -> np.ndarray:
    """A joint velocity from q_from straight toward q_to, its fastest joint at `frac` of its cap (or one
    second to get there, if slower)."""
    toward = q_to - q_from
    return toward * min(frac * float(np.min(cap / np.maximum(np.abs(toward), 1e-9))), 1.0)


def timed(limits: Limits, q_from: np.ndarray, q_to: np.ndarray, duration_s: float) -> Limits:
    """`limits` with each joint's speed capped by its own travel over duration_s: the joints arrive together and
    the TCP keeps about the leg's mean speed (a cap by each joint's share of the TCP's speed lets a joint that the
    two IK solutions set apart crawl)."""
    travel = np.abs(np.asarray(q_to) - np.asarray(q_from))
    cap = np.clip(travel / duration_s, 0.02 * limits.velocity, limits.velocity)
    return Limits(snap(cap), limits.acceleration, limits.jerk)

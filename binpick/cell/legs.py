"""The blended cycle's legs: the descent from the observation pose through the pre-grasp, and the lift out of the
pile on toward the release, as joint targets with velocities and limits (the cycle, the looks and the cycle
bounds take them from here)."""

from __future__ import annotations

import numpy as np


def descent_legs(cell, chosen) -> tuple[list, tuple]:
    """(position, velocity, limits) targets from the observation pose down to rest at contact_m above the grasp,
    blended through the pre-grasp; and the last leg, to the grasp, on its own (the reflex's thresholds change
    between the two, with the arm at rest)."""
    m, approach = cell.cfg.motion, chosen.rotation[:, 2]
    cap = cell.fast.velocity
    dq_pre = cell.planner.joint_velocity(chosen.q_pre, approach * m.descent_speed_mps, cap)
    zero = np.zeros_like(chosen.q_grasp)
    return [(chosen.q_pre, dq_pre, cell.fast), (chosen.q_near, zero, cell.fast)], (chosen.q_grasp, zero, cell.slow)


def lift_legs(cell, chosen) -> tuple[tuple, tuple]:
    """Targets from the grasp to the lift's end: slowly out of the pile to rest at contact_m (where the reflex's
    thresholds go back to free space), then at full speed, passing the lift's end already heading for the
    release."""
    cap = cell.fast.velocity
    # Half speed toward the release at the lift's end: ruckig carries the arm on without a stop.
    dq_lift = heading(chosen.q_lift, chosen.q_release, cap, 0.5)
    return (chosen.q_clear, np.zeros_like(chosen.q_clear), cell.slow), (chosen.q_lift, dq_lift, cell.fast)


def heading(q_from: np.ndarray, q_to: np.ndarray, cap: np.ndarray, frac: float) -> np.ndarray:
    """A joint velocity from q_from straight toward q_to, its fastest joint at `frac` of its cap (or one
    second to get there, if slower)."""
    toward = q_to - q_from
    return toward * min(frac * float(np.min(cap / np.maximum(np.abs(toward), 1e-9))), 1.0)

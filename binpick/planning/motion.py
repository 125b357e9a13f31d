"""Jerk-limited, time-optimal joint trajectories from ruckig."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Synchronization, Trajectory

from binpick.core.errors import BinpickError
from binpick.core.geometry import snap


@dataclass(frozen=True)
class Limits:
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    @classmethod
    def of(cls, robot) -> Limits:
        """A robot config's joint velocity, acceleration and jerk limits."""
        return cls(np.array(robot.max_velocity), np.array(robot.max_acceleration), np.array(robot.max_jerk))

    def scaled(self, frac: float) -> Limits:
        # Scaling all three keeps the profile shape; time stretches by between frac ** (-1/3) and 1/frac.
        return Limits(self.velocity * frac, self.acceleration * frac, self.jerk * frac)

    def gentle(self, frac: float) -> Limits:
        """The same top speed, reached and shed more gently: acceleration and jerk scaled by frac."""
        return Limits(self.velocity, self.acceleration * frac, self.jerk * frac)


@dataclass
class Segment:
    """One timed motion: sample it with `at(t)` for positions, velocities and accelerations."""

    trajectory: Trajectory
    duration_s: float

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = min(max(t, 0.0), self.duration_s)
        pos, vel, acc = self.trajectory.at_time(t)
        return np.asarray(pos), np.asarray(vel), np.asarray(acc)

    def steps(self, dt: float) -> int:
        """Control steps of length dt that reach the end."""
        return max(1, int(np.ceil(self.duration_s / dt)))

    def sample(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Times, positions, velocities and accelerations on a grid of step dt, ending at the duration."""
        times = np.minimum(np.arange(1, self.steps(dt) + 1) * dt, self.duration_s)
        states = [self.at(t) for t in times]
        return times, *(np.array(s) for s in zip(*states))


def plan(
    q0,
    q1,
    limits: Limits,
    dq0=None,
    ddq0=None,
    dq1=None,
    straight: bool = False,
) -> Segment:
    """Time-optimal motion from a (possibly moving) state to a target, within velocity/accel/jerk limits.
    `straight`: every joint's profile a scaled copy of the others' (ruckig's phase synchronisation), so that
    from rest to rest the arm moves along the straight line in joint space; time-synchronised profiles of
    different shapes start some joints first, which dips the hand at the start of a lift."""
    return _solve(q0, q1, limits, dq0, ddq0, dq1, phase=straight)


def plan_legs(q0, legs, dq0=None, ddq0=None) -> tuple[list[Segment], tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Segments through (position, velocity, limits) targets in turn, each planned from the last target's
    state, so a target with a velocity is passed without a stop; and the state the last one reaches."""
    n = len(q0)
    q = np.asarray(q0)
    dq = np.zeros(n) if dq0 is None else np.asarray(dq0)
    ddq = np.zeros(n) if ddq0 is None else np.asarray(ddq0)
    segments = []
    for q_next, dq_next, limits in legs:
        segments.append(plan(q, q_next, limits, dq0=dq, ddq0=ddq, dq1=dq_next))
        q, dq, ddq = np.asarray(q_next), np.asarray(dq_next), np.zeros(n)
    return segments, (q, dq, ddq)


def brake(q0, dq0, ddq0, limits: Limits) -> Segment:
    """The quickest jerk-limited stop from a moving state; it ends at rest wherever that takes the arm."""
    return _solve(q0, q0, limits, dq0, ddq0, None, ControlInterface.Velocity)


def _solve(q0, q1, limits, dq0, ddq0, dq1, interface=ControlInterface.Position, phase=False) -> Segment:
    n = len(q0)
    zeros = np.zeros(n)
    inp = InputParameter(n)
    # Snapped: a target velocity from a pseudo-inverse carries LAPACK rounding noise.
    inp.current_position = list(snap(q0))
    inp.current_velocity = list(snap(zeros if dq0 is None else dq0))
    inp.current_acceleration = list(snap(zeros if ddq0 is None else ddq0))
    inp.target_position = list(snap(q1))
    # Snapping may round a velocity at its limit a grid step past it, which ruckig refuses.
    inp.target_velocity = list(np.clip(snap(zeros if dq1 is None else dq1), -limits.velocity, limits.velocity))
    inp.target_acceleration = list(zeros)
    inp.max_velocity = list(limits.velocity)
    inp.max_acceleration = list(limits.acceleration)
    inp.max_jerk = list(limits.jerk)
    inp.control_interface = interface
    if phase:
        inp.synchronization = Synchronization.Phase
    traj = Trajectory(n)
    result = Ruckig(n).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise BinpickError(f"ruckig could not plan the motion ({result}); check the limits and targets")
    return Segment(traj, float(traj.duration))

"""The Panda's collision reflex during a pick attempt (issues 37, 45): the robot stops itself where the external
force on the hand passes libfranka's threshold, and the cell pays to clear the error before it moves again.

The monitor watches every physics step of an attempt (and of the ladder's pushes and drags), records the peak
force, and raises Reflex the step the force has stayed above the threshold for `hold_s`. The threshold is the
free-space one or the contact one (description/hardware.py ReflexConfig); the cell changes it only with the arm at rest,
as libfranka's setCollisionBehavior allows, and each change costs `switch_s` on the clock. The cycle catches a
Reflex (cycle.py): the arm holds, the error is cleared (recovery time), the fingers open and the arm backs away.
"""

from __future__ import annotations

from collections import deque

import numpy as np

PHASES = ("free", "contact")
STILL_RAD_S = 0.02  # fastest joint at most this: the arm is at rest, and libfranka takes a new setting
REST_MAX_S = 0.5  # how long the cell holds for the arm to come to rest before it switches all the same


class Reflex(Exception):  # noqa: N818 (what the robot does, as libfranka names it)
    """The robot stopped itself: the external force passed the collision threshold."""

    def __init__(self, force_n: float, stage: str, threshold_n: float):
        super().__init__(f"collision reflex at {force_n:.0f} N (threshold {threshold_n:.0f} N) during the {stage}")
        self.force_n, self.stage, self.threshold_n = force_n, stage, threshold_n


class Monitor:
    def __init__(self, robot, cfg, dt: float):
        self.robot, self.cfg = robot, cfg
        self.need = max(1, int(round(cfg.hold_s / dt)))
        self.phase = "free"  # the threshold set on the robot: it stays set between attempts, as on the real arm
        self.switches = 0
        self.unsettled = 0  # switches made with the arm still above STILL_RAD_S after REST_MAX_S of holding
        self._reset()
        self.active = False

    @property
    def threshold_n(self) -> float:
        return self.cfg.threshold_n(self.phase)

    def _reset(self) -> None:
        self.active, self.armed = True, self.cfg.enabled
        self.stage = "approach"  # the cycle names the part of the attempt it is in, for the record
        self.peak_n = 0.0  # the largest force of any step (a rigid contact's first step spikes)
        self.pressed_by_stage: dict[str, float] = {}  # the largest force held for hold_s in each stage the cycle named
        self._recent: deque[float] = deque(maxlen=self.need)  # the last hold_s of per-axis forces

    @property
    def pressed_n(self) -> float:
        """The largest force held for hold_s in the attempt: what the reflex bounds."""
        return max(self.pressed_by_stage.values(), default=0.0)

    def start(self) -> None:
        self._reset()

    def disarm(self) -> None:
        """The robot is in its reflex, or backing away after it: the force is still recorded."""
        self.armed = False

    def stop(self) -> None:
        self.active = False

    def switch(self, phase: str, executor) -> None:
        """Set the threshold of `phase` with the arm at rest (libfranka refuses a new setting during a motion):
        hold until the arm comes to rest, then through the switch. Nothing to do where it is set. The motion has
        ended when this is called; an arm that a part in the fingers still sways after REST_MAX_S of holding is
        switched all the same, as libfranka would (no motion generator runs), and counted in `unsettled`."""
        if phase not in PHASES:
            raise ValueError(f"unknown reflex phase {phase!r}")
        if phase == self.phase:
            return
        if not executor.come_to_rest(STILL_RAD_S, REST_MAX_S):
            self.unsettled += 1
        executor.hold(self.cfg.switch_s)
        self.phase = phase
        self.switches += 1
        self._recent.clear()  # a window of the old threshold's readings is not the new one's

    def __call__(self) -> None:
        """After each physics step."""
        if not self.active:
            return
        f = self.robot.external_force()
        self.peak_n = max(self.peak_n, float(np.linalg.norm(f)))
        self._recent.append(float(np.max(np.abs(f))))  # libfranka's thresholds are per axis
        if len(self._recent) < self.need:
            return
        held = min(self._recent)
        self.pressed_by_stage[self.stage] = max(self.pressed_by_stage.get(self.stage, 0.0), held)
        if self.armed and held > self.threshold_n:
            self.armed = False
            raise Reflex(self._recent[-1], self.stage, self.threshold_n)

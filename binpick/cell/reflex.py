"""The Panda's collision reflex during a pick attempt (issue 37): the robot stops itself where the external
force on the hand passes libfranka's threshold, and the cell pays to clear the error before it moves again.

The monitor watches every physics step of an attempt, records the attempt's peak force, and raises Reflex
the step the force has stayed above the threshold for `hold_s`. The cycle catches it (cycle.py): the arm
holds, the error is cleared (recovery time), the fingers open and the arm backs away; the attempt fails.
"""

from __future__ import annotations

from collections import deque

import numpy as np


class Reflex(Exception):  # noqa: N818 (what the robot does, as libfranka names it)
    """The robot stopped itself: the external force passed the collision threshold."""

    def __init__(self, force_n: float, stage: str):
        super().__init__(f"collision reflex at {force_n:.0f} N during the {stage}")
        self.force_n, self.stage = force_n, stage


class Monitor:
    def __init__(self, robot, cfg, dt: float):
        self.robot, self.cfg = robot, cfg
        self.need = max(1, int(round(cfg.hold_s / dt)))
        self._reset()
        self.active = False

    def _reset(self) -> None:
        self.active, self.armed = True, self.cfg.enabled
        self.stage = "approach"  # the cycle names the part of the attempt it is in, for the record
        self.peak_n = 0.0  # the largest force of any step (a rigid contact's first step spikes)
        self.pressed_n = 0.0  # the largest force held for hold_s: what the reflex bounds
        self._recent: deque[float] = deque(maxlen=self.need)  # the last hold_s of per-axis forces

    def start(self) -> None:
        self._reset()

    def disarm(self) -> None:
        """The robot is in its reflex, or backing away after it: the force is still recorded."""
        self.armed = False

    def stop(self) -> None:
        self.active = False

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
        self.pressed_n = max(self.pressed_n, held)
        if self.armed and held > self.cfg.force_n:
            self.armed = False
            raise Reflex(self._recent[-1], self.stage)

"""The narrow ports: what the cycle's rooms (the cycle, the looks on the approach, the ladder and its rungs, slip
sensing, the legs, the cycle bounds) use of the cell, as one record of handles built once by the Cell. Each room
takes its own config sections beside this, never the root config."""

from __future__ import annotations

from dataclasses import dataclass

from binpick.cell.clock import Clock
from binpick.cell.executor import Executor
from binpick.cell.motion import MotionLimits
from binpick.cell.planner import Planner
from binpick.cell.referee.truth import Referee
from binpick.cell.reflex import Monitor
from binpick.cell.sensing import Sensing
from binpick.cell.workcell import Workcell
from binpick.description.hand import HandGeometry
from binpick.observe.events import Observers


@dataclass(frozen=True)
class Ports:
    wc: Workcell  # the physical cell: robot, camera, totes, IK
    hand: HandGeometry  # the hand as configured (its stroke is the gripper's)
    clock: Clock
    executor: Executor  # the arm under motor control, the gripper, the camera
    moves: MotionLimits  # the limits of each kind of move
    planner: Planner
    sense: Sensing  # perceive and plan, on the clock
    referee: Referee  # the door to ground truth: notes for the report, never a decision
    reflex: Monitor
    observers: Observers

    def reflex_phase(self, phase: str) -> None:
        """Set the collision thresholds of a phase ("free" or "contact"), with the arm at rest (reflex.py)."""
        self.reflex.switch(phase, self.executor)

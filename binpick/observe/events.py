"""What the cell tells its observers. Observers (the rerun recorder, the progress line) receive these and
nothing else: no observer holds the cell or calls the simulator.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass
class EpisodeStarted:
    time_s: float
    scene: object  # sim.workcell.SceneInfo


@dataclass
class StateTick:
    """Link and object poses, every LOG_EVERY_S of cell time, for observers whose `wants_ticks` is true."""

    time_s: float
    links: dict  # link index: Pose
    objects: dict  # body: Pose


@dataclass
class Perceived:
    """A look at the pile, what the proposer found in it, and the grasp the planner chose (or None)."""

    time_s: float
    frame: object  # geometry.Frame
    grasps: list
    chosen: object | None
    maps: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class Looked:
    """An extra look during the approach: what it saw, and the grasp before and after it."""

    time_s: float
    frame: object
    grasps: list
    before: object
    after: object
    maps: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class PickDone:
    time_s: float
    event: object  # metrics.PickEvent


@dataclass
class RecoveryDone:
    time_s: float
    recovery: object  # metrics.Recovery


class Observer(Protocol):
    def notify(self, event) -> None: ...


class Observers:
    """Fan-out, in subscription order. Ticks cost pose queries, so they go only to those that ask."""

    def __init__(self, observers=()):
        self.all = [o for o in observers if o is not None]
        self.wall_s = [0.0] * len(self.all)  # each observer's own time, for the report's timing

    @property
    def wants_ticks(self) -> bool:
        return any(getattr(o, "wants_ticks", False) for o in self.all)

    def notify(self, event) -> None:
        for i, o in enumerate(self.all):
            if isinstance(event, StateTick) and not getattr(o, "wants_ticks", False):
                continue
            t0 = time.perf_counter()
            o.notify(event)
            self.wall_s[i] += time.perf_counter() - t0

    def spent_s(self, observer) -> float:
        """Wall time one observer has taken in its notifications so far (0 for one not subscribed)."""
        return sum(s for o, s in zip(self.all, self.wall_s) if o is observer)

"""The grasp a proposer returns, the request it answers, and the proposer registry."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from binpick.errors import BinpickError
from binpick.geometry import Frame, snap


@dataclass
class Grasp:
    """A parallel-jaw grasp in the world frame.

    `rotation` columns: x across the fingers, y the opening direction, z the approach direction.
    `position` is the TCP (between the fingertip pads) at the grasp.
    """

    position: np.ndarray
    rotation: np.ndarray
    width_m: float
    score: float
    pixel: tuple[float, float] = (0.0, 0.0)
    info: dict = field(default_factory=dict)

    def snapped(self) -> Grasp:
        """The grasp on the SNAP grid: the same on every CPU whatever rounding noise its proposer carried."""
        pixel = tuple(float(x) for x in snap(self.pixel))
        return Grasp(snap(self.position), snap(self.rotation), float(snap(self.width_m)), float(snap(self.score)),
                     pixel, self.info)  # fmt: skip

    def key(self) -> tuple:
        """Best first; equal scores by position, so that ties fall the same way everywhere."""
        return (-self.score, *self.position.tolist(), *self.rotation[:, 1].tolist())

    def to_dict(self) -> dict:
        return {
            "position_m": [round(float(x), 5) for x in self.position],
            "approach": [round(float(x), 4) for x in self.rotation[:, 2]],
            "opening": [round(float(x), 4) for x in self.rotation[:, 1]],
            "width_m": round(float(self.width_m), 4),
            "score": round(float(self.score), 4),
            "pixel": [round(float(x), 1) for x in self.pixel],
        }


@dataclass
class PerceptionRequest:
    """What a proposer may know: the image, the camera, the workspace box and the gripper's size."""

    frame: Frame
    roi_min: np.ndarray  # world-frame box of the bin's interior
    roi_max: np.ndarray
    max_width_m: float
    max_grasps: int = 20


@dataclass
class Proposal:
    """A proposer's answer: its grasps, and any maps it wants shown beside them (e.g. GraspVDN's H and S)."""

    grasps: list[Grasp]
    maps: dict[str, np.ndarray] = field(default_factory=dict)


def as_proposal(result) -> Proposal:
    """A proposer may return a Proposal or a plain list of grasps."""
    return result if isinstance(result, Proposal) else Proposal(list(result))


Proposer = Callable[[PerceptionRequest], "list[Grasp] | Proposal"]
PROPOSERS: dict[str, Callable[..., Proposer]] = {}


def register(name: str):
    def wrap(factory):
        PROPOSERS[name] = factory
        return factory

    return wrap


def make_proposer(name: str, **kwargs) -> Proposer:
    if name not in PROPOSERS:
        raise BinpickError(f"unknown proposer '{name}'; choose one of: {', '.join(sorted(PROPOSERS))}")
    return PROPOSERS[name](**kwargs)


def rank(grasps: list[Grasp]) -> list[Grasp]:
    """A proposer's grasps snapped and ranked by a stable key: where a pick goes never hangs on a last bit."""
    return sorted((g.snapped() for g in grasps), key=Grasp.key)


HALF_TURN = np.diag([-1.0, -1.0, 1.0])  # about the approach axis: the same parallel-jaw grasp, wrist turned


def turn_nearer(rotation: np.ndarray, reference: np.ndarray) -> bool:
    """Whether the grasp turned by half a turn keeps the wrist nearer the reference rotation's yaw."""
    return bool(rotation[:, 0] @ reference[:, 0] < 0)


def top_down_rotation(opening_xy) -> np.ndarray:
    """Approach straight down, fingers opening along a horizontal direction."""
    y = np.array([opening_xy[0], opening_xy[1], 0.0])
    y /= np.linalg.norm(y)
    z = np.array([0.0, 0.0, -1.0])
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=1)

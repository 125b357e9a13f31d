"""The grasp a proposer returns, the request it answers, and the proposer registry."""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from binpick.core.errors import BinpickError
from binpick.core.geometry import Frame, snap
from binpick.description.hand import FRANKA_HAND, HandGeometry
from binpick.description.tote import ToteShape


@dataclass
class Grasp:
    """A parallel-jaw grasp in the world frame (metres, z up).

    `position` is the TCP, the point between the fingertip pads, where it is when the fingers close.
    `rotation` (3x3) columns: x across the fingers, y the opening direction, z the approach direction (the
    hand moves along +z onto the object; straight down is (0, 0, -1)). `width_m` is how far the fingers
    open for it, within the stroke; `score` ranks grasps, higher first. `pixel` (u, v) is optional, for
    display.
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
    """Everything a proposer may use, all of it what a real cell senses or knows by design.

    - `frame.rgb` (H, W, 3) uint8 and `frame.depth_m` (H, W) float32, z-depth along the optical axis in
      metres, from the wrist camera; `frame.intrinsics` (width, height, fx, fy, cx, cy in pixels) and
      `frame.cam_to_world` (4x4; the optical frame: x right, y down, z forward) say how to read them.
    - `roi_min`, `roi_max`: the source tote's interior box in the world frame (z up, metres); grasps
      outside it are dropped by the cell.
    - `max_width_m`: the gripper's stroke; `hand`: the hand's geometry (fingers, palm), relative to the TCP.
    - `max_grasps`: return at most this many.
    - `tote`: the source tote's shape (sloped walls, corner inserts), centred in the ROI; None: a straight
      tote, its walls at the ROI's sides.

    A proposer returns a list of `Grasp`s, best first, in the world frame (see `Grasp`), or a `Proposal`.
    It never sees the simulator's ground truth.
    """

    frame: Frame
    roi_min: np.ndarray  # world-frame box of the bin's interior
    roi_max: np.ndarray
    max_width_m: float
    max_grasps: int = 20
    hand: HandGeometry = FRANKA_HAND
    tote: ToteShape | None = None

    @property
    def rgb(self) -> np.ndarray:
        return self.frame.rgb

    @property
    def depth_m(self) -> np.ndarray:
        return self.frame.depth_m


@dataclass
class Proposal:
    """A proposer's answer: its grasps, and any maps it wants shown beside them (e.g. GraspVDN's H and S)."""

    grasps: list[Grasp]
    maps: dict[str, np.ndarray] = field(default_factory=dict)


def as_proposal(result, max_width_m: float, max_grasps: int | None = None) -> Proposal:
    """A proposer may return a Proposal, or a list of Grasps or of maps with a Grasp's fields (position,
    rotation, width_m, score, optional pixel); anything malformed is a one-line error. The first `max_grasps`
    are kept (the request's cap: a plugin that ignores it must not stall the cell), and their openings fitted to
    the hand's stroke (`fit_to_hand`)."""
    if result is None:
        raise BinpickError("the proposer returned None; return a list of grasps (empty when it sees none)")
    maps = {}
    if isinstance(result, Proposal):
        result, maps = result.grasps, result.maps
    try:
        items = list(result if max_grasps is None else itertools.islice(result, max_grasps))
    except TypeError:
        raise BinpickError(f"the proposer returned {type(result).__name__}, not a list of grasps") from None
    return Proposal(fit_to_hand(items, max_width_m), maps)


def fit_to_hand(grasps: list, max_width_m: float) -> list[Grasp]:
    """Every grasp as the hand can do it, whoever proposed it: its fields checked (a 3-vector, a rotation that is
    orthonormal with determinant +1, finite values: nothing else could be reached or ranked), and an opening beyond
    the stroke (or below zero) made the stroke's end, the asked width kept in info["width_asked_m"]."""
    from binpick.core.wire import RemoteError, checked_grasp, grasp_field

    out = []
    for k, g in enumerate(grasps):
        try:
            names = ("position", "rotation", "width_m", "score")
            f = checked_grasp(k, *(grasp_field(g, n) for n in names), grasp_field(g, "pixel", (0.0, 0.0)))
        except RemoteError as exc:
            raise BinpickError(f"the proposer returned a malformed grasp: {exc}") from None
        info = dict(g.info) if isinstance(g, Grasp) else {}
        width = f["width_m"]
        if not 0.0 <= width <= max_width_m:
            info["width_asked_m"] = width
            width = float(min(max(width, 0.0), max_width_m))
        out.append(Grasp(f["position"], f["rotation"], width, f["score"], f["pixel"], info))
    return out


Proposer = Callable[[PerceptionRequest], "list[Grasp] | Proposal"]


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

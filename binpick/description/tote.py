"""A tote's shape, defined once: the world builds its collision and visual boxes from it, the grasp checks
ask how high its own surfaces stand under the hand, and the recording draws it.

`inner_size_m` is the opening at the rim. Walls lean out from the floor by `wall_slope_deg`, so the floor
is smaller than the opening by the wall height times tan(slope) on each side. A corner insert is a plate
across each corner at 45 degrees to both walls, meeting them `corner_m` from the corner, along the floor
and along the rim alike; it leans with the walls. A fillet is a plate at 45 degrees along the foot of each
wall, `fillet_m` wide on the floor. Plates are thin boxes with nothing behind them that a part can reach:
they span wall to wall and floor to wall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

CAP_STRIPS = 6
FLOOR_M = 0.025  # the floor collides as a slab this thick: a part pressed into a thin slab can lodge in it


@dataclass(frozen=True)
class Piece:
    half_extents: tuple[float, float, float]
    centre: tuple[float, float, float]  # relative to the floor centre
    quaternion: tuple[float, float, float, float]  # xyzw
    looks: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None  # (half extents, centre)


@dataclass(frozen=True)
class ToteShape:
    rim: tuple[float, float]  # inner half sizes at the rim
    height_m: float
    wall_m: float = 0.01
    slope_deg: float = 0.0
    corner_m: float = 0.0
    fillet_m: float = 0.0

    @classmethod
    def of(cls, cfg) -> ToteShape:
        lx, ly, h = cfg.inner_size_m
        return cls((lx / 2, ly / 2), h, cfg.wall_m, cfg.wall_slope_deg, cfg.corner_m, cfg.fillet_m)

    @property
    def lean(self) -> float:
        """How far the walls lean out per metre of height."""
        return math.tan(math.radians(self.slope_deg))

    @property
    def floor(self) -> tuple[float, float]:
        """Inner half sizes at the floor."""
        d = self.height_m * self.lean
        return self.rim[0] - d, self.rim[1] - d

    @property
    def straight(self) -> bool:
        return self.slope_deg == 0 and self.corner_m == 0 and self.fillet_m == 0

    def volume_m3(self) -> float:
        """Inside the walls, less the inserts' and fillets' wedges (near enough: the frustum formula of similar
        rectangles, where an equal inset leaves them a little unlike, within 0.1% for these totes; the wedges as
        prisms)."""
        (ax, ay), (fx, fy), h = self.rim, self.floor, self.height_m
        frustum = h / 3 * (4 * ax * ay + 4 * fx * fy + 4 * math.sqrt(ax * ay * fx * fy))
        corners = 4 * 0.5 * self.corner_m**2 * h
        fillets = 0.5 * self.fillet_m**2 * 4 * (fx + fy)
        return frustum - corners - fillets

    def surface_z(self, xy: np.ndarray) -> np.ndarray:
        """Height above the floor of the tote's own inner surface (floor, walls, inserts, fillets) at points
        given relative to the floor centre; the rim height at and beyond the walls."""
        (fx, fy), h, t = self.floor, self.height_m, self.lean
        u = fx - np.abs(xy[..., 0])  # in from the foot of the x walls, at floor level
        v = fy - np.abs(xy[..., 1])
        steep = t <= 1e-9

        def wall(d):
            return np.where(d >= 0, 0.0, h) if steep else np.clip(-d / t, 0.0, h)

        z = np.maximum(wall(u), wall(v))
        if self.fillet_m > 0:
            z = np.maximum(z, np.clip(self.fillet_m - np.minimum(u, v), 0.0, h))
        if self.corner_m > 0:
            c = self.corner_m - u - v
            z = np.maximum(z, np.where(c > 0, h, 0.0) if steep else np.clip(c / (2 * t), 0.0, h))
        return z

    def pieces(self) -> list[Piece]:
        (ax, ay), (fx, fy), h, w, t = self.rim, self.floor, self.height_m, self.wall_m, self.lean
        f = max(w, FLOOR_M)
        # The floor collides as a slab f thick but looks as thick as the walls.
        out = [
            Piece(
                (ax + w, ay + w, f / 2),
                (0.0, 0.0, -f / 2),
                (0.0, 0.0, 0.0, 1.0),
                ((ax + w, ay + w, w / 2), (0.0, 0.0, -w / 2)),
            )
        ]
        for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            # Half its length: the x walls run past the y walls' ends; leaning, both reach the rim's corners.
            length = ay + w if sx else ax + (w if t > 0 else 0.0)
            foot = np.array([sx * (fx if sx else 0.0), sy * (fy if sy else 0.0), 0.0])
            top = np.array([sx * (ax if sx else 0.0), sy * (ay if sy else 0.0), h])
            along = np.array([0.0, 1.0, 0.0]) if sx else np.array([1.0, 0.0, 0.0])
            out.append(_plate(foot, top, along, np.array([sx, sy, 0.0]), length, w))
        if self.fillet_m > 0:
            top_z = min(self.fillet_m / (1 - t), h)  # where the 45 degree plate meets the leaning wall
            for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                half = (fy if sx else fx) + top_z * t + w
                d_in = (fx if sx else fy) - self.fillet_m
                d_top = (fx if sx else fy) + top_z * t
                n = np.array([sx, sy, 0.0])
                along = np.array([0.0, 1.0, 0.0]) if sx else np.array([1.0, 0.0, 0.0])
                out.append(_plate(n * d_in, n * d_top + [0, 0, top_z], along, n, half, w))
        if self.corner_m > 0:
            c = self.corner_m
            for sx in (1, -1):
                for sy in (1, -1):
                    s = np.array([sx, sy, 1.0])
                    p1, p2 = np.array([fx - c, fy, 0.0]) * s, np.array([fx, fy - c, 0.0]) * s
                    p3, p4 = np.array([ax - c, ay, h]) * s, np.array([ax, ay - c, h]) * s
                    along = (p2 - p1) / np.linalg.norm(p2 - p1)
                    out.append(_plate((p1 + p2) / 2, (p3 + p4) / 2, along, s * [1, 1, 0], c / math.sqrt(2) + w, w))
                    out.extend(_caps(np.array([sx * ax, sy * ay]), along, c, h, w))
        return out


def _plate(foot, top, along, outward, half_length: float, w: float) -> Piece:
    """A box w thick whose inner face runs from the line through `foot` to the line through `top` (both
    along `along`), set behind that face on the `outward` side."""
    up = top - foot
    span = float(np.linalg.norm(up))
    up = up / span
    n = np.cross(along, up)
    if n @ outward < 0:
        n, along = -n, -along
    centre = (foot + top) / 2 + n * w / 2
    R = np.stack([n, along, up], axis=1)
    half = np.array([w / 2, half_length, span / 2])
    if np.allclose(np.abs(R), np.round(np.abs(R))):  # an upright wall: a box on the world's axes
        world_half = tuple(float(x) for x in np.abs(np.round(R)) @ half)
        return Piece(world_half, tuple(float(x) for x in centre), (0.0, 0.0, 0.0, 1.0))
    return Piece(tuple(float(x) for x in half), tuple(float(x) for x in centre), _quat(R))


def _caps(corner, along, leg: float, h: float, w: float) -> list[Piece]:
    """Strips at the rim, parallel to an insert's face, closing the pocket behind it from above (a real insert
    is a solid wedge). Each strip is as long as the pocket is wide at the strip's side toward the insert, so that
    its ends stay inside the walls' thickness."""
    n = CAP_STRIPS
    inward = -np.append(np.sign(corner), 0.0) / math.sqrt(2)  # from the corner along the diagonal
    depth = leg / math.sqrt(2)  # the insert's face lies this far from the corner along the diagonal
    pieces = []
    for k in range(n):
        s0, s1 = depth * k / n, depth * (k + 1) / n
        centre = np.append(corner, h - w / 2) + inward * (s0 + s1) / 2
        R = np.stack([inward, along, [0.0, 0.0, 1.0]], axis=1)
        if np.linalg.det(R) < 0:
            R[:, 1] = -R[:, 1]
        half = ((s1 - s0) / 2, s1, w / 2)
        pieces.append(Piece(half, tuple(float(x) for x in centre), _quat(R)))
    return pieces


def _quat(R: np.ndarray) -> tuple[float, float, float, float]:
    from scipy.spatial.transform import Rotation

    return tuple(float(x) for x in Rotation.from_matrix(R).as_quat())

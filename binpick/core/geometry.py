"""Shared geometry: pinhole intrinsics, RGB-D frames, projection and rigid transforms (numpy only).

Frames: the optical frame has z along the viewing axis, x to the right of the image and y down.
Pixel (u, v) is column u, row v, with integer indices at pixel centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

# Every float that crosses into the simulation or into a decision is snapped to this grid first: about 1e-6
# (1 um, 1 urad, a millionth of a score). SIMD code paths (numpy's vectorised sin/cos, BLAS and LAPACK
# kernels, oneDNN) differ in the last bit, about 1e-16, and a pile amplifies one bit into another episode;
# a grid ten orders coarser makes that difference vanish, yet lies far below anything physical. A power
# of two, so that snapping itself rounds nothing: x * 2**20 is exact, and so are sums of products of
# snapped unit vectors.
SNAP = 2.0**-20


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def symmetric(cls, width: int, height: int, f: float) -> Intrinsics:
        # The principal point sits between the two middle pixels.
        return cls(width, height, f, f, (width - 1) / 2, (height - 1) / 2)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass
class Frame:
    """One RGB-D capture with everything needed to interpret it."""

    rgb: np.ndarray  # (H, W, 3) uint8
    depth_m: np.ndarray  # (H, W) float32, z-depth along the optical axis
    intrinsics: Intrinsics
    cam_to_world: np.ndarray  # (4, 4)
    time_s: float = 0.0


def deproject(u, v, depth_m, intr: Intrinsics) -> np.ndarray:
    """Pixels and z-depths to points in the optical frame, shape (..., 3)."""
    u, v, z = (np.asarray(a, dtype=float) for a in (u, v, depth_m))
    return np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=-1)


def project(points, intr: Intrinsics) -> np.ndarray:
    """Points in the optical frame, shape (..., 3), to pixel coordinates (..., 2)."""
    pts = np.asarray(points, dtype=float)
    z = pts[..., 2]
    return np.stack([pts[..., 0] / z * intr.fx + intr.cx, pts[..., 1] / z * intr.fy + intr.cy], axis=-1)


def transform(T: np.ndarray, points) -> np.ndarray:
    pts = np.asarray(points, dtype=float)
    return pts @ T[:3, :3].T + T[:3, 3]


def snap(x) -> np.ndarray:
    """x on the SNAP grid, as float64: identical for inputs that differ by ULPs of rounding noise."""
    return np.round(np.asarray(x, dtype=np.float64) / SNAP) * SNAP


def pose_matrix(position, quat_xyzw) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat(quat_xyzw).as_matrix()
    T[:3, 3] = position
    return T


def top_down_camera(center, height_m: float) -> np.ndarray:
    """A camera pose `height_m` above `center`, looking straight down (image x along world x)."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = np.asarray(center, dtype=float) + [0.0, 0.0, height_m]
    return T

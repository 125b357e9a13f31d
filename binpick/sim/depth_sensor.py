"""The depth sensor: what an Intel RealSense D435 makes of the exact depth the renderer gives.

Each step follows the sensor's datasheet or Intel's white paper on tuning it (docs/fidelity.md gives the
sources). The depth image is the left imager's, as on the D435:
- axial noise, RMS = z^2 x subpixel / (focal px x baseline), drawn per pixel;
- depth in the SDK's millimetre units;
- holes where the right imager cannot see what the left one sees (the band beside a nearer edge), nearer
  than the minimum range the disparity search allows, on surfaces seen at a grazing angle and on dark ones;
- the SDK's hole-filling post-process, farthest of the neighbours, which the cell's driver applies.
Only elementwise IEEE arithmetic and sqrt: the same bits on every x86-64 CPU (no vectorised exp or trig).
"""

from __future__ import annotations

import math

import numpy as np

from binpick.core.geometry import Frame, snap
from binpick.description.hardware import CameraConfig, DepthSensorConfig

OCCLUSION_TOLERANCE_PX = 0.5  # a slanted surface's disparity changes smoothly: only a jump of more hides pixels


def calibration_error(s: DepthSensorConfig, rng: np.random.Generator) -> np.ndarray:
    """The camera's true pose in the pose the cell believes (4x4): one hand-eye calibration's error."""
    from scipy.spatial.transform import Rotation

    E = np.eye(4)
    if s.model == "ideal":
        return E
    offset = rng.normal(0.0, s.calibration_mm / 1000.0, 3)
    tilt = rng.normal(0.0, math.radians(s.calibration_deg), 3)
    E[:3, :3] = Rotation.from_rotvec(snap(tilt)).as_matrix()
    E[:3, 3] = offset
    return snap(E)


def describe_error(E: np.ndarray) -> dict:
    from scipy.spatial.transform import Rotation

    tilt = Rotation.from_matrix(E[:3, :3]).as_rotvec()
    return {"offset_mm": [round(float(x) * 1000, 3) for x in E[:3, 3]],
            "tilt_deg": [round(math.degrees(float(x)), 4) for x in tilt]}  # fmt: skip


def sense(frame: Frame, cfg: CameraConfig, rng: np.random.Generator | None) -> Frame:
    """The frame as the sensor delivers it. Without an rng (a render inside an exposure), the exact frame."""
    if rng is None:
        return frame
    s = cfg.sensor
    z = frame.depth_m.astype(np.float64)
    if s.model == "d435":
        z = _d435(z, frame, s, cfg.far_m, rng)
    if cfg.depth_noise_m > 0:
        z = z + rng.normal(0.0, cfg.depth_noise_m, z.shape)
    frame.depth_m = z.astype(np.float32)
    return frame


def _d435(z: np.ndarray, frame: Frame, s: DepthSensorConfig, far_m: float, rng: np.random.Generator) -> np.ndarray:
    holes = ~np.isfinite(z) | (z < s.min_range_m) | (z >= far_m)
    holes |= occluded(z, frame.intrinsics.fx * s.baseline_m)
    holes |= grazing(z, frame, math.cos(math.radians(s.grazing_deg)))
    if s.dark_below > 0:
        grey = frame.rgb.astype(np.float64) @ np.array([0.299, 0.587, 0.114]) / 255.0
        holes |= grey < s.dark_below
    rms = z * z * (s.subpixel / (s.focal_px * s.baseline_m))
    z = z + rms * rng.standard_normal(z.shape)
    if s.depth_unit_m > 0:
        z = np.round(z / s.depth_unit_m) * s.depth_unit_m
    z = np.where(holes, np.nan, z)
    return fill_holes(z) if s.fill_holes else z


def occluded(z: np.ndarray, f_times_b: float) -> np.ndarray:
    """Pixels of the left image that the right imager (f x b to the right in disparity) cannot see: some
    pixel to their right is nearer and lands at or left of them in the right image."""
    with np.errstate(divide="ignore", invalid="ignore"):
        shifted = np.arange(z.shape[1])[None, :] - f_times_b / np.where(np.isfinite(z), z, np.inf)
    suffix = np.minimum.accumulate(shifted[:, ::-1], axis=1)[:, ::-1]
    right = np.concatenate([suffix[:, 1:], np.full((z.shape[0], 1), np.inf)], axis=1)
    return right < shifted - OCCLUSION_TOLERANCE_PX


def grazing(z: np.ndarray, frame: Frame, cos_limit: float) -> np.ndarray:
    """Pixels whose surface is seen at more than the limit from its normal. The normal comes from the
    neighbours on the side of the smaller depth step, so that the foot of an edge keeps its own surface."""
    intr = frame.intrinsics
    v, u = np.mgrid[0 : z.shape[0], 0 : z.shape[1]]
    pts = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=-1)
    du, dv = _tangent(pts, axis=1), _tangent(pts, axis=0)
    n = np.cross(du, dv)
    dot = np.abs(np.sum(n * pts, axis=-1))
    norm = np.sqrt(np.sum(n * n, axis=-1) * np.sum(pts * pts, axis=-1))
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = dot / norm
    return np.isfinite(cos) & (cos < cos_limit)


def _tangent(pts: np.ndarray, axis: int) -> np.ndarray:
    """The step to the next or the previous point along an axis, whichever changes depth less."""
    fwd = np.zeros_like(pts)
    back = np.zeros_like(pts)
    if axis == 1:
        fwd[:, :-1] = pts[:, 1:] - pts[:, :-1]
        back[:, 1:] = pts[:, 1:] - pts[:, :-1]
        fwd[:, -1], back[:, 0] = back[:, -1], fwd[:, 0]
    else:
        fwd[:-1] = pts[1:] - pts[:-1]
        back[1:] = pts[1:] - pts[:-1]
        fwd[-1], back[0] = back[-1], fwd[0]
    with np.errstate(invalid="ignore"):
        use_fwd = np.abs(fwd[..., 2]) <= np.abs(back[..., 2])
    return np.where(use_fwd[..., None], fwd, back)


def fill_holes(z: np.ndarray) -> np.ndarray:
    """Each run of holes takes the farther of the valid depths that bound it along its row; what a row cannot
    fill, its column does. Holes with nothing valid in their row or column stay NaN."""
    return _fill_along(_fill_along(z, axis=1), axis=0)


def _fill_along(z: np.ndarray, axis: int) -> np.ndarray:
    a = z if axis == 1 else z.T
    ok = np.isfinite(a)
    n = a.shape[1]
    idx = np.where(ok, np.arange(n)[None, :], -1)
    left = np.maximum.accumulate(idx, axis=1)
    ridx = np.where(ok, np.arange(n)[None, :], n)
    right = np.minimum.accumulate(ridx[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(a.shape[0])[:, None]
    padded = np.concatenate([a, np.full((a.shape[0], 1), np.nan)], axis=1)  # index -1 and n read NaN
    from_left = padded[rows, np.where(left < 0, n, left)]
    from_right = padded[rows, right]
    out = np.where(ok, a, np.fmax(from_left, from_right))
    return out if axis == 1 else out.T

"""From network maps back to grasps: peak-local-max on H, the scalarmap queried at each peak, the
inverse affine (Eq. 14, 16), and the accuracy metric used during training (Eq. 17-18)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter
from scipy.optimize import linear_sum_assignment

from binpick.perception.graspvdn.labels import apply_dirs, apply_points, from_doubled, invert

PEAK_THRESHOLD = 0.3
PEAK_MIN_DISTANCE = 2
OUTLIER_PREDICTED = 0.1  # e_m-hat in Eq. 17; e_m = 0: under-estimation is preferred
ACCURACY_THRESHOLD = 0.1  # T_E in Eq. 18


@dataclass
class Peak:
    x: float  # map pixels, sub-pixel
    y: float
    value: float
    dx: float  # unit opening direction in map pixels
    dy: float


def peak_local_max(heat: np.ndarray, threshold: float = PEAK_THRESHOLD, min_distance: int = PEAK_MIN_DISTANCE):
    """(row, col) of local maxima above a threshold, strongest first."""
    size = 2 * min_distance + 1
    is_max = (heat == maximum_filter(heat, size=size, mode="constant", cval=-np.inf)) & (heat > threshold)
    rc = np.argwhere(is_max)
    return rc[np.argsort(-heat[rc[:, 0], rc[:, 1]], kind="stable")]


def peaks(heat: np.ndarray, scalar: np.ndarray, threshold: float = PEAK_THRESHOLD, limit: int = 50) -> list[Peak]:
    out = []
    h, w = heat.shape
    for r, c in peak_local_max(heat, threshold)[:limit]:
        r0, r1, c0, c1 = max(r - 1, 0), min(r + 2, h), max(c - 1, 0), min(c + 2, w)
        patch = heat[r0:r1, c0:c1]
        yy, xx = np.mgrid[r0:r1, c0:c1]
        wgt = patch / patch.sum()
        dx, dy = from_doubled(scalar[0, r, c], scalar[1, r, c])  # Eq. 16: S queried at the peak
        out.append(Peak(float((xx * wgt).sum()), float((yy * wgt).sum()), float(heat[r, c]), float(dx), float(dy)))
    return out


def to_image(found: list[Peak], image_to_map: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 14 and 16: peak positions and directions back to image pixels through the inverse affine."""
    if not found:
        return np.zeros((0, 2)), np.zeros((0, 2))
    back = invert(image_to_map)
    m = apply_points(back, [(p.x, p.y) for p in found])
    u = apply_dirs(back, [(p.dx, p.dy) for p in found])
    return m, u


def total_error(truth: np.ndarray, predicted: np.ndarray, map_hw: tuple[int, int]) -> float:
    """Eq. 17: Hungarian-matched mean distance over the map diagonal, plus 0.1 per unmatched prediction."""
    if len(truth) == 0:
        return OUTLIER_PREDICTED * len(predicted)
    if len(predicted) == 0:
        return 1.0  # nothing found where something was: the largest mean distance
    diag = float(np.hypot(*map_hw))
    cost = np.linalg.norm(truth[:, None, :] - predicted[None, :, :], axis=-1) / diag
    rows, cols = linear_sum_assignment(cost)
    extra = len(predicted) - len(cols)
    return float(cost[rows, cols].mean()) + OUTLIER_PREDICTED * extra


def accuracy(errors: list[float], threshold: float = ACCURACY_THRESHOLD) -> float:
    """Eq. 18: the share of images whose total error is below T_E."""
    return float(np.mean(np.asarray(errors) < threshold)) if errors else 0.0

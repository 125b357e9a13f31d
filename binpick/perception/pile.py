"""What the depth image says about the pile as a whole: its height map, its highest point, and whether it
changed between two looks. Sensing only: the recovery ladder decides with these, never with the
simulator's state.
"""

from __future__ import annotations

import cv2
import numpy as np

from binpick.perception.grasp import PerceptionRequest
from binpick.perception.heightmap import GRID_M, MIN_OBJECT_M, height_map, inner_heights, tote_bed

TOP_BAND_M = 0.01  # cells this close below the highest one belong to the top surface


def heights(req: PerceptionRequest) -> tuple[np.ndarray, np.ndarray]:
    """Heights over the tote's interior (walls and unseen cells at floor height), and the ROI corner."""
    hmap, seen, lo = height_map(req)
    return inner_heights(hmap, seen, float(req.roi_min[2]), tote_bed(req, hmap.shape)), lo


def centres(h: np.ndarray, lo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World x of the height map's rows and y of its columns, at the cells' centres."""
    return lo[0] + (np.arange(h.shape[0]) + 0.5) * GRID_M, lo[1] + (np.arange(h.shape[1]) + 0.5) * GRID_M


# A patch standing proud of the empty tote must cover this many cells (3 mm, 8-connected) to be a part. Measured
# on tuning seeds 400-419 (benchmarks/empty_tote.py): the largest patch above the cell's reference in 600 frames
# of the empty tote was 2 cells; the smallest a lone part made was 8 (random/350), most make hundreds.
EMPTY_MIN_CELLS = 4


def empty_reference(frames_heights: list[np.ndarray]) -> np.ndarray:
    """What the empty tote looks like through the cell's own camera: the highest of its heights in frames taken
    before the pile was tipped in, grown by a cell for the arm's tracking error at the observation pose."""
    top = np.max(np.stack(frames_heights), axis=0).astype(np.float32)
    return cv2.dilate(top, np.ones((3, 3), np.uint8))


def empty(h: np.ndarray, floor: float, reference: np.ndarray | None = None, min_cells: int = 1) -> bool:
    """No patch of `min_cells` cells stands above the floor (or above the empty tote's reference heights, where
    the cell has them) by a part's least height."""
    base = floor if reference is None else np.maximum(reference, floor)
    proud = (h >= base + MIN_OBJECT_M).astype(np.uint8)
    if not proud.any() or min_cells <= 1:
        return not proud.any()
    _, _, stats, _ = cv2.connectedComponentsWithStats(proud, connectivity=8)
    return not bool(np.any(stats[1:, cv2.CC_STAT_AREA] >= min_cells))


def highest_point(req: PerceptionRequest, avoid=(), radius_m: float = 0.05) -> np.ndarray | None:
    """The top of the pile in the world frame, away from the points in `avoid` (xy), or None where the
    tote looks empty there."""
    h, lo = heights(req)
    x, y = centres(h, lo)
    for p in avoid:
        near = (x[:, None] - p[0]) ** 2 + (y[None, :] - p[1]) ** 2 < radius_m**2
        h = np.where(near, req.roi_min[2], h)
    if empty(h, float(req.roi_min[2])):
        return None
    i, j = np.unravel_index(int(np.argmax(h)), h.shape)
    # The middle of the top surface the highest cell lies on, not one of its corners.
    _, parts = cv2.connectedComponents((h >= h[i, j] - TOP_BAND_M).astype(np.uint8))
    ii, jj = np.nonzero(parts == parts[i, j])
    return np.array([float(np.mean(x[ii])), float(np.mean(y[jj])), float(h[i, j])])


def height_at(req: PerceptionRequest, xy: np.ndarray, radius_m: float = 0.015) -> float:
    """The highest point of the pile within `radius_m` of a point (world xy)."""
    h, lo = heights(req)
    x, y = centres(h, lo)
    near = (x[:, None] - xy[0]) ** 2 + (y[None, :] - xy[1]) ** 2 <= radius_m**2
    return float(h[near].max()) if near.any() else float(req.roi_min[2])


def changed_area_m2(before: PerceptionRequest, after: PerceptionRequest, by_m: float) -> float:
    """Area of the tote whose height changed by more than `by_m` between two looks from the same pose."""
    a, _ = heights(before)
    b, _ = heights(after)
    return float(np.count_nonzero(np.abs(a - b) > by_m)) * GRID_M**2

"""The height map: the wrist depth image as gravity-aligned heights over the source tote, and the kernel the
height-map proposers (analytic, tilted), the checks, the pile model and the recovery ladder share."""

from __future__ import annotations

import cv2
import numpy as np

from binpick.core.geometry import deproject, snap, transform
from binpick.perception.grasp import PerceptionRequest

GRID_M = 0.003
MIN_OBJECT_M = 0.008  # heights above the floor below this are floor
FINGERTIP_ABOVE_FLOOR_M = 0.003  # the lowest a grasp sends the fingertips


def floor_flattened(heights: np.ndarray, floor: float) -> np.ndarray:
    """Heights with those below MIN_OBJECT_M above the floor set to the floor: under a fingertip that goes down to
    FINGERTIP_ABOVE_FLOOR_M, the floor's noise (a few mm at the observation range) would block every flat part."""
    return np.where(heights < floor + MIN_OBJECT_M, floor, heights)


CANDIDATE_STRIDE_M = 0.012
WALL_BORDER_CELLS = int(0.015 / GRID_M)
ABOVE_RIM_M = 0.1  # a pile may heap this far above the rim


def height_map(req: PerceptionRequest) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Max height per cell over the ROI, the cells seen, and the ROI corner.

    Cells the camera did not see (occluded, or between samples) are treated as full height.
    """
    f = req.frame
    h, w = f.depth_m.shape
    v, u = np.mgrid[0:h, 0:w]
    # Snapped: a BLAS kernel's rounding must not move a point across a cell boundary.
    pts = snap(transform(f.cam_to_world, deproject(u, v, f.depth_m, f.intrinsics).reshape(-1, 3)))
    lo, hi = req.roi_min, req.roi_max
    shape = np.ceil((hi[:2] - lo[:2]) / GRID_M).astype(int)
    # A hole in the depth image (NaN) is put outside the grid before the cast, which NaN would not survive.
    xy = np.where(np.isfinite(pts[:, :2]), pts[:, :2], lo[:2] - GRID_M)
    idx = np.floor((xy - lo[:2]) / GRID_M).astype(int)
    # Points more than a pile's heap above the rim are not in the tote: the hand's own fingertips, in view
    # from a wrist camera when they are long.
    ok = np.all((idx >= 0) & (idx < shape), axis=1) & np.isfinite(pts[:, 2]) & (pts[:, 2] < hi[2] + ABOVE_RIM_M)
    hmap = np.full(shape, -np.inf, dtype=np.float32)
    np.maximum.at(hmap, (idx[ok, 0], idx[ok, 1]), pts[ok, 2].astype(np.float32))
    seen = np.isfinite(hmap)
    filled = np.where(seen, hmap, -1e3).astype(np.float32)
    grown = cv2.dilate(filled, np.ones((3, 3), np.uint8))
    hmap = np.where(seen, hmap, grown)
    seen = hmap > -100
    hmap = np.where(seen, hmap, hi[2])  # never seen: assume an obstacle
    return np.maximum(hmap, lo[2]), seen, lo


def tote_bed(req: PerceptionRequest, shape: tuple[int, int]) -> np.ndarray | None:
    """The empty tote's own surface (floor, sloped walls, inserts) on the height map's grid, as the cell
    knows it by design; None for a straight tote, whose interior is all floor."""
    if req.tote is None or req.tote.straight:
        return None
    lo, hi = req.roi_min, req.roi_max
    # A cell holds the highest point seen in it, and a steep wall rises a centimetre across one: the
    # surface's highest point over the cell and its neighbours (unseen cells take their neighbours' height).
    x = lo[0] + np.arange(-1, shape[0] + 2) * GRID_M - (lo[0] + hi[0]) / 2
    y = lo[1] + np.arange(-1, shape[1] + 2) * GRID_M - (lo[1] + hi[1]) / 2
    z = req.tote.surface_z(np.stack(np.meshgrid(x, y, indexing="ij"), axis=-1))
    corners = np.maximum(np.maximum(z[:-1, :-1], z[1:, :-1]), np.maximum(z[:-1, 1:], z[1:, 1:]))
    grown = cv2.dilate(corners.astype(np.float32), np.ones((3, 3), np.uint8))[1:-1, 1:-1]
    return snap(lo[2] + grown).astype(np.float32)


def inner_heights(hmap: np.ndarray, seen: np.ndarray, floor: float, bed: np.ndarray | None = None) -> np.ndarray:
    """Heights the camera saw, with unseen cells, the band along the walls and the tote's own sloped
    surfaces at floor height: the walls' inner faces are neither objects nor lying on any."""
    inner = np.where(seen, hmap, floor).astype(np.float32)
    b = WALL_BORDER_CELLS
    inner[:b], inner[-b:], inner[:, :b], inner[:, -b:] = floor, floor, floor, floor
    if bed is not None:
        inner = np.where((bed > floor) & (inner <= bed + MIN_OBJECT_M), np.float32(floor), inner)
    return inner


def grasp_centres(hmap, seen, floor: float, max_candidates: int, bed: np.ndarray | None = None) -> np.ndarray:
    """Grasp centres on a coarse grid over everything above the floor, highest first."""
    stride = int(round(CANDIDATE_STRIDE_M / GRID_M))
    border = WALL_BORDER_CELLS
    sub = inner_heights(hmap, seen, floor, bed)[border:-border:stride, border:-border:stride]
    cells = np.argwhere(sub > floor + MIN_OBJECT_M) * stride + border
    order = np.argsort(-hmap[cells[:, 0], cells[:, 1]], kind="stable")
    return cells[order[:max_candidates]].astype(float)


def heights_at(hmap: np.ndarray, cells: np.ndarray, wall: float) -> np.ndarray:
    i = np.clip(np.floor(cells[..., 0]).astype(int), 0, hmap.shape[0] - 1)
    j = np.clip(np.floor(cells[..., 1]).astype(int), 0, hmap.shape[1] - 1)
    inside = (cells[..., 0] >= 0) & (cells[..., 0] < hmap.shape[0]) & (cells[..., 1] >= 0)
    inside &= cells[..., 1] < hmap.shape[1]
    return np.where(inside, hmap[i, j], wall)  # outside the ROI stands the tote wall


def box_max(hmap, wall, centers, along, across, s0, s1, half_across, n_s: int = 5, n_t: int = 3) -> np.ndarray:
    """Max height in boxes spanning [s0, s1] along `along` and +-half_across across, per candidate, sampled on
    an n_s x n_t grid."""
    s = s0[..., None, None] + (s1 - s0)[..., None, None] * np.linspace(0, 1, n_s)[:, None]
    t = np.linspace(-1, 1, n_t)[None, :] * half_across
    pts = centers[..., None, None, :] + s[..., None] * along[..., None, None, :]
    pts = pts + t[..., None] * across[..., None, None, :]
    return heights_at(hmap, pts / GRID_M, wall).max(axis=(-1, -2))

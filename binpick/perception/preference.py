"""The cell's preferences among the grasps a proposer offers, before it plans them: grasps across the
middle of the object as the depth image shows it, and narrow holds.

Off-centre: a part held far from its centre of mass can turn about the closing line, where the pads'
torsional friction is small. The object seen is the region of the height map around the grasp bounded
by height steps; its centroid stands in for the centre of mass.
Wide: on the tuning seeds (400-404), holds wider than 4.5 cm slipped 4 times as often as narrower ones.
Sensing only: the depth image and the proposer's own widths, never the simulator's state.
"""

from __future__ import annotations

import cv2
import numpy as np

from binpick.core.geometry import snap
from binpick.perception import pile
from binpick.perception.grasp import Grasp, PerceptionRequest
from binpick.perception.heightmap import GRID_M, MIN_OBJECT_M

EDGE_M = 0.006  # a height step this large between neighbouring cells parts two objects
LEVER_FULL_M = 0.03  # a lever arm this long takes the whole weight off the score
WIDE_M = 0.045  # openings wider than this lose score ...
WIDE_FULL_M = 0.02  # ... the whole weight this much wider
SEARCH_CELLS = 3  # a grasp centre on an edge cell takes the nearest region this close


def regions(req: PerceptionRequest) -> tuple[np.ndarray, np.ndarray]:
    """Labels of the height map's regions (0: floor or an edge), and the map's corner."""
    h, lo = pile.heights(req)
    floor = float(req.roi_min[2])
    edge = np.zeros(h.shape, bool)
    step_x = np.abs(np.diff(h, axis=0)) > EDGE_M
    step_y = np.abs(np.diff(h, axis=1)) > EDGE_M
    edge[1:] |= step_x
    edge[:-1] |= step_x
    edge[:, 1:] |= step_y
    edge[:, :-1] |= step_y
    solid = (h > floor + MIN_OBJECT_M) & ~edge
    _, labels = cv2.connectedComponents(solid.astype(np.uint8), connectivity=4)
    return labels, lo


def levers(req: PerceptionRequest, grasps: list[Grasp]) -> np.ndarray:
    """For each grasp, the distance in plan from its region's centroid to the closing line (0 where no
    region is found)."""
    if not grasps:
        return np.zeros(0)
    labels, lo = regions(req)
    ii, jj = np.nonzero(labels)
    counts = np.bincount(labels[ii, jj], minlength=labels.max() + 1)
    sx = np.bincount(labels[ii, jj], weights=ii, minlength=len(counts))
    sy = np.bincount(labels[ii, jj], weights=jj, minlength=len(counts))
    out = np.zeros(len(grasps))
    r = SEARCH_CELLS
    for k, g in enumerate(grasps):
        i, j = (int(v) for v in np.floor((g.position[:2] - lo[:2]) / GRID_M))
        window = labels[max(i - r, 0) : i + r + 1, max(j - r, 0) : j + r + 1]
        if window.size == 0 or not window.any():
            continue
        if 0 <= i < labels.shape[0] and 0 <= j < labels.shape[1] and labels[i, j]:
            label = labels[i, j]
        else:
            wi, wj = np.nonzero(window)
            near = np.argmin((wi + max(i - r, 0) - i) ** 2 + (wj + max(j - r, 0) - j) ** 2)
            label = window[wi[near], wj[near]]
        centroid = lo[:2] + (np.array([sx[label], sy[label]]) / counts[label] + 0.5) * GRID_M
        across = g.rotation[:2, 0]
        out[k] = abs(float((centroid - g.position[:2]) @ across)) / max(float(np.linalg.norm(across)), 1e-9)
    return snap(out)


def preferred(req: PerceptionRequest, grasps: list[Grasp], centre_weight: float, width_weight: float) -> list[Grasp]:
    """The grasps with centre_weight x (lever arm / LEVER_FULL_M) and width_weight x (width past WIDE_M /
    WIDE_FULL_M), each at most 1, taken off their scores."""
    if (centre_weight <= 0 and width_weight <= 0) or not grasps:
        return grasps
    cut = np.zeros(len(grasps))
    if centre_weight > 0:
        cut += centre_weight * np.clip(levers(req, grasps) / LEVER_FULL_M, 0.0, 1.0)
    if width_weight > 0:
        widths = np.array([g.width_m for g in grasps])
        cut += width_weight * np.clip((widths - WIDE_M) / WIDE_FULL_M, 0.0, 1.0)
    return [Grasp(g.position, g.rotation, g.width_m, float(g.score - c), g.pixel, g.info) for g, c in zip(grasps, cut)]

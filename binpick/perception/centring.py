"""Prefer grasps across the middle of the object as the depth image shows it.

A part held far from its centre of mass turns about the closing line, where the pads' torsional friction
is small, and falls out during the lift: the slip review found most slipped grasps more than 1.5 cm off
the centre of mass. The object seen is the region of the height map around the grasp bounded by height
steps; its centroid stands in for the centre of mass. Sensing only: depth, never the simulator's state.
"""

from __future__ import annotations

import cv2
import numpy as np

from binpick.geometry import snap
from binpick.perception.analytic import GRID_M, MIN_OBJECT_M, _inner, height_map
from binpick.perception.grasp import Grasp, PerceptionRequest

EDGE_M = 0.006  # a height step this large between neighbouring cells parts two objects
LEVER_FULL_M = 0.03  # a lever arm this long takes the whole weight off the score
SEARCH_CELLS = 3  # a grasp centre on an edge cell takes the nearest region this close


def regions(req: PerceptionRequest) -> tuple[np.ndarray, np.ndarray]:
    """Labels of the height map's regions (0: floor or an edge), and the map's corner."""
    hmap, seen, lo = height_map(req)
    floor = float(req.roi_min[2])
    h = _inner(hmap, seen, floor)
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


def centred(req: PerceptionRequest, grasps: list[Grasp], weight: float) -> list[Grasp]:
    """The grasps with `weight` x (lever arm / LEVER_FULL_M, at most 1) taken off their scores."""
    if weight <= 0 or not grasps:
        return grasps
    cut = weight * np.clip(levers(req, grasps) / LEVER_FULL_M, 0.0, 1.0)
    return [Grasp(g.position, g.rotation, g.width_m, float(g.score - c), g.pixel, g.info) for g, c in zip(grasps, cut)]

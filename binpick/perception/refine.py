"""Re-perception geometry: find the target grasp again in a closer view and say how far it moved.

Pure geometry on Grasp objects, in the world frame: no simulator, no network.
"""

from __future__ import annotations

import numpy as np

from binpick.perception.grasp import Grasp

FLIP = np.diag([-1.0, -1.0, 1.0])  # half a turn about the approach axis: the same parallel-jaw grasp


def opening_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """Angle between two opening directions, which have no sign: in [0, 90] degrees."""
    c = abs(float(a @ b)) / max(float(np.linalg.norm(a) * np.linalg.norm(b)), 1e-12)
    return float(np.degrees(np.arccos(np.clip(c, 0.0, 1.0))))


def aligned(grasp: Grasp, reference: np.ndarray) -> Grasp:
    """The same grasp turned by half a turn where that keeps the wrist closer to `reference`'s rotation."""
    if grasp.rotation[:, 1] @ reference[:, 1] >= 0:
        return grasp
    return Grasp(grasp.position, grasp.rotation @ FLIP, grasp.width_m, grasp.score, grasp.pixel, dict(grasp.info))


def match(target: Grasp, candidates: list[Grasp], radius_m: float) -> Grasp | None:
    """The candidate nearest the target's grasp point in 3D, within `radius_m`; None when the target is gone.

    Distance, not score, picks the match: a closer view ranks the pile afresh, and the target is the object
    the arm is already moving to.
    """
    best, best_d = None, radius_m
    for g in candidates:
        d = float(np.linalg.norm(g.position - target.position))
        if d <= best_d:
            best, best_d = g, d
    return None if best is None else aligned(best, target.rotation)


def change(before: Grasp, after: Grasp) -> tuple[float, float]:
    """How far a refinement moved the grasp: (mm, degrees of the opening direction)."""
    mm = 1000.0 * float(np.linalg.norm(after.position - before.position))
    return mm, opening_angle_deg(before.rotation[:, 1], after.rotation[:, 1])

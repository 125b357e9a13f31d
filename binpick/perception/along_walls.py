"""Grasps turned to close along the wall beside them (issue 49): a proposer's grasp near a wall that closes across
it puts the palm's 20.5 cm length over the wall, whose top it meets below the rim (the check "palm meets a wall").
Turned so that its opening runs along that wall, the palm's 6.5 cm side faces the wall instead. Each turned copy is
re-centred on the part and re-measured along its new closing line from the depth image, as the pre-shape does, and
passes the same checks as every other candidate; it ranks just below the grasp it was turned from.
"""

from __future__ import annotations

import numpy as np

from binpick.perception.checks import TOP_DOWN_COS, extents
from binpick.perception.grasp import Grasp, PerceptionRequest, top_down_rotation

NEAR_WALL_M = 0.1025  # the palm's half length: a centre nearer a wall than this may put the palm over it
ALONG_COS = np.cos(np.radians(20))  # an opening this near the wall's direction already runs along it
MAX_SHIFT_M = 0.015  # re-centred further than this, the depth image shows something else there
TURN_PENALTY = 0.05  # below the grasp it was turned from


def along_walls(req: PerceptionRequest, grasps: list[Grasp]) -> list[Grasp]:
    """For each top-down grasp within NEAR_WALL_M of a wall of the tote's interior, a copy whose opening runs along
    that wall (along each, in a corner), centred and sized on the part where the depth image measures it."""
    lo, hi = np.asarray(req.roi_min[:2], dtype=float), np.asarray(req.roi_max[:2], dtype=float)
    turned = []
    for g in grasps:
        if -g.rotation[2, 2] < TOP_DOWN_COS:
            continue
        p, d = g.position[:2], g.rotation[:2, 1]
        for axis, gap in ((0, min(p[0] - lo[0], hi[0] - p[0])), (1, min(p[1] - lo[1], hi[1] - p[1]))):
            along = np.array([0.0, 1.0]) if axis == 0 else np.array([1.0, 0.0])  # a wall normal to x runs along y
            if gap < NEAR_WALL_M and abs(float(d @ along)) < ALONG_COS:
                info = {**g.info, "turned": "along the wall"}
                turned.append(
                    Grasp(g.position, top_down_rotation(along), g.width_m, g.score - TURN_PENALTY, g.pixel, info)
                )
    if not turned:
        return []
    near, far = extents(req, turned)
    out = []
    for g, a, b in zip(turned, near, far):
        shift = (a + b) / 2
        if not (np.isfinite(a) and np.isfinite(b)) or abs(shift) > MAX_SHIFT_M:
            continue
        width = float(min(max(b - a, 0.0), req.max_width_m))
        out.append(Grasp(g.position + shift * np.append(g.rotation[:2, 1], 0.0), g.rotation, width, g.score, g.pixel,
                         g.info).snapped())  # fmt: skip
    return out

"""The pre-shape: each top-down grasp centred on the part as the depth image shows it between the pads, and opened
just wider than that, so that both fingers meet the part together (issue 45).

A grasp whose centre is off the part's middle along the closing line brings one finger to the part first. The
coupled fingers then push the part toward the other; a part its neighbours or a wall pin cannot move, the hand
stalls, and that finger presses with the motor's whole force, which goes into the arm. Centring on the measured
extent (the height map's 3 mm cells, at the pads' band) brings both within a cell of the part at once.
"""

from __future__ import annotations

import numpy as np

from binpick.perception.checks import TOP_DOWN_COS, extents
from binpick.perception.grasp import Grasp, PerceptionRequest

MAX_SHIFT_M = 0.015  # a larger shift means the image shows something else there: the grasp is left as it was


def preshape(req: PerceptionRequest, grasps: list[Grasp]) -> list[Grasp]:
    """The grasps re-centred on the part's measured extent along their opening direction, each with the width of
    that extent (the cell opens its open margin wider); tilted grasps and ones with nothing measured as they were."""
    if not grasps:
        return grasps
    near, far = extents(req, grasps)
    out = []
    for g, a, b in zip(grasps, near, far):
        measured = bool(np.isfinite(a) and np.isfinite(b))
        shift = (a + b) / 2 if measured else 0.0
        if -g.rotation[2, 2] < TOP_DOWN_COS or not measured or abs(shift) > MAX_SHIFT_M:
            out.append(g)
            continue
        width = float(min(max(b - a, 0.0), req.max_width_m))
        d = g.rotation[:, 1].copy()
        d[2] = 0.0
        d /= max(float(np.linalg.norm(d)), 1e-9)
        info = {**g.info, "preshape_mm": [round(float(shift) * 1000, 1), round(width * 1000, 1)]}
        out.append(Grasp(g.position + shift * d, g.rotation, width, g.score, g.pixel, info).snapped())
    return out

"""The ideal cycle: the fastest perfect pick this layout allows, with every phase at its nominal cost."""

from __future__ import annotations

import numpy as np

from binpick.perception import Grasp
from binpick.perception.grasp import top_down_rotation
from binpick.planning.motion import plan

GRASP_HEIGHT_M = 0.06
CLOSE_STROKE_M = 0.02  # close the last 2 cm onto the object, open 2 cm to let go


def ideal_cycle_s(cell) -> float:
    """Over grasps spread across the source tote, the quickest cycle with nothing failing. 3600 / this is
    the ideal-cycle MPPH."""
    source = cell.wc.source
    hx, hy = source.half_inner * 0.5
    best = float("nan")
    for dx, dy in ((0, 0), (-hx, -hy), (-hx, hy), (hx, -hy), (hx, hy)):
        for yaw in ((1.0, 0.0), (0.0, 1.0)):
            grasp = Grasp(source.center + [dx, dy, GRASP_HEIGHT_M], top_down_rotation(yaw), 0.05, 1.0)
            chosen = cell.planner.plan([(grasp, None)])
            if chosen is not None:
                best = np.nanmin([best, nominal_cycle_s(cell, chosen)])
    return float(best)


def nominal_cycle_s(cell, chosen) -> float:
    cfg, q_observe = cell.cfg, cell.wc.q_observe
    g = cfg.robot.gripper
    legs = [
        (q_observe, chosen.q_pre, cell.fast),
        (chosen.q_pre, chosen.q_grasp, cell.slow),
        (chosen.q_grasp, chosen.q_lift, cell.slow),
        (chosen.q_lift, chosen.q_release, cell.fast),
        (chosen.q_release, q_observe, cell.fast),
    ]
    motion = sum(plan(a, b, lim).duration_s for a, b, lim in legs)
    gripper = 2 * (CLOSE_STROKE_M / g.speed_mps) + g.settle_s
    compute = cfg.camera.frame_latency_s + cell.perception_budget_s + cfg.compute.planning_budget_s
    return motion + gripper + compute

"""Synthetic looks into a tote for the perception tests: boxes on its floor, seen from the observation pose."""

import numpy as np
import pybullet as p

from binpick.config import CameraConfig, PhysicsConfig, ToteConfig
from binpick.perception.grasp import PerceptionRequest
from binpick.sim import camera
from binpick.sim.world import World


def tote_view(boxes, **shape) -> PerceptionRequest:
    """A top-down look from 0.6 m into a tote holding boxes given as (x, y, half extents, yaw[, roll]);
    `shape` sets the tote's wall_slope_deg, corner_m and fillet_m."""
    world = World(PhysicsConfig())
    tote = world.add_tote(ToteConfig(center_m=(0.5, 0, 0), inner_size_m=(0.44, 0.34, 0.15), **shape))
    c = world.client
    for box in boxes:
        x, y, half, yaw = box[:4]
        roll = box[4] if len(box) > 4 else 0.0  # a box turned about x stands on an edge: its sides lean
        col = c.createCollisionShape(p.GEOM_BOX, halfExtents=half)
        vis = c.createVisualShape(p.GEOM_BOX, halfExtents=half)
        orn = p.getQuaternionFromEuler([roll, 0, yaw])
        z = half[2] if not roll else abs(half[1] * np.sin(roll)) + abs(half[2] * np.cos(roll))
        c.createMultiBody(0, col, vis, basePosition=[x, y, z], baseOrientation=orn)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.5, 0.0, 0.6]
    frame = camera.render(c, CameraConfig(), T)
    lo = tote.center - np.append(tote.half_inner, 0)
    hi = tote.center + np.append(tote.half_inner, 0.15)
    world.close()
    return PerceptionRequest(frame, lo, hi, max_width_m=0.08, tote=tote.shape if shape else None)

import numpy as np
import pybullet as p

from binpick.config import CameraConfig, PhysicsConfig, ToteConfig
from binpick.perception.analytic import propose_analytic
from binpick.perception.grasp import PerceptionRequest
from binpick.sim import camera
from binpick.sim.world import World


def _scene_with_a_box(half_extents, yaw):
    world = World(PhysicsConfig())
    tote = world.add_tote(ToteConfig(center_m=(0.5, 0, 0), inner_size_m=(0.44, 0.34, 0.15)))
    c = world.client
    col = c.createCollisionShape(p.GEOM_BOX, halfExtents=half_extents)
    vis = c.createVisualShape(p.GEOM_BOX, halfExtents=half_extents)
    orn = p.getQuaternionFromEuler([0, 0, yaw])
    c.createMultiBody(0, col, vis, basePosition=[0.52, 0.03, half_extents[2]], baseOrientation=orn)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.5, 0.0, 0.6]
    frame = camera.render(c, CameraConfig(), T)
    lo = tote.center - np.append(tote.half_inner, 0)
    hi = tote.center + np.append(tote.half_inner, 0.15)
    world.close()
    return PerceptionRequest(frame, lo, hi, max_width_m=0.08)


def test_grasps_a_lone_box_across_its_short_side():
    yaw = 0.4
    req = _scene_with_a_box([0.06, 0.02, 0.025], yaw)
    grasps = propose_analytic(req)
    assert grasps, "a lone 4 cm wide box must be graspable"
    best = grasps[0]
    assert np.linalg.norm(best.position[:2] - [0.52, 0.03]) < 0.05
    short_axis = np.array([-np.sin(yaw), np.cos(yaw)])
    assert abs(best.rotation[:2, 1] @ short_axis) > np.cos(np.radians(15))
    assert 0.04 < best.width_m <= 0.08
    assert 0.0 < best.position[2] < 0.05
    assert np.allclose(best.rotation[:, 2], [0, 0, -1])
    assert [g.score for g in grasps] == sorted((g.score for g in grasps), reverse=True)


def test_nothing_to_grasp_in_an_empty_tote():
    req = _scene_with_a_box([0.0005, 0.0005, 0.0005], 0.0)
    assert propose_analytic(req) == []


def test_too_wide_for_the_stroke_is_refused():
    req = _scene_with_a_box([0.07, 0.07, 0.03], 0.0)
    assert propose_analytic(req) == []

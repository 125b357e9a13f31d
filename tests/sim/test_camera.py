import numpy as np
import pytest

from binpick.config import CameraConfig, PhysicsConfig
from binpick.core.geometry import Intrinsics, deproject, project, transform
from binpick.sim import camera
from binpick.sim.world import World


def test_deproject_project_round_trip():
    intr = Intrinsics.symmetric(320, 240, 300.0)
    rng = np.random.default_rng(0)
    u, v = rng.uniform(0, 320, 50), rng.uniform(0, 240, 50)
    z = rng.uniform(0.2, 1.5, 50)
    uv = project(deproject(u, v, z, intr), intr)
    np.testing.assert_allclose(uv, np.stack([u, v], axis=1), atol=1e-9)


@pytest.mark.parametrize("height", [0.3, 0.6])
def test_rendered_depth_deprojects_onto_the_floor(height):
    """A camera looking down at a box top: every pixel deprojects back to the box's top plane."""
    import pybullet as p

    world = World(PhysicsConfig())
    c = world.client
    top = 0.05
    col = c.createCollisionShape(p.GEOM_BOX, halfExtents=[1, 1, top / 2])
    vis = c.createVisualShape(p.GEOM_BOX, halfExtents=[1, 1, top / 2])
    c.createMultiBody(0, col, vis, basePosition=[0, 0, top / 2])
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.1, 0.0, top + height]
    cfg = CameraConfig(width_px=64, height_px=48)
    frame = camera.render(c, cfg, T)
    v, u = np.mgrid[0:48, 0:64]
    pts = transform(T, deproject(u, v, frame.depth_m, frame.intrinsics).reshape(-1, 3))
    np.testing.assert_allclose(pts[:, 2], top, atol=2e-3)
    world.close()


def test_a_marker_lands_on_its_projected_pixel():
    import pybullet as p

    world = World(PhysicsConfig())
    c = world.client
    marker = np.array([0.05, -0.03, 0.0])
    vis = c.createVisualShape(p.GEOM_SPHERE, radius=0.006, rgbaColor=[1, 0, 0, 1])
    c.createMultiBody(0, -1, vis, basePosition=marker.tolist())
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.0, 0.0, 0.4]
    frame = camera.render(c, CameraConfig(width_px=160, height_px=120), T)
    red = (frame.rgb[..., 0] > 150) & (frame.rgb[..., 1] < 80)
    rows, cols = np.nonzero(red)
    expected = project(transform(np.linalg.inv(T), marker), frame.intrinsics)
    assert abs(cols.mean() - expected[0]) < 1.0 and abs(rows.mean() - expected[1]) < 1.0
    world.close()

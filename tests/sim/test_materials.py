"""Materials (binpick/description/materials.py): friction per material pair, restitution with a drop test, and mass
and inertia from density times the mesh's volume (issue 37)."""

import numpy as np
import pytest
import trimesh

from binpick.config import load_config
from binpick.description.hardware import PhysicsConfig, ToteConfig
from binpick.description.materials import MATERIALS, material, pair_friction
from binpick.sim.objects import mass_properties
from binpick.sim.world import World


def test_a_pair_has_the_geometric_mean_of_the_two_materials_own_friction():
    for name, m in MATERIALS.items():
        assert pair_friction(name, name) == pytest.approx(m.self_friction)
    assert pair_friction("rubber_pad", "abs") == pytest.approx((2.0 * 0.675) ** 0.5)  # 1.16
    assert pair_friction("polypropylene", "abs") == pytest.approx((0.40 * 0.675) ** 0.5)  # 0.52


def test_mass_and_inertia_come_from_density_and_volume():
    box = trimesh.creation.box((0.10, 0.05, 0.02))
    volume, inertia = mass_properties(box)
    assert volume == pytest.approx(1e-4, rel=1e-4)
    a, b, c = 0.10, 0.05, 0.02
    assert inertia == pytest.approx(((b * b + c * c) / 12, (a * a + c * c) / 12, (a * a + b * b) / 12), rel=1e-3)
    assert 1050 * volume == pytest.approx(0.105)  # ABS: 105 g


def test_a_dropped_part_rebounds_as_its_restitution_says():
    world = World(PhysicsConfig(sleeping=False))
    try:
        world.add_tote(ToteConfig(center_m=(0.5, 0, 0), inner_size_m=(0.4, 0.3, 0.15)))
        c = world.client
        body = c.createMultiBody(0.084, c.createCollisionShape(c.GEOM_BOX, halfExtents=[0.02] * 3),
                                 basePosition=[0.5, 0, 0.12])  # fmt: skip
        part = material("abs")
        c.changeDynamics(body, -1, lateralFriction=part.friction, restitution=part.restitution)
        heights = []
        for _ in range(240):
            world.step()
            heights.append(c.getBasePositionAndOrientation(body)[0][2] - 0.02)
        first = int(np.argmin(heights[:120]))
        cor = (max(heights[first:]) / 0.10) ** 0.5
        # Bullet's restitution is not the product of the factors (0.6 x 0.7 = 0.42 rebounds at 0.44, 0.6 x 0.6
        # at 0.14): the factors are set so that an ABS part rebounds off the PP tote at 0.4-0.5.
        assert 0.35 <= cor <= 0.55, cor
    finally:
        world.close()


def test_the_pads_are_rubber_and_the_fingers_aluminium():
    from binpick.cell.workcell import Workcell

    wc = Workcell(load_config(overrides=["scene.objects=1"]))
    c, robot = wc.world.client, wc.robot
    assert robot.pads != robot.fingers
    assert [c.getDynamicsInfo(robot.body, link)[1] for link in robot.pads] == [material("rubber_pad").friction] * 2
    assert [c.getDynamicsInfo(robot.body, f)[1] for f in robot.fingers] == [material("aluminium").friction] * 2
    part = wc.objects[0]
    assert c.getDynamicsInfo(part.body, -1)[0] == pytest.approx(part_mass(part), rel=1e-6)
    wc.close()


def part_mass(part) -> float:
    volume, _ = mass_properties(part.mesh)
    return 1050.0 * volume

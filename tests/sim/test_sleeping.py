"""Sleeping is a speed-up, not physics: parts on the tote's slopes and on each other end where they end with
sleeping off, within 5 mm (issue 37; measured: at most 2.8 mm over a 30-part pile of seed 401), and parts at rest
stay at rest (issue 47's rigid parts)."""

import math

import numpy as np
import pytest

from binpick.config import load_config
from binpick.description.hardware import PhysicsConfig, ToteConfig
from binpick.sim import piles, scene
from binpick.sim.scene import build_pile
from binpick.sim.world import World

TOLERANCE_M = 0.005


def _pile(sleeping: bool, rigid: bool) -> np.ndarray:
    cfg = load_config(overrides=["seed=401", "scene.objects=12", f"physics.sleeping={str(sleeping).lower()}",
                                 f"physics.rigid_parts={str(rigid).lower()}"])  # fmt: skip
    world = World(cfg.physics)
    try:
        tote = world.add_tote(cfg.source)
        pile = build_pile(world, tote, cfg.scene, np.random.default_rng(401))
        world.step(int(2.0 / world.dt))
        return np.array([world.body_position(o.body) for o in pile])
    finally:
        world.close()


def test_a_pile_ends_where_it_ends_without_sleeping():
    """The full model's multibody parts: the rest check leaves a forming pile where it falls."""
    gap = np.linalg.norm(_pile(True, rigid=False) - _pile(False, rigid=False), axis=1)
    assert gap.max() < TOLERANCE_M, gap


def test_a_settled_pile_of_rigid_parts_stays_where_it_rests_without_sleeping():
    """Rigid parts (the default): a forming pile is chaotic either way (a 1 um nudge of every drop moves parts by
    centimetres), and sleeping nudges it by a millimetre, so the piles differ (docs/speed.md). What sleeping must not
    do is hold a part that would move: the same settled pile, placed with sleeping off, stays within 0.5 mm."""
    cfg = load_config(overrides=["seed=401", "scene.objects=12"])
    world = World(cfg.physics)
    try:
        tote = world.add_tote(cfg.source)
        placed = [
            (o.name, world.body_pose(o.body)) for o in build_pile(world, tote, cfg.scene, np.random.default_rng(401))
        ]
    finally:
        world.close()
    rested = [piles.Placed(n, tuple(pos), tuple(orn), (0.5, 0.5, 0.5, 1.0)) for n, (pos, orn) in placed]
    awake = cfg.physics.model_copy(update={"sleeping": False})
    world = World(awake)
    try:
        world.add_tote(cfg.source)
        parts = scene._place(world, cfg.scene, rested)
        world.step(int(2.0 / world.dt))
        moved = np.linalg.norm([world.body_position(o.body) - np.asarray(p.pos) for o, p in zip(parts, rested)], axis=1)
    finally:
        world.close()
    assert moved.max() < 0.0005, moved


@pytest.mark.parametrize("rigid, fixed_sleep", [(False, False), (True, False), (True, True)])
def test_a_part_against_a_leaning_wall_is_not_frozen_there(rigid, fixed_sleep):
    """A flat part laid against the source tote's 15 degree wall, 9 cm up, slides down it; sleeping must not
    stop it part way, nor a sleeping tote (physics.fixed_sleep) let it through."""
    ends = []
    for sleeping in (True, False):
        world = World(PhysicsConfig(sleeping=sleeping, fixed_sleep=fixed_sleep and sleeping))
        try:
            world.add_tote(ToteConfig(center_m=(0.5, 0, 0), inner_size_m=(0.4, 0.3, 0.15), wall_slope_deg=15))
            c = world.client
            box = c.createCollisionShape(c.GEOM_BOX, halfExtents=[0.02, 0.02, 0.008])
            lean = math.radians(15)
            inward = np.array([-math.cos(lean), 0.0, math.sin(lean)])  # the +x wall's inner face
            on_wall = np.array([0.5 + 0.2 - (0.15 - 0.09) * math.tan(lean), 0.0, 0.09])
            at = on_wall + inward * 0.009
            orn = c.getQuaternionFromEuler([0, -(math.pi / 2 - lean), 0])  # its flat face on the wall
            body = c.createMultiBody(
                0.1, box, basePosition=at.tolist(), baseOrientation=orn, useMaximalCoordinates=rigid
            )
            c.changeDynamics(body, -1, lateralFriction=0.8)
            world.track_rest(body)
            world.step(int(3.0 / world.dt))
            ends.append(np.asarray(world.body_position(body)))
        finally:
            world.close()
    assert np.linalg.norm(ends[0] - ends[1]) < TOLERANCE_M
    assert 0.0 < ends[0][2] < 0.05  # it reached the floor, and lies on it


def test_a_part_the_arm_touches_is_never_put_to_sleep():
    """The rest check asks each part alone; Bullet asks its island, and the arm is always driven. A part resting on
    the arm (here a fixed box standing in for it) and a part resting on that one keep their rest count at zero; a
    part on the floor beside them sleeps after two checks."""
    world = World(PhysicsConfig())
    try:
        c = world.client
        slab = c.createCollisionShape(c.GEOM_BOX, halfExtents=[0.05, 0.05, 0.01])
        arm = c.createMultiBody(0, slab, basePosition=[0, 0, 0.2])
        world.refine_while_touching(arm)
        cube = c.createCollisionShape(c.GEOM_BOX, halfExtents=[0.01, 0.01, 0.01])
        held = c.createMultiBody(0.05, cube, basePosition=[0, 0, 0.22])
        above = c.createMultiBody(0.05, cube, basePosition=[0, 0, 0.24])
        alone = c.createMultiBody(0.05, cube, basePosition=[0.3, 0, -0.02])
        for body in (held, above, alone):
            world.track_rest(body)
        world.step(int(1.0 / world.dt))
        assert world._rest[held] == 0 and world._rest[above] == 0
        assert world._rest[alone] >= 2
    finally:
        world.close()

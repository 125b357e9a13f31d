"""Settled piles read back from the cache (issue 47's start-up): the same parts at the same poses as a pile formed
now, a damaged entry formed again, and a change to what a pile depends on is a miss."""

import numpy as np
import pytest

from binpick.description.hardware import PhysicsConfig, ToteConfig
from binpick.description.scene import SceneConfig
from binpick.sim import piles
from binpick.sim.scene import build_pile
from binpick.sim.world import World

TOTE = ToteConfig(center_m=(0.5, 0, 0), inner_size_m=(0.44, 0.34, 0.15))
SCENE = SceneConfig(objects=6, object_set="procedural")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("BINPICK_CACHE", str(tmp_path))
    return tmp_path / "piles"


def _pile(seed=3):
    world = World(PhysicsConfig())
    try:
        pile = build_pile(world, world.add_tote(TOTE), SCENE, np.random.default_rng(seed))
        world.step(int(1.0 / world.dt))  # what a cell then does with it: the poses after a second of physics
        return [o.name for o in pile], np.array([np.concatenate(world.body_pose(o.body)) for o in pile])
    finally:
        world.close()


def test_a_pile_read_back_is_the_pile_formed_now(cache):
    names, formed = _pile()
    assert len(list(cache.glob("*.json"))) == 1
    again_names, read_back = _pile()
    assert again_names == names
    np.testing.assert_array_equal(read_back, formed)


def test_a_damaged_entry_is_formed_again(cache):
    names, formed = _pile()
    (entry,) = cache.glob("*.json")
    for damage in ("", "[1, 2", '[{"name": "box_00", "pos": [0, 0], "orn": [0, 0, 0, 1], "rgba": [1, 1, 1, 1]}]',
                   '[{"name": "box_00", "pos": [NaN, 0, 0], "orn": [0, 0, 0, 1], "rgba": [1, 1, 1, 1]}]'):  # fmt: skip
        entry.write_text(damage)
        again_names, again = _pile()
        assert again_names == names
        np.testing.assert_array_equal(again, formed)


def test_what_a_pile_depends_on_files_it_apart():
    rng = np.random.default_rng(3)
    base = piles.key(PhysicsConfig(), TOTE, SCENE, rng)
    assert piles.key(PhysicsConfig(), TOTE, SCENE, np.random.default_rng(3)) == base
    assert piles.key(PhysicsConfig(), TOTE, SCENE, np.random.default_rng(4)) != base
    assert piles.key(PhysicsConfig(rest_check_s=0.05), TOTE, SCENE, rng) != base
    assert piles.key(PhysicsConfig(), TOTE, SceneConfig(objects=7, object_set="procedural"), rng) != base
    moved = ToteConfig(center_m=(0.5, 0.01, 0), inner_size_m=(0.44, 0.34, 0.15))
    assert piles.key(PhysicsConfig(), moved, SCENE, rng) != base

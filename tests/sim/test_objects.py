import numpy as np
import pytest

from binpick.config import PhysicsConfig, SceneConfig, ToteConfig
from binpick.core.errors import BinpickError
from binpick.sim import objects
from binpick.sim.scene import build_pile
from binpick.sim.world import World


@pytest.mark.parametrize(
    "name, low", [("random", 990), ("random_train", 890), ("random_test", 100), ("procedural", 20)]
)
def test_builtin_sets(name, low):
    specs = objects.list_object_set(name)
    assert len(specs) >= low
    if name == "random_test":
        assert all(s.name.endswith("0") for s in specs)
    if name == "random_train":
        assert not any(s.name.endswith("0") for s in specs)


def test_user_directory_and_errors(tmp_path):
    good = tmp_path / "set"
    good.mkdir()
    import trimesh

    trimesh.creation.box((0.04, 0.05, 0.06)).export(good / "box.stl")
    assert [s.name for s in objects.list_object_set(str(good))] == ["set/box"]
    with pytest.raises(BinpickError, match="neither a built-in set"):
        objects.list_object_set(str(tmp_path / "missing"))
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BinpickError, match="holds no"):
        objects.list_object_set(str(empty))
    (tmp_path / "bad.obj").write_text("v 0 0 0\nthis is not a mesh\n")
    with pytest.raises(BinpickError, match="bad.obj"):
        objects.load_mesh(tmp_path / "bad.obj")
    huge = tmp_path / "huge.stl"
    trimesh.creation.box((40, 50, 60)).export(huge)
    with pytest.raises(BinpickError, match="in metres"):
        objects.load_mesh(huge)


def test_concave_mesh_is_decomposed_and_cached(tmp_path, monkeypatch):
    import trimesh

    monkeypatch.setenv("BINPICK_CACHE", str(tmp_path))
    a = trimesh.creation.box((0.10, 0.02, 0.02))
    b = trimesh.creation.box((0.02, 0.08, 0.02))
    b.apply_translation((0.04, 0.04, 0))
    mesh = trimesh.util.concatenate([a, b])
    parts = objects.convex_parts(mesh, "l-shape")
    assert len(parts) >= 2
    assert list((tmp_path / "vhacd").glob("*.npz"))
    again = objects.convex_parts(mesh, "l-shape")
    assert len(again) == len(parts) and all(np.array_equal(x, y) for x, y in zip(parts, again))
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    assert len(objects.convex_parts(box, "box")) == 1


def test_pile_is_inside_the_tote_and_seeded():
    def positions(seed):
        world = World(PhysicsConfig())
        tote = world.add_tote(ToteConfig(center_m=(0.5, 0, 0), inner_size_m=(0.44, 0.34, 0.15)))
        pile = build_pile(world, tote, SceneConfig(objects=6, object_set="procedural"), np.random.default_rng(seed))
        out = np.array([world.body_position(o.body) for o in pile])
        assert all(tote.contains(p) for p in out)
        world.close()
        return out

    np.testing.assert_array_equal(positions(3), positions(3))
    assert not np.allclose(positions(3), positions(4))


def test_more_objects_than_fit_is_refused():
    world = World(PhysicsConfig())
    tote = world.add_tote(ToteConfig(center_m=(0.5, 0, 0), inner_size_m=(0.2, 0.2, 0.1)))
    with pytest.raises(BinpickError, match="use fewer objects"):
        build_pile(world, tote, SceneConfig(objects=150), np.random.default_rng(0))
    world.close()

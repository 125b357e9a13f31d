"""Clutter: drop N objects into the source tote as a pile and let it settle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet
from scipy.spatial.transform import Rotation

from binpick.core.errors import BinpickError
from binpick.core.geometry import snap
from binpick.description.hardware import PhysicsConfig
from binpick.description.scene import SceneConfig
from binpick.sim import objects as obj
from binpick.sim import piles
from binpick.sim.world import Tote, World

BATCH = 5
REDROP_ROUNDS = 6
LOW_SPOT_TRIES = 16
PACKED_GAP_M = 0.004  # between standing objects' footprint circles
PACKED_TRIES = 400
HEAPED_M = 0.03  # a new pile may heap this far over the rim; a part that settles higher is dropped again


@dataclass
class SceneObject:
    body: int
    name: str
    extents_m: np.ndarray
    mesh: object | None = None  # trimesh in the body frame, for recording and labels
    rgba: tuple = (0.5, 0.5, 0.5, 1.0)


def _spawn(world: World, spec, shapes, scene: SceneConfig, physics: PhysicsConfig, pos, orn, rgba) -> SceneObject:
    c = world.client
    if spec.urdf_path is not None:
        body = obj.spawn_urdf_body(c, spec, scene, pos, orn)
        lo, hi = c.getAABB(body)
        o = SceneObject(body, spec.name, np.asarray(hi) - np.asarray(lo), rgba=tuple(rgba))
    else:
        shape = shapes[spec]
        body = obj.spawn_mesh_body(c, shape, physics, scene, pos, orn, rgba)
        o = SceneObject(body, spec.name, shape.extents, shape.mesh, tuple(rgba))
    obj.set_contact_properties(c, body, scene, physics)
    world.track_rest(body)
    return o


def build_pile(world: World, tote: Tote, scene: SceneConfig, rng: np.random.Generator) -> list[SceneObject]:
    """Spawn `scene.objects` objects above the tote, in batches, and settle them. Seeded by `rng`.

    The pile is dumped before the arm works the cell, so it forms in a world of its own: the tote alone, under
    the same physics (no arm over the tote's near end for a tall pile's last objects to bounce off). The settled
    poses are cached (sim/piles.py); either way the parts enter `world` at those poses, at rest, so a pile read
    back and one formed now are the same parts in the same places.
    """
    key = piles.key(world.physics, tote.cfg, scene, rng)
    placed = piles.read(key)
    if placed is None:
        placed = _settled(world.physics, tote, scene, rng)
        piles.write(key, placed)
    return _place(world, scene, placed)


def _settled(physics: PhysicsConfig, tote: Tote, scene: SceneConfig, rng) -> list[piles.Placed]:
    scratch = World(physics)
    try:
        objects = _drop(scratch, scratch.add_tote(tote.cfg), scene, rng)
        out = []
        for o in objects:
            pos, orn = scratch.body_pose(o.body)
            out.append(piles.Placed(o.name, tuple(snap(pos)), tuple(snap(orn)), o.rgba))
        return out
    finally:
        scratch.close()


def _place(world: World, scene: SceneConfig, placed: list[piles.Placed]) -> list[SceneObject]:
    specs = {s.name: s for s in obj.list_object_set(scene.object_set)}
    unique = sorted({p.name for p in placed})
    shapes = {specs[n]: obj.prepare_shape(specs[n], scene) for n in unique if specs[n].urdf_path is None}
    out = []
    for p in placed:
        o = _spawn(world, specs[p.name], shapes, scene, world.physics, p.pos, p.orn, p.rgba)
        if world.physics.sleeping:  # a settled pile is at rest: it sleeps until something touches it
            world.client.changeDynamics(o.body, -1, activationState=pybullet.ACTIVATION_STATE_SLEEP)
        out.append(o)
    return out


def _drop(world: World, tote: Tote, scene: SceneConfig, rng) -> list[SceneObject]:
    catalogue = obj.list_object_set(scene.object_set)
    picks = rng.choice(len(catalogue), size=scene.objects, replace=len(catalogue) < scene.objects)
    specs = [catalogue[i] for i in picks]
    unique = sorted({s for s in specs if s.urdf_path is None}, key=lambda s: s.name)
    meshes = {s: obj.load_mesh(s.mesh_path, s.scale * scene.scale) for s in unique}
    extents = {s: m.extents.copy() for s, m in meshes.items()}
    capacity = tote.shape.volume_m3() * scene.fill_limit
    need = sum(float(np.prod(extents[s])) for s in specs if s in extents) * 0.5  # piles pack boxes at about half
    if need > capacity:
        raise BinpickError(
            f"{scene.objects} objects of set '{scene.object_set}' need about {need * 1e3:.1f} L but the source tote "
            f"holds {capacity * 1e3:.1f} L at fill_limit={scene.fill_limit}; use fewer objects or a larger tote"
        )
    shapes = {s: obj.prepare_shape(s, scene, meshes[s]) for s in unique}  # convex decomposition: after the checks
    if scene.layout == "packed":
        return _stand(world, tote, scene, rng, specs, shapes)
    placed: list[SceneObject] = []
    pending = list(specs)
    for round_ in range(REDROP_ROUNDS):
        for start in range(0, len(pending), BATCH):
            top = _pile_top(world, tote, placed)
            for spec in pending[start : start + BATCH]:
                ext = shapes[spec].extents if spec.urdf_path is None else np.full(3, 0.1)
                r = 0.5 * float(np.max(ext))
                margin = np.maximum(tote.half_inner - r, 0.0)
                if round_ == 0:
                    xy = tote.center[:2] + rng.uniform(-margin, margin)
                else:
                    # An object that rolled off a heaped pile is dropped again over the pile's lowest hollow:
                    # at a random spot it would land on the heap and roll off again.
                    xy = _lowest_spot(world, tote, rng, margin, r)
                top += r + 0.005
                pos = snap((xy[0], xy[1], top + scene.drop_height_m))
                top += r
                orn = snap(Rotation.random(random_state=rng).as_quat())
                rgba = (*snap(rng.uniform(0.15, 0.95, 3)), 1.0)
                placed.append(_spawn(world, spec, shapes, scene, world.physics, pos, orn, rgba))
            world.step(int(0.6 / world.dt))
        world.step(int(scene.settle_s / world.dt))
        outside = [o for o in placed if not tote.contains(world.body_position(o.body), above_rim_m=HEAPED_M)]
        if not outside:
            return placed
        for o in outside:
            world.remove(o.body)
            placed.remove(o)
        pending = [next(s for s in specs if s.name == o.name) for o in outside]
    raise BinpickError(
        f"could not fit {scene.objects} objects inside the source tote; use fewer objects or a larger tote"
    )


def _stand(world: World, tote: Tote, scene: SceneConfig, rng, specs, shapes) -> list[SceneObject]:
    """Packed: each object upright (its longest side vertical) on the floor, footprints apart, random yaw."""
    circles: list[tuple[np.ndarray, float]] = []
    placed: list[SceneObject] = []
    for spec in specs:
        ext = shapes[spec].extents if spec.urdf_path is None else np.full(3, 0.1)
        tall = int(np.argmax(ext))
        upright = {0: Rotation.from_euler("y", 90, degrees=True), 1: Rotation.from_euler("x", 90, degrees=True)}
        lie = upright.get(tall, Rotation.identity())
        yaw = Rotation.from_euler("z", float(rng.uniform(0, 2 * np.pi)))
        r = 0.5 * float(np.hypot(*np.delete(ext, tall))) + PACKED_GAP_M
        margin = tote.half_inner - r
        if np.any(margin <= 0):
            raise BinpickError(f"{spec.name} is too wide to stand in the source tote; use layout pile")
        for _ in range(PACKED_TRIES):
            xy = tote.center[:2] + rng.uniform(-margin, margin)
            if all(np.linalg.norm(xy - c) >= r + rc for c, rc in circles):
                break
        else:
            raise BinpickError(
                f"could not stand {scene.objects} objects of set '{scene.object_set}' upright side by side in the "
                f"source tote (placed {len(circles)}); use fewer objects or layout pile"
            )
        circles.append((xy, r))
        pos = snap((xy[0], xy[1], tote.center[2] + 0.5 * ext[tall] + 0.003))
        orn = snap((yaw * lie).as_quat())
        rgba = (*snap(rng.uniform(0.15, 0.95, 3)), 1.0)
        placed.append(_spawn(world, spec, shapes, scene, world.physics, pos, orn, rgba))
    world.step(int(scene.settle_s / world.dt))
    return placed


def _lowest_spot(world: World, tote: Tote, rng, margin: np.ndarray, r: float, tries: int = LOW_SPOT_TRIES):
    """Of `tries` random spots in the tote, the one whose highest point under an object of radius r is
    lowest."""
    xy = tote.center[:2] + rng.uniform(-margin, margin, size=(tries, 2))
    offsets = np.stack(np.meshgrid(np.linspace(-r, r, 5), np.linspace(-r, r, 5)), axis=-1).reshape(-1, 2)
    pts = snap((xy[:, None, :] + offsets[None]).reshape(-1, 2))
    top = tote.center[2] + tote.cfg.inner_size_m[2] + 1.0
    hits = world.client.rayTestBatch([[x, y, top] for x, y in pts], [[x, y, tote.center[2] - 0.01] for x, y in pts])
    z = np.array([h[3][2] if h[0] >= 0 else tote.center[2] for h in hits]).reshape(tries, -1).max(axis=1)
    return xy[int(np.argmin(snap(z)))]


def _pile_top(world: World, tote: Tote, placed: list[SceneObject]) -> float:
    top = tote.center[2]
    for o in placed:
        lo, hi = world.client.getAABB(o.body)
        top = max(top, hi[2])
    return top

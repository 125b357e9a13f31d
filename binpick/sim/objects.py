"""Object sets and mesh loading: random_urdfs splits, the procedural set, and a user's directory.

Meshes are in metres. Concave meshes are split into convex parts (V-HACD) and the parts are cached,
so that what collides is what the camera sees.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p
import pybullet_data
import trimesh

from binpick.core.errors import BinpickError
from binpick.core.geometry import snap
from binpick.core.paths import OBJECTS_DIR
from binpick.description.hardware import PhysicsConfig
from binpick.description.materials import material
from binpick.description.scene import SceneConfig
from binpick.sim.mesh_check import check_mesh_file

MESH_SUFFIXES = (".obj", ".stl")
CONVEX_ENOUGH = 0.85  # mesh volume / hull volume above which one hull is faithful
MAX_PARTS = 6
OBJECT_SPINNING_FRICTION = 0.1
HULL_VERTICES = 24
# What Bullet can simulate and the hand can hold: thinner than two collision margins, contacts jitter
# through the part; smaller than a finger pad, nothing holds it.
MIN_THICKNESS_M = 0.002
MIN_SIZE_M = 0.01
# random_urdfs meshes that load_mesh rejects (tests/sim/test_objects.py checks the list): never drawn into a pile.
UNSIMULATABLE_RANDOM = frozenset({"168", "295", "297", "602", "824"})
SHIPPED_PARTS = Path(__file__).resolve().parent / "convex_parts.npz"  # scripts/make_convex_parts.py writes it


@dataclass(frozen=True)
class ObjectSpec:
    name: str
    mesh_path: Path | None  # a mesh to build the body from
    urdf_path: Path | None = None  # or a URDF to load as it is
    scale: float = 1.0


def cache_dir() -> Path:
    return Path(os.environ.get("BINPICK_CACHE", Path.home() / ".cache" / "binpick"))


def _random_urdfs(split: str) -> list[ObjectSpec]:
    root = Path(pybullet_data.getDataPath()) / "random_urdfs"
    specs = []
    for folder in sorted(root.iterdir()):
        if not folder.is_dir() or folder.name in UNSIMULATABLE_RANDOM:
            continue
        is_test = folder.name.endswith("0")
        if (split == "train" and is_test) or (split == "test" and not is_test):
            continue
        urdf = folder / f"{folder.name}.urdf"
        scale = float(re.search(r'scale="([0-9.eE+-]+)', urdf.read_text()).group(1))
        specs.append(ObjectSpec(f"random/{folder.name}", folder / f"{folder.name}.obj", None, scale))
    return specs


def _directory(path: Path) -> list[ObjectSpec]:
    specs = []
    for f in sorted(path.rglob("*")):
        if f.suffix.lower() in MESH_SUFFIXES:
            specs.append(ObjectSpec(f"{path.name}/{f.stem}", f))
        elif f.suffix.lower() == ".urdf":
            specs.append(ObjectSpec(f"{path.name}/{f.stem}", None, f))
    if not specs:
        raise BinpickError(f"object set {path} holds no .urdf, .obj or .stl files")
    return specs


def list_object_set(name: str) -> list[ObjectSpec]:
    """Every object of a named set, in a fixed order."""
    named = {"random": "all", "random_train": "train", "random_test": "test"}
    if name in named:
        return _random_urdfs(named[name])
    builtin = OBJECTS_DIR / name
    if "/" not in name and builtin.is_dir():
        return _directory(builtin)
    path = Path(name).expanduser()
    if not path.is_dir():
        raise BinpickError(
            f"object set '{name}' is neither a built-in set (random, random_train, random_test, procedural) "
            "nor an existing directory"
        )
    return _directory(path)


MAX_FACES = 100_000  # 327k and 343k faces failed in createCollisionShape; the built-in sets have at most 2,746


def load_mesh(path: Path, scale: float = 1.0) -> trimesh.Trimesh:
    check_mesh_file(path)
    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types for bad files
        raise BinpickError(f"cannot read mesh {path}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) < 4 or not np.isfinite(mesh.vertices).all():
        raise BinpickError(f"mesh {path} is empty or corrupt (needs at least 4 faces of finite vertices)")
    if len(mesh.faces) > MAX_FACES:
        raise BinpickError(
            f"mesh {path} has {len(mesh.faces):,} faces; binpick takes at most {MAX_FACES:,} (Bullet's shape buffers): "
            "decimate it, e.g. trimesh's simplify_quadric_decimation"
        )
    mesh.apply_scale(scale)
    size = mesh.extents
    if size.max() > 1.0:
        raise BinpickError(f"mesh {path} is {size.max():.2f} m across; meshes must be in metres")
    if size.max() < MIN_SIZE_M:
        raise BinpickError(
            f"mesh {path} is {size.max() * 1e3:.1f} mm across; objects must be at least {MIN_SIZE_M * 1e3:.0f} mm "
            "(a mesh in metres? scale it with scene.scale)"
        )
    if size.min() < MIN_THICKNESS_M:
        raise BinpickError(
            f"mesh {path} is {size.min() * 1e3:.2f} mm thin (flat or degenerate); Bullet cannot simulate objects "
            f"thinner than {MIN_THICKNESS_M * 1e3:.0f} mm"
        )
    return mesh


def convex_parts(mesh: trimesh.Trimesh, key: str) -> list[np.ndarray]:
    """Vertex arrays of convex parts covering the mesh: one hull for a convex enough mesh, else V-HACD's parts,
    from the decompositions shipped for the built-in sets, the user's cache, or computed once and cached."""
    hull = mesh.convex_hull
    if convex_enough(mesh, hull):
        return [np.asarray(mesh.vertices)]
    digest = parts_digest(mesh, key)
    parts = shipped_parts(digest)
    if parts is not None:
        return parts
    cached = cache_dir() / "vhacd" / f"{digest}.npz"
    parts = read_cached_parts(cached)
    if parts is not None:
        return parts
    parts = decompose(mesh, hull)
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
        tmp = cached.with_name(f"{cached.stem}.{os.getpid()}.tmp.npz")  # one per process: workers race here
        np.savez(tmp, **{str(i): v for i, v in enumerate(parts)})
        tmp.replace(cached)
    except OSError:
        pass  # a cache that cannot be written costs time, not results
    return parts


def convex_enough(mesh: trimesh.Trimesh, hull: trimesh.Trimesh) -> bool:
    """One hull is faithful to this mesh: it is closed and fills most of its hull."""
    return bool(mesh.is_watertight and mesh.volume / max(hull.volume, 1e-12) >= CONVEX_ENOUGH)


def parts_digest(mesh: trimesh.Trimesh, key: str) -> str:
    """What a decomposition is filed under: the object's name (not its path, which differs between machines),
    V-HACD's settings and the mesh itself."""
    params = f"{key}|{MAX_PARTS}|{HULL_VERTICES}|snapped".encode()
    return hashlib.sha1(params + mesh.vertices.tobytes() + mesh.faces.tobytes()).hexdigest()[:16]


def decompose(mesh: trimesh.Trimesh, hull: trimesh.Trimesh) -> list[np.ndarray]:
    import vhacdx

    raw = vhacdx.compute_vhacd(
        mesh.vertices, mesh.faces, maxConvexHulls=MAX_PARTS, resolution=20000, maxNumVerticesPerCH=HULL_VERTICES
    )
    return [snap(v) for v, _ in raw if len(v) >= 4] or [snap(hull.vertices)]


@functools.cache
def _shipped() -> tuple[np.ndarray, dict[str, tuple[int, list[int]]]]:
    """The shipped decompositions: every part's vertices stacked, and digest -> (first row, rows per part)."""
    if not SHIPPED_PARTS.is_file():
        return np.zeros((0, 3)), {}
    with np.load(SHIPPED_PARTS) as data:
        vertices, digests, sizes = data["vertices"], data["digests"], data["sizes"]
    index, row = {}, 0
    for digest, counts in zip(digests, sizes):
        counts = [int(n) for n in counts if n > 0]  # rows of MAX_PARTS counts, padded with zeros
        index[str(digest)] = (row, counts)
        row += sum(counts)
    return vertices, index


def shipped_parts(digest: str) -> list[np.ndarray] | None:
    """The built-in sets' decompositions, made by scripts/make_convex_parts.py and shipped with the package: a
    fresh machine skips V-HACD (about 0.45 s a shape), and every machine collides with the same parts."""
    vertices, index = _shipped()
    if digest not in index:
        return None
    start, counts = index[digest]
    rows = np.cumsum([start, *counts])
    return [vertices[a:b].copy() for a, b in zip(rows[:-1], rows[1:])]


def read_cached_parts(path: Path) -> list[np.ndarray] | None:
    """Cached convex parts, or None when the entry is missing or does not read back (then it is recomputed)."""
    if not path.is_file():
        return None
    try:
        with np.load(path) as data:
            parts = [np.asarray(data[k], dtype=float) for k in sorted(data.files, key=int)]
    except Exception:  # a torn or foreign file: zipfile, pickle and value errors alike
        return None
    if not parts or any(v.ndim != 2 or v.shape[1] != 3 or len(v) < 4 or not np.isfinite(v).all() for v in parts):
        return None
    return parts


@dataclass
class ObjectShape:
    """Collision and visual data for one object, centred on its centroid."""

    parts: list[np.ndarray]
    mesh: trimesh.Trimesh
    extents: np.ndarray
    volume_m3: float = 0.0  # the solid's (its hull's where the mesh is not closed)
    inertia_per_kg: tuple[float, float, float] = (0.0, 0.0, 0.0)  # about the centre's axes, per kg of mass

    def mass_kg(self, density_kg_m3: float) -> float:
        return float(snap(density_kg_m3 * self.volume_m3))


def mass_properties(mesh: trimesh.Trimesh) -> tuple[float, tuple[float, float, float]]:
    """Volume, and the inertia diagonal per kilogram about the body frame's axes (its origin at the box centre,
    where the body's frame and its inertial frame both sit): trimesh's tensor, moved there by the parallel-axis
    rule. The products of inertia are left out (Bullet takes a diagonal, and an eigen-decomposition's axes
    could differ in sign between LAPACK kernels)."""
    solid = mesh if mesh.is_watertight and mesh.volume > 0 else mesh.convex_hull
    volume = float(solid.volume)
    unit = solid.copy()
    unit.density = 1.0 / volume  # a body of 1 kg
    d = np.asarray(unit.center_mass)
    tensor = np.asarray(unit.moment_inertia) + (d @ d * np.eye(3) - np.outer(d, d))
    diag = np.maximum(np.diag(tensor), 1e-12)
    return _digits(volume), (_digits(diag[0]), _digits(diag[1]), _digits(diag[2]))


def _digits(x: float) -> float:
    """Six significant digits: sums over a mesh's faces differ in the last bits between SIMD kernels, and the
    SNAP grid is too coarse for a volume of cm^3 or an inertia of g cm^2."""
    return float(f"{float(x):.6g}")


def prepare_shape(spec: ObjectSpec, scene: SceneConfig, mesh: trimesh.Trimesh | None = None) -> ObjectShape:
    """The shape to spawn; `mesh`, the spec's mesh as load_mesh gave it, when the caller has it already (it is
    centred in place)."""
    mesh = load_mesh(spec.mesh_path, spec.scale * scene.scale) if mesh is None else mesh
    center = mesh.bounds.mean(axis=0)
    mesh.apply_translation(-center)
    parts = convex_parts(mesh, spec.name)
    volume, inertia = mass_properties(mesh)
    return ObjectShape(parts, mesh, mesh.extents.copy(), volume, inertia)


def _parts_obj(parts: list[np.ndarray]) -> Path:
    """pybullet builds a compound of convex hulls from a multi-object .obj file, so write one (once: the file is
    named after the parts, so the hulls are built only when it is missing)."""
    digest = hashlib.sha1(b"".join(np.ascontiguousarray(v).tobytes() for v in parts)).hexdigest()[:16]
    for folder in (cache_dir() / "parts", Path(tempfile.gettempdir()) / f"binpick-parts-{os.getuid()}"):
        path = folder / f"{digest}.obj"
        if path.is_file():
            return path
        try:
            _write_parts(parts, path)
            return path
        except OSError:
            continue  # a cache that cannot be written (read-only, or a read-only HOME) costs time, not results
    raise BinpickError(f"cannot write the collision shape of a part to {cache_dir()} or the temporary directory")


def _write_parts(parts: list[np.ndarray], path: Path) -> None:
    lines, offset = [], 1
    for i, h in enumerate(trimesh.convex.convex_hull(v) for v in parts):
        lines.append(f"o part{i}")
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in h.vertices]
        lines += [f"f {a + offset} {b + offset} {c + offset}" for a, b, c in h.faces]
        offset += len(h.vertices)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)


def spawn_mesh_body(client, shape: ObjectShape, physics: PhysicsConfig, scene: SceneConfig, pos, orn, rgba):
    if len(shape.parts) > 1:
        col = client.createCollisionShape(p.GEOM_MESH, fileName=str(_parts_obj(shape.parts)))
    else:
        verts = shape.parts[0]
        if physics.hull_vertices_only:
            verts = trimesh.convex.convex_hull(verts).vertices
        col = client.createCollisionShape(p.GEOM_MESH, vertices=np.asarray(verts).tolist())
    vis = client.createVisualShape(
        p.GEOM_MESH,
        vertices=shape.mesh.vertices.tolist(),
        indices=shape.mesh.faces.reshape(-1).tolist(),
        rgbaColor=list(rgba),
    )
    stuff = material(scene.material)
    mass = scene.mass_kg if scene.mass_kg is not None else shape.mass_kg(stuff.density_kg_m3)
    body = client.createMultiBody(
        mass, col, vis, basePosition=list(pos), baseOrientation=list(orn), useMaximalCoordinates=physics.rigid_parts
    )
    inertia = [mass * i for i in shape.inertia_per_kg]
    if physics.rigid_parts:  # a rigid body's inertia is set with its mass: left out, pybullet reads -1 kg (NaN)
        client.changeDynamics(body, -1, mass=mass, localInertiaDiagonal=inertia)
    else:
        client.changeDynamics(body, -1, localInertiaDiagonal=inertia)
    return body


def spawn_urdf_body(client, spec: ObjectSpec, scene: SceneConfig, pos, orn):
    try:
        tree = ET.parse(spec.urdf_path)
    except ET.ParseError:
        raise BinpickError(f"cannot load object URDF {spec.urdf_path}: not valid XML") from None
    for mesh in tree.getroot().iter("mesh"):  # what Bullet would load, checked as a mesh of the set is
        name = (mesh.get("filename") or "").replace("package://", "")
        if Path(name).suffix.lower() in MESH_SUFFIXES:
            check_mesh_file(spec.urdf_path.parent / name)
    try:
        body = client.loadURDF(str(spec.urdf_path), list(pos), list(orn), globalScaling=spec.scale * scene.scale)
    except p.error:
        raise BinpickError(f"cannot load object URDF {spec.urdf_path}") from None
    return body


def set_contact_properties(client, body: int, scene: SceneConfig, physics: PhysicsConfig) -> None:
    # Bullet multiplies the two bodies' spinning-friction coefficients; with the finger's this gives
    # the torsional friction of a pad contact patch of a few millimetres (see robot.PAD_SPINNING_FRICTION).
    client.changeDynamics(
        body,
        -1,
        lateralFriction=scene.part_friction(),
        spinningFriction=OBJECT_SPINNING_FRICTION,
        restitution=material(scene.material).restitution,
    )
    if scene.mass_kg is not None:
        client.changeDynamics(body, -1, mass=scene.mass_kg)
    if physics.sleeping:
        client.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING)
    else:
        client.changeDynamics(body, -1, activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING)

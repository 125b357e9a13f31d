"""Settled piles on disk: a cell that reruns a seed (a sweep's variants, the result set, the tests) reads its pile
back instead of dropping and settling 30 parts again, about 3 s of every start-up.

A pile is filed under everything it depends on: the physics, the tote, the scene, the seed's generator state, the
code that forms it (binpick/sim, binpick/description, the shipped convex parts), the libraries that draw and
simulate it, and the object set's files. Anything else, and the entry is a miss: the pile is formed again. A
damaged entry reads as a miss too.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy
import pybullet
import scipy

from binpick.sim import objects as obj

CODE = (Path(__file__).resolve().parent, Path(__file__).resolve().parent.parent / "description")
FORMAT = 1


@dataclass(frozen=True)
class Placed:
    """One settled part: which object, where it rests (position, quaternion xyzw) and its colour."""

    name: str
    pos: tuple[float, float, float]
    orn: tuple[float, float, float, float]
    rgba: tuple[float, float, float, float]


def key(physics, tote_cfg, scene, rng) -> str:
    h = hashlib.sha256()
    described = [FORMAT, physics.model_dump(mode="json"), tote_cfg.model_dump(mode="json"),
                 scene.model_dump(mode="json"), rng.bit_generator.state,
                 [numpy.__version__, scipy.__version__, pybullet.getAPIVersion()]]  # fmt: skip
    h.update(json.dumps(described, sort_keys=True, default=str).encode())
    h.update(_code_digest().encode())
    h.update(_set_digest(scene.object_set).encode())
    return h.hexdigest()[:24]


@functools.cache
def _code_digest() -> str:
    h = hashlib.sha256()
    for folder in CODE:
        for f in sorted(folder.glob("*.py")) + sorted(folder.glob("*.npz")):
            h.update(f.name.encode() + f.read_bytes())
    return h.hexdigest()


@functools.cache
def _set_digest(object_set: str) -> str:
    """The set's files by name, size and modification time: a mesh edited in place is a new pile."""
    h = hashlib.sha256()
    for spec in obj.list_object_set(object_set):
        for path in (spec.mesh_path, spec.urdf_path):
            if path is not None and path.is_file():
                st = path.stat()
                h.update(f"{spec.name}|{path.name}|{spec.scale!r}|{st.st_size}|{st.st_mtime_ns}".encode())
    return h.hexdigest()


def _path(k: str) -> Path:
    return obj.cache_dir() / "piles" / f"{k}.json"


def read(k: str) -> list[Placed] | None:
    try:
        rows = json.loads(_path(k).read_text())
        placed = [Placed(r["name"], tuple(r["pos"]), tuple(r["orn"]), tuple(r["rgba"])) for r in rows]
    except (OSError, ValueError, TypeError, KeyError):
        return None
    shapes = all(len(p.pos) == 3 and len(p.orn) == 4 and len(p.rgba) == 4 for p in placed)
    numbers = shapes and all(
        isinstance(x, (int, float)) and math.isfinite(x) for p in placed for x in (*p.pos, *p.orn, *p.rgba)
    )
    return placed if placed and numbers else None


def write(k: str, placed: list[Placed]) -> None:
    rows = [{"name": p.name, "pos": [float(x) for x in p.pos], "orn": [float(x) for x in p.orn],
             "rgba": [float(x) for x in p.rgba]} for p in placed]  # fmt: skip
    path = _path(k)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp")  # one per process: sweep workers race here
        tmp.write_text(json.dumps(rows))
        tmp.replace(path)
    except OSError:
        pass  # a cache that cannot be written costs time, not results

"""Regenerate binpick/sim/convex_parts.npz: V-HACD's convex parts of every concave shape in the built-in object
sets (random, which holds random_train and random_test, and procedural), at the default scene scale, so that a
fresh machine's first run skips the decomposition and every machine collides with the same parts.

    .venv/bin/python scripts/make_convex_parts.py [--workers 2]

Rerun it after changing a built-in set, V-HACD's settings in binpick/sim/objects.py, or the trimesh version
(a changed mesh files under another digest; binpick then computes and caches that shape itself).
"""

from __future__ import annotations

import argparse
from multiprocessing import Pool

import numpy as np

from binpick.config import SceneConfig
from binpick.core.errors import BinpickError
from binpick.sim import objects as obj


def parts_of(spec: obj.ObjectSpec):
    """(digest, parts) for a concave shape, None for a convex one or one binpick refuses to load."""
    try:
        mesh = obj.load_mesh(spec.mesh_path, spec.scale * SceneConfig().scale)
    except BinpickError:
        return None
    mesh.apply_translation(-mesh.bounds.mean(axis=0))  # as prepare_shape centres it
    hull = mesh.convex_hull
    if obj.convex_enough(mesh, hull):
        return None
    return obj.parts_digest(mesh, spec.name), obj.decompose(mesh, hull)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    specs = [s for name in ("random", "procedural") for s in obj.list_object_set(name) if s.mesh_path is not None]
    with Pool(args.workers) as pool:
        found = [r for r in pool.imap(parts_of, specs, chunksize=4) if r is not None]
    found.sort(key=lambda r: r[0])
    sizes = np.zeros((len(found), obj.MAX_PARTS), dtype=np.int32)
    for i, (_, parts) in enumerate(found):
        sizes[i, : len(parts)] = [len(v) for v in parts]
    vertices = np.concatenate([v for _, parts in found for v in parts])
    digests = np.array([d for d, _ in found])
    np.savez_compressed(obj.SHIPPED_PARTS, vertices=vertices, digests=digests, sizes=sizes)
    print(f"{len(found)} concave shapes of {len(specs)}, {len(vertices)} vertices -> {obj.SHIPPED_PARTS}")


if __name__ == "__main__":
    main()

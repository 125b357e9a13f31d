"""Regenerate binpick/description/objects/procedural/: simple household-sized solids in metres (boxes, cylinders,
capsules, L-brackets and tees as two overlapping boxes), seeded so the set never changes unless this script does.
Run: python scripts/make_procedural.py
"""

from pathlib import Path

import numpy as np
import trimesh

OUT = Path(__file__).resolve().parents[1] / "binpick" / "description" / "objects" / "procedural"


def shapes(rng):
    for i in range(8):
        yield f"box_{i:02d}", trimesh.creation.box(rng.uniform([0.02, 0.03, 0.02], [0.06, 0.12, 0.06]))
    for i in range(5):
        r, h = rng.uniform(0.012, 0.032), rng.uniform(0.04, 0.12)
        yield f"cylinder_{i:02d}", trimesh.creation.cylinder(radius=r, height=h, sections=24)
    for i in range(4):
        r, h = rng.uniform(0.012, 0.025), rng.uniform(0.03, 0.08)
        yield f"capsule_{i:02d}", trimesh.creation.capsule(radius=r, height=h, count=[12, 12])
    for i in range(4):
        a, b, t = rng.uniform(0.05, 0.10), rng.uniform(0.04, 0.08), rng.uniform(0.015, 0.03)
        bar = trimesh.creation.box((a, t, t))
        leg = trimesh.creation.box((t, b, t))
        leg.apply_translation(((a - t) / 2, (b - t) / 2, 0))
        yield f"lbracket_{i:02d}", trimesh.util.concatenate([bar, leg])
    for i in range(3):
        a, b, t = rng.uniform(0.06, 0.10), rng.uniform(0.04, 0.07), rng.uniform(0.015, 0.025)
        bar = trimesh.creation.box((a, t, t))
        stem = trimesh.creation.box((t, b, t))
        stem.apply_translation((0, b / 2, 0))
        yield f"tee_{i:02d}", trimesh.util.concatenate([bar, stem])


def main():
    OUT.mkdir(exist_ok=True)
    for name, mesh in shapes(np.random.default_rng(7)):
        mesh.export(OUT / f"{name}.obj")


if __name__ == "__main__":
    main()

"""Materials of the cell: friction, restitution and density, each from a source (docs/fidelity.md).

Bullet combines two bodies' coefficients by multiplying them, so each material carries a factor, the square
root of its static friction against itself, and a pair's coefficient is the geometric mean of the two
materials' own: the mixing rule Bullet's product makes. Static coefficients are the middle of the ranges in
the table of static friction of engineering materials that docs/fidelity.md cites; restitution multiplies
too. The robot's links keep no restitution: Bullet's restitution on a motor-held contact adds energy each
step, and the fingers chattered at up to 4 m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Material:
    name: str
    self_friction: float  # static, against itself
    density_kg_m3: float
    restitution: float  # Bullet's factor; a pair's coefficient of restitution is the product

    @property
    def friction(self) -> float:
        """Bullet's lateral friction factor: a pair's coefficient is the product of the two."""
        return math.sqrt(self.self_friction)


MATERIALS = {
    m.name: m
    for m in (
        Material("abs", 0.675, 1050.0, 0.6),  # ABS 0.60-0.75; 1.04-1.06 g/cm3
        Material("polypropylene", 0.40, 905.0, 0.7),  # PP 0.35-0.45; 0.90-0.91 g/cm3
        Material("polystyrene", 0.525, 1050.0, 0.6),  # PS 0.45-0.60
        Material("rubber_pad", 2.0, 1200.0, 0.0),  # natural rubber 1.0-4.0, its geometric middle
        Material("aluminium", 0.375, 2700.0, 0.0),  # aluminium 0.30-0.45; 6061 2.70 g/cm3
        Material("concrete", 0.62, 2400.0, 0.5),  # the cell's floor (wood on concrete 0.62)
        Material("wood", 0.40, 600.0, 0.5),  # dry wood 0.30-0.50
    )
}


def known_material(name: str) -> str:
    """A config's material name, checked."""
    if name not in MATERIALS:
        raise ValueError(f"unknown material '{name}'; choose one of: {', '.join(MATERIALS)}")
    return name


def material(name: str) -> Material:
    return MATERIALS[name]


def pair_friction(a: str, b: str) -> float:
    return MATERIALS[a].friction * MATERIALS[b].friction

"""The scene: which objects go into the source tote, how many, and how they are dropped."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator

from binpick.core.base_config import Strict
from binpick.description.materials import known_material, material


class SceneConfig(Strict):
    objects: int = Field(30, ge=1, le=200, description="Objects dropped into the source tote.")
    object_set: str = Field("random", description="random, random_train, random_test, procedural, or a directory.")
    material: str = Field(
        "abs", description="The parts' material (description/materials.py): friction, restitution and density."
    )
    mass_kg: float | None = Field(
        None,
        ge=0.005,
        le=10.0,
        description="Every part's mass, 5 g to 10 kg; unset: the material's density times the mesh's volume.",
    )
    friction: float | None = Field(
        None, gt=0, le=10.0, description="Bullet's friction factor for every part; unset: the material's."
    )

    def part_friction(self) -> float:
        """Bullet's friction factor for every part: `friction` where set, else the material's."""
        return material(self.material).friction if self.friction is None else self.friction

    @field_validator("material")
    @classmethod
    def _material(cls, v: str) -> str:
        return known_material(v)

    scale: float = Field(1.0, gt=0, le=10.0, description="Extra scale on every object mesh.")
    drop_height_m: float = Field(
        0.05, ge=0, le=1.0, description="Gap above the pile at which each new object is released."
    )
    settle_s: float = Field(1.0, gt=0, le=60.0)
    fill_limit: float = Field(0.6, gt=0, le=1, description="Largest share of the tote volume the objects may take.")
    layout: Literal["pile", "packed"] = Field(
        "pile",
        description="pile: dropped at random poses into a heap; packed: stood upright, longest side vertical, side by "
        "side on the tote floor at random yaws, as in GIGA's packed scenes.",
    )

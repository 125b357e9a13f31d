"""Each proposer's options, compute budget and builder, as one config class per proposer.

`perception` in the cell config is one of these, chosen by its `proposer` key. Adding a proposer is one
module that registers its factory and one class here, added to `PerceptionConfig`.
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field, model_validator

from binpick.strict import Strict

MODALITIES = ("rgb", "depth", "rgbd")  # GraspVDN's inputs
Modality = Literal[MODALITIES]


class ReperceiveConfig(Strict):
    """A second look from the wrist camera on the way down, to refine the chosen grasp."""

    enabled: bool = Field(False, description="Look again during the approach and refine the grasp.")
    height_m: float = Field(
        0.35,
        gt=0,
        le=1.0,
        description="Camera height above the chosen grasp at the first extra look; the last look must come "
        "before the pre-grasp (above motion.pregrasp_m plus the camera's height above the TCP).",
    )
    looks: int = Field(1, ge=1, le=4, description="Extra looks during one approach.")
    look_speed_mps: float = Field(
        0.25, gt=0, le=1.0, description="Camera speed, straight down, as it passes the look pose (capture move)."
    )
    spacing_m: float = Field(0.06, gt=0, description="Height between consecutive extra looks.")
    capture: Literal["move", "stop"] = Field(
        "move",
        description="move: capture on the move, with motion blur, while the arm keeps going; "
        "stop: brake, capture at rest, then go on.",
    )
    match_radius_m: float = Field(
        0.03, gt=0, description="A detection this close to the target grasp (3D) is the target seen again."
    )

    @model_validator(mode="after")
    def _positive(self) -> ReperceiveConfig:
        if self.height_m - (self.looks - 1) * self.spacing_m <= 0:
            raise ValueError("the last look would be below the grasp; use fewer looks or a smaller spacing")
        return self

    def heights(self) -> list[float]:
        return [self.height_m - k * self.spacing_m for k in range(self.looks)]


class ProposerConfig(Strict):
    """What every proposer shares: how many grasps it returns, and the looks during the approach."""

    budget_s: ClassVar[float] = 0.3  # compute slot per call in clock=budget mode, unless compute sets one
    module: ClassVar[str] = ""  # imported to register the factory

    max_grasps: int = Field(50, ge=1, description="Ranked grasps a proposer returns per image.")
    centre_weight: float = Field(
        0.3,
        ge=0,
        le=2.0,
        description="Score taken off a grasp whose closing line passes 3 cm or more from the middle of the "
        "object as the depth image shows it (in proportion below 3 cm): held off centre, parts turn in the "
        "fingers and slip. Applies to every proposal the cell ranks, fallbacks included.",
    )
    width_weight: float = Field(
        0.0,
        ge=0,
        le=2.0,
        description="Score taken off a grasp opening 6.5 cm or wider (in proportion from 4.5 cm): wide holds "
        "slip more often. Applies to every proposal the cell ranks, fallbacks included.",
    )
    reperceive: ReperceiveConfig = ReperceiveConfig()
    fallback: list[str] = Field(
        default_factory=list,
        description="Proposers asked in turn, on the same image, when this one finds nothing to pick "
        "(the recovery ladder's first rung); each with its default options and budget.",
    )

    @model_validator(mode="after")
    def _known_fallbacks(self) -> ProposerConfig:
        for name in self.fallback:
            if name not in PROPOSER_CONFIGS or name == self.proposer:
                others = [n for n in PROPOSER_CONFIGS if n != self.proposer]
                raise ValueError(f"fallback '{name}' is not another proposer; choose from: {', '.join(others)}")
        return self

    def fallbacks(self) -> list[ProposerConfig]:
        return [PROPOSER_CONFIGS[name]() for name in self.fallback]

    def options(self) -> dict:
        """Keyword arguments for the proposer's factory: its own fields."""
        common = set(ProposerConfig.model_fields) | {"proposer"}
        return {k: getattr(self, k) for k in type(self).model_fields if k not in common}

    def build(self):
        import importlib

        from binpick.perception.grasp import make_proposer

        importlib.import_module(self.module)
        return make_proposer(self.proposer, **self.options())


class GraspVDNConfig(ProposerConfig):
    budget_s: ClassVar[float] = 0.1
    module: ClassVar[str] = "binpick.perception.graspvdn.proposer"  # torch loads only when it is used

    proposer: Literal["graspvdn"] = "graspvdn"
    fallback: list[str] = Field(
        default_factory=lambda: ["analytic"],
        description="Proposers asked in turn, on the same image, when GraspVDN finds nothing to pick.",
    )
    modality: Modality = Field("rgbd", description="GraspVDN input; picks the shipped weights.")
    checkpoint: str | None = Field(None, description="GraspVDN weights of your own instead of the shipped ones.")
    width: Literal["paper", "depth"] = Field(
        "depth",
        description="GraspVDN width and depth: paper = open fully, fixed depth (Eq. 10's w at half the maximum "
        "opening); depth = from the depth profile along the opening line.",
    )
    approach: Literal["axis", "ray"] = Field(
        "axis", description="GraspVDN approach: the optical axis, or the ray to the grasp point (Eq. 15)."
    )


class AnalyticConfig(ProposerConfig):
    budget_s: ClassVar[float] = 0.3  # it measures ~0.2-0.26 s here
    module: ClassVar[str] = "binpick.perception.analytic"

    proposer: Literal["analytic"] = "analytic"


PerceptionConfig = Annotated[GraspVDNConfig | AnalyticConfig, Field(discriminator="proposer")]
PROPOSER_CONFIGS = {c.model_fields["proposer"].default: c for c in (GraspVDNConfig, AnalyticConfig)}


def common_keys() -> set[str]:
    """The perception keys every proposer takes with the same default, and the key that picks the proposer."""
    dumps = [c().model_dump() for c in PROPOSER_CONFIGS.values()]
    return {k for k in ProposerConfig.model_fields if all(d[k] == dumps[0][k] for d in dumps)} | {"proposer"}

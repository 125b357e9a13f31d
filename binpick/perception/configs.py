"""Each proposer's options, compute budget and builder, as one config class per proposer.

`perception` in the cell config is one of these, chosen by its `proposer` key. Adding a proposer is one
module that registers its factory and one class here, added to `PerceptionConfig`.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import Discriminator, Field, Tag, field_validator, model_validator

from binpick.core.strict import Strict

MODALITIES = ("rgb", "depth", "rgbd")  # GraspVDN's inputs
RERANK_SLOT_S = 0.05  # the quality re-ranking of 50 candidates: 0.21x the analytic proposer (perception_latency.py)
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
    charges_overrun: ClassVar[bool] = False  # binpick's own proposers have a known cost: their slot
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
    rerank: Literal["none", "quality"] = Field(
        "none",
        description="quality: the grasp-quality network scores every candidate (the fallbacks' and plugins' too), "
        "drops those below quality_min and orders the rest by its score; its compute is on the clock.",
    )
    quality_min: float = Field(
        0.9,
        ge=0,
        le=1,
        description="With rerank quality: the least predicted chance of holding worth trying (the shipped network "
        "predicts 0.85-0.97; chosen on seeds 400-407).",
    )
    quality_top: int = Field(
        50,
        ge=1,
        description="With rerank quality: only the proposer's best this many are scored and kept (the trials drew "
        "from each proposer's ten best; keeping ten did worse on seeds 400-407, 0.913 against 0.963).",
    )
    quality_weights: str | None = Field(None, description="Grasp-quality weights of your own instead of the shipped.")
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

    def slot_s(self, proposer=None) -> float:
        """Compute slot charged per call in clock=budget mode (unless compute.perception_budget_s is set)."""
        return self.budget_s

    def rerank_slot_s(self) -> float:
        """The slot the re-ranking adds to every call it scores."""
        return RERANK_SLOT_S if self.rerank == "quality" else 0.0

    def fallbacks(self) -> list[ProposerConfig]:
        return [PROPOSER_CONFIGS[name]() for name in self.fallback]

    def factory_options(self) -> dict:
        """Keyword arguments for the proposer's factory: its own fields."""
        common = set(ProposerConfig.model_fields) | {"proposer"}
        return {k: getattr(self, k) for k in type(self).model_fields if k not in common}

    def build(self):
        import importlib

        from binpick.perception.grasp import make_proposer

        if self.module:
            importlib.import_module(self.module)
        return make_proposer(self.proposer, **self.factory_options())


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
    peak_threshold: float = Field(
        0.3,
        gt=0,
        lt=1,
        description="Heatmap peaks above this are detections (weaker ones are kept when fewer than 3 pass). "
        "Lower finds more parts and more wrong peaks; binpick evaluate --peak-threshold shows the trade.",
    )
    cross: bool = Field(
        False,
        description="Also propose each peak's grasp turned a quarter turn, scored at 0.3 of the peak, for parts "
        "where the predicted direction puts the palm against a wall.",
    )

    @model_validator(mode="after")
    def _checkpoint_modality(self) -> GraspVDNConfig:
        """A checkpoint knows its input: a modality given beside it must agree, and one not given is its."""
        if self.checkpoint is None:
            return self
        from binpick.perception.graspvdn.checkpoint import modality_of

        theirs = modality_of(self.checkpoint)
        if "modality" in self.model_fields_set and self.modality != theirs:
            raise ValueError(
                f"checkpoint {self.checkpoint} takes {theirs} input, not {self.modality}; "
                f"pass --modality {theirs}, or leave it out"
            )
        self.__dict__["modality"] = theirs  # not through validate_assignment, which would run this again
        return self


class AnalyticConfig(ProposerConfig):
    budget_s: ClassVar[float] = 0.3  # it measures ~0.2-0.26 s here
    module: ClassVar[str] = "binpick.perception.analytic"

    proposer: Literal["analytic"] = "analytic"


UNKNOWN_COST_S = 0.5  # the compute slot of a policy binpick knows nothing about


class PluginConfig(ProposerConfig):
    """Your own policy: `MODULE:FACTORY`, or a name an installed package registers in the entry-point group
    `binpick.proposers`. `FACTORY(**options)` must return a callable from PerceptionRequest to a list of Grasp.
    Its cost is unknown to binpick: physics steps through `compute_s` per call, and measured time beyond that
    is charged too, as cell time with the world frozen, so it counts in MPPH and the picks stay the same."""

    proposer: str = Field(min_length=1, description="MODULE:FACTORY or an entry-point name.")
    options: dict[str, Any] = Field(default_factory=dict, description="Keyword arguments for the factory.")
    compute_s: float = Field(UNKNOWN_COST_S, ge=0, le=60.0, description="Compute slot per call (budget clock).")
    timeout_s: float = Field(
        30.0, gt=0, le=3600, description="The longest one call may take; beyond it the episode ends, its picks kept."
    )
    charges_overrun: ClassVar[bool] = True

    @model_validator(mode="after")
    def _known(self) -> PluginConfig:
        from binpick.perception.grasp import known_plugin

        if not known_plugin(self.proposer):
            raise ValueError(
                f"unknown proposer '{self.proposer}'; choose one of: {', '.join(PROPOSER_CONFIGS)}, an installed "
                "plugin, or MODULE:FACTORY for your own"
            )
        return self

    def slot_s(self, proposer=None) -> float:
        return self.compute_s

    def factory_options(self) -> dict:
        return dict(self.options)

    def build(self):
        from binpick.perception.guard import Guarded

        return Guarded(super().build(), self.proposer, self.timeout_s)


class RemoteConfig(ProposerConfig):
    """A policy served by another process or machine (`binpick serve`, or `binpick.remote.serve`). The round
    trip is measured and charged to perception; the slot is the server's own unless `compute_s` is set."""

    module: ClassVar[str] = "binpick.remote.client"
    charges_overrun: ClassVar[bool] = True

    proposer: Literal["remote"] = "remote"
    url: str = Field(description="Where the policy server listens: tcp://HOST:PORT.")
    timeout_s: float = Field(30.0, gt=0, le=3600, description="How long to wait for one answer before giving up.")
    compute_s: float | None = Field(None, ge=0, le=60.0, description="Compute slot per call; unset: the server's.")

    @field_validator("url")
    @classmethod
    def _tcp(cls, url: str) -> str:
        import re

        if not re.fullmatch(r"tcp://[^:/\s]+:\d{1,5}", url):
            raise ValueError(f"expected tcp://HOST:PORT, e.g. tcp://127.0.0.1:5555, got '{url}'")
        return url

    def slot_s(self, proposer=None) -> float:
        if self.compute_s is not None:
            return self.compute_s
        return float(getattr(proposer, "slot_s", UNKNOWN_COST_S))  # the server's, from its hello

    def build(self):
        from binpick.remote.client import RemoteProposer

        return RemoteProposer(self.url, self.timeout_s)


BUILT_IN_CONFIGS = (GraspVDNConfig, AnalyticConfig, RemoteConfig)
PROPOSER_CONFIGS = {c.model_fields["proposer"].default: c for c in BUILT_IN_CONFIGS}
TAGS = (*PROPOSER_CONFIGS, "plugin")


def _which(value) -> str:
    name = value.get("proposer", "graspvdn") if isinstance(value, dict) else getattr(value, "proposer", "graspvdn")
    return name if name in PROPOSER_CONFIGS else "plugin"


PerceptionConfig = Annotated[
    Annotated[GraspVDNConfig, Tag("graspvdn")]
    | Annotated[AnalyticConfig, Tag("analytic")]
    | Annotated[RemoteConfig, Tag("remote")]
    | Annotated[PluginConfig, Tag("plugin")],
    Discriminator(_which),
]


def common_keys() -> set[str]:
    """The perception keys every proposer takes with the same default, and the key that picks the proposer."""

    def default(cls, key):
        return cls.model_fields[key].get_default(call_default_factory=True)

    classes = list(PROPOSER_CONFIGS.values())
    same = {k for k in ProposerConfig.model_fields if all(default(c, k) == default(classes[0], k) for c in classes)}
    return same | {"proposer"}

"""The table of proposers, and what every proposer's config shares.

A proposer registers its config class with `@register_proposer(name, factory="module:function")`, in the module
beside its code. The one table feeds the config's choice of proposer (`perception.proposer`, a tagged union), the
built-in names, each one's compute slot and what `binpick serve` tells its clients; the factory module is imported
only when the proposer is built (torch loads with GraspVDN alone). docs/plugins.md shows how to add one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, ClassVar, Literal, Union

from pydantic import Discriminator, Field, Tag, model_validator

from binpick.core.base_config import Strict
from binpick.perception.checks import CHECKS
from binpick.perception.slots import measured_slot

MODALITIES = ("rgb", "depth", "rgbd")  # GraspVDN's inputs
RERANK_SLOT_S = 0.05  # the quality re-ranking of 50 candidates: 0.21x the analytic proposer (perception_latency.py)
UNKNOWN_COST_S = 0.5  # the compute slot of a policy binpick knows nothing about
PLUGIN = "plugin"  # the union's tag for a policy of the user's own (perception/plugin.py)
Modality = Literal[MODALITIES]


@dataclass(frozen=True)
class Entry:
    config: type  # the ProposerConfig subclass that holds its options
    factory: str  # "module:function", called with the config's own fields; returns the proposer
    slot_known: bool = True  # its config's budget_s is what it costs (a relay to a server is not)


PROPOSERS: dict[str, Entry] = {}


def register_proposer(name: str, factory: str, slot_known: bool = True):
    """Class decorator on a proposer's config: `name` is its proposer, built by `factory` ("module:function")."""

    def wrap(cls):
        PROPOSERS[name] = Entry(cls, factory, slot_known)
        return cls

    return wrap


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
    max_turn_deg: float = Field(
        30.0,
        ge=0,
        le=90.0,
        description="A detection whose opening turns further than this from the target grasp's is another grasp, "
        "not the target's refined: the approach goes on as planned where the target is in place. On 400-419 "
        "(issue 49), refinements that turned the opening 60 degrees or more succeeded 7 of 15, six fingers "
        "meeting the tote, and 30-60 degrees 14 of 18, against 0.905 of 253 under 30. 90: any turn.",
    )
    only_where: list[str] = Field(
        default_factory=list,
        description="Look only where the first view's chosen grasp fails one of these shared checks "
        "(perception.checks names, e.g. fingers); empty: at every pick. [fingers] on 420-459 (issue 49): success "
        "+0.004, MPPH -12.6 against the looks off.",
    )

    @model_validator(mode="after")
    def _positive(self) -> ReperceiveConfig:
        if self.height_m - (self.looks - 1) * self.spacing_m <= 0:
            raise ValueError("the last look would be below the grasp; use fewer looks or a smaller spacing")
        unknown = sorted(set(self.only_where) - set(CHECKS))
        if unknown:
            raise ValueError(f"only_where: no check named {', '.join(unknown)}; the checks are {', '.join(CHECKS)}")
        return self

    def looks_at(self, check: str | None) -> bool:
        """Whether a grasp with this verdict of the shared checks (Grasp.info["check"]) gets the looks."""
        if not self.enabled:
            return False
        return not self.only_where or any(CHECKS[name] in (check or "") for name in self.only_where)

    def heights(self) -> list[float]:
        return [self.height_m - k * self.spacing_m for k in range(self.looks)]


class ProposerConfig(Strict):
    """What every proposer shares: how many grasps it returns, and the looks during the approach."""

    budget_s: ClassVar[float] = 0.3  # compute slot per call in clock=budget mode, unless compute sets one
    charges_overrun: ClassVar[bool] = False  # binpick's own proposers have a known cost: their slot
    guarded: ClassVar[bool] = False  # each call under a time limit, its errors named as the proposer's (plugins)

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
        "predicts 0.85-0.97).",
    )
    quality_top: int = Field(
        50,
        ge=1,
        description="With rerank quality: only the proposer's best this many are scored and kept.",
    )
    quality_weights: str | None = Field(None, description="Grasp-quality weights of your own instead of the shipped.")
    fallback: list[str] = Field(
        default_factory=list,
        description="Proposers asked in turn, on the same image, when this one finds nothing to pick "
        "(perception.tiers' fallback, or the recovery ladder's rung of that name); each with its default options "
        "and budget.",
    )
    tiers: list[Literal["fallback", "tilted"]] = Field(
        ["fallback", "tilted"],
        description="What the look asks next, on the same image and in order, where this proposer's grasps give no "
        "plan: fallback = the fallback proposers in turn; tilted = grasps whose approach leans away from the "
        "vertical, for parts against walls and in corners (perception/tilted.py, the configured hand). One list "
        "ranked in tiers: a tier is asked, and its compute charged at its slot, only where those before it gave "
        "nothing. So a protocol without recovery (pile5) takes wall parts too. []: the proposer's alone (before "
        "issue 49; the recovery rungs of the same names ask them after the look instead).",
    )

    @model_validator(mode="after")
    def _known_fallbacks(self) -> ProposerConfig:
        for name in self.fallback:
            if name not in PROPOSERS or name == self.proposer:
                others = [n for n in PROPOSERS if n != self.proposer]
                raise ValueError(f"fallback '{name}' is not another proposer; choose from: {', '.join(others)}")
        return self

    def slot_s(self, proposer=None) -> float:
        """Compute slot charged per call in clock=budget mode (unless compute.perception_budget_s is set): the
        measured median where binpick/perception/latency.json has one, else the declared budget_s."""
        measured = measured_slot(self.proposer)
        return self.budget_s if measured is None else measured

    def rerank_slot_s(self) -> float:
        """The slot the re-ranking adds to every call it scores."""
        return RERANK_SLOT_S if self.rerank == "quality" else 0.0

    def fallbacks(self) -> list[ProposerConfig]:
        return [PROPOSERS[name].config() for name in self.fallback]

    def factory_options(self) -> dict:
        """Keyword arguments for the proposer's factory: its own fields."""
        common = set(ProposerConfig.model_fields) | {"proposer"}
        return {k: getattr(self, k) for k in type(self).model_fields if k not in common}


def perception_union(plugin: type):
    """The config's `perception` section: the registered proposer its `proposer` key names, else a plugin."""

    def which(value) -> str:
        get = value.get if isinstance(value, dict) else lambda k, d: getattr(value, k, d)
        name = get("proposer", "graspvdn")
        return name if name in PROPOSERS else PLUGIN

    choices = [Annotated[e.config, Tag(name)] for name, e in PROPOSERS.items()]
    return Annotated[Union[(*choices, Annotated[plugin, Tag(PLUGIN)])], Discriminator(which)]  # noqa: UP007


def tags() -> tuple[str, ...]:
    return (*PROPOSERS, PLUGIN)


def common_keys() -> set[str]:
    """The perception keys every proposer takes with the same default, and the key that picks the proposer."""

    def default(cls, key):
        return cls.model_fields[key].get_default(call_default_factory=True)

    classes = [e.config for e in PROPOSERS.values()]
    same = {k for k in ProposerConfig.model_fields if all(default(c, k) == default(classes[0], k) for c in classes)}
    return same | {"proposer"}

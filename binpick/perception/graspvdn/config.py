"""GraspVDN's options as the cell config holds them (`perception:` with `proposer: graspvdn`)."""

from __future__ import annotations

from typing import ClassVar, Literal

from pydantic import Field, model_validator

from binpick.perception.proposers import Modality, ProposerConfig, register_proposer


@register_proposer("graspvdn", factory="binpick.perception.graspvdn.proposer:make_graspvdn")
class GraspVDNConfig(ProposerConfig):
    budget_s: ClassVar[float] = 0.1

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

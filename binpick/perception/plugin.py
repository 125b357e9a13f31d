"""A policy of the user's own as the cell config holds it: `MODULE:FACTORY` or an entry-point name."""

from __future__ import annotations

from typing import Any, ClassVar

from pydantic import Field, model_validator

from binpick.perception.proposers import PROPOSERS, UNKNOWN_COST_S, ProposerConfig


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
    guarded: ClassVar[bool] = True  # each call under timeout_s, its errors named as the plugin's

    @model_validator(mode="after")
    def _known(self) -> PluginConfig:
        from binpick.perception.factory import known_plugin

        if not known_plugin(self.proposer):
            raise ValueError(
                f"unknown proposer '{self.proposer}'; choose one of: {', '.join(PROPOSERS)}, an installed "
                "plugin, or MODULE:FACTORY for your own"
            )
        return self

    def slot_s(self, proposer=None) -> float:
        return self.compute_s

    def factory_options(self) -> dict:
        return dict(self.options)

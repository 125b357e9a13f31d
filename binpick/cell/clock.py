"""The cell clock: physics time plus compute charged without stepping, billed to explicit phases.

Every step of physics is billed to the phase open at the time (`with clock.phase("motion"):`) and, during
an attempt, to that attempt's ledger. Outside an attempt (the first move to the observation pose) time
passes but is not billed: MPPH counts the time from each attempt's capture to its judgement.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Literal

from pydantic import Field

from binpick.core.base_config import Strict
from binpick.perception.slots import slot_source

LOG_EVERY_S = 0.1


class Clock:
    def __init__(self, world, clock_mode: str, on_tick=None, after_step=None):
        self.world = world
        self.mode = clock_mode  # "budget" or "measured", see config.ComputeConfig
        self.on_tick = on_tick  # called every LOG_EVERY_S of physics time
        self.unstepped_s = 0.0
        self.after_step = after_step  # called after every physics step (the reflex monitor)
        self.unused_s = 0.0  # clock=budget: slot time the measured compute did not need while the arm waited
        self.current: str | None = None
        self.ledger = None  # the PickEvent being billed
        self._next_tick = 0.0

    @property
    def dt(self) -> float:
        return self.world.dt

    @property
    def now_s(self) -> float:
        """Cell time: simulated physics time plus compute time charged without stepping physics."""
        return self.world.sim_time_s + self.unstepped_s

    @contextmanager
    def phase(self, name: str):
        previous, self.current = self.current, name
        try:
            yield
        finally:
            self.current = previous

    @contextmanager
    def attempt(self, ledger):
        self.ledger = ledger
        try:
            yield ledger
        finally:
            self.ledger = None

    def steps(self, seconds: float) -> int:
        return int(round(seconds / self.world.dt))

    def step(self, n: int = 1) -> None:
        for _ in range(n):
            self.world.step()
            if self.after_step is not None:
                self.after_step()
            if self.ledger is not None and self.current is not None:
                ph = self.ledger.phases_s
                ph[self.current] = ph.get(self.current, 0.0) + self.world.dt
            if self.world.sim_time_s >= self._next_tick:
                self._next_tick = self.world.sim_time_s + LOG_EVERY_S
                if self.on_tick is not None:
                    self.on_tick()

    def split(self, measured_s: float, budget_s: float) -> tuple[float, float]:
        """(seconds physics steps through, seconds beyond that) for compute that took `measured_s`.

        With clock=budget, physics steps through the budgeted slot, so neither the picks nor the cell time
        depend on how fast this machine is; with clock=measured, the measured compute is clock time during
        which the world is frozen.
        """
        stepped = budget_s if self.mode == "budget" else 0.0
        return stepped, measured_s - stepped

    def split_moving(self, measured_s: float, budget_s: float) -> tuple[float, float]:
        """As split, for compute while the arm keeps moving: physics steps through the measured time
        with clock=measured."""
        stepped = budget_s if self.mode == "budget" else measured_s
        return stepped, measured_s - stepped

    def charge_unstepped(self, extra_s: float, always: bool = False) -> None:
        """Compute beyond what physics stepped through. With clock=measured: clock time with the world
        frozen. With clock=budget: an overrun, recorded but not charged, since the same seed must give the
        same cell time on every machine; the report gives MPPH with the overruns charged beside it. `always`
        charges it with clock=budget too (a policy of unknown cost): physics, and so the picks, stay the same."""
        if extra_s <= 0:
            return
        if self.mode == "budget" and not always:
            self.ledger.overrun_s += extra_s
            return
        self.unstepped_s += extra_s
        ph = self.ledger.phases_s
        ph[self.current] = ph.get(self.current, 0.0) + extra_s


class ComputeConfig(Strict):
    """How measured compute (perception, planning) is charged to the cell clock."""

    clock: Literal["budget", "measured"] = Field(
        "budget",
        description="budget: charge the budgeted slot, so the same seed gives the same picks and cell time on "
        "every machine; compute that overruns it is reported (compute_overrun_s, mpph_with_overrun) and warned "
        "about. measured: charge the measured compute (MPPH then varies with the machine and its load).",
    )
    perception_budget_s: float | None = Field(
        None,
        ge=0,
        le=10.0,
        description="Slot charged per perception call in budget mode; unset takes the proposer's own "
        "(analytic 0.3 s: it measures ~0.2-0.26 s here; graspvdn 0.1 s).",
    )
    planning_budget_s: float = Field(
        0.1,
        ge=0,
        le=10.0,
        description="Slot charged per planned pick in budget mode. Over the 571 fresh-view picks of 20 episodes "
        "(400-419) planning measured a median of 9 ms, a 99th percentile of 79 ms, at most 135 ms (IK over failing "
        "grasps); the rare pick past it is reported as an overrun. It was 0.2 s while a quicker slot doubled the "
        "slips outside the friction cone, which parts put to sleep in the fingers caused (issue 49, docs/tuning.md).",
    )
    refine_budget_s: float = Field(
        0.1,
        ge=0,
        le=10.0,
        description="Slot charged per extra look for matching and re-solving IK, in budget mode; re-planning on "
        "a new target measures up to ~0.08 s here.",
    )


def charged_slot_s(compute: ComputeConfig, proposer_cfg, rerank_s: float, proposer=None) -> float:
    """The slot rule, once: compute.perception_budget_s where it is set, else the proposer's own slot (its
    config's, from the measured latency table) plus the re-ranking's."""
    if compute.perception_budget_s is not None:
        return compute.perception_budget_s
    return proposer_cfg.slot_s(proposer) + rerank_s


def perception_budget_s(cfg, proposer=None) -> float:
    """The slot charged per call of the configured proposer (cfg: the root config)."""
    return charged_slot_s(cfg.compute, cfg.perception, cfg.perception.rerank_slot_s(), proposer)


def compute_slot_source(cfg) -> str:
    """Where the perception slot comes from, for the report."""
    if cfg.compute.perception_budget_s is not None:
        return "compute.perception_budget_s, as configured"
    return slot_source(cfg.perception.proposer)

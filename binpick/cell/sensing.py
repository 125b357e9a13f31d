"""What the cell senses and how it picks a grasp from it, on the clock: the image as a proposer may know it, the
proposer's grasps (their measured compute billed in its slot), the plan among them, and the empty-tote check."""

from __future__ import annotations

import time
from contextlib import nullcontext

import numpy as np

from binpick.cell.clock import charged_slot_s
from binpick.description.hand import HandGeometry
from binpick.observe.events import Perceived
from binpick.perception import PerceptionRequest, pile, pipeline
from binpick.perception.factory import build_proposer
from binpick.perception.grasp import Proposal
from binpick.perception.tilted import TiltedConfig


def perception_request(wc, frame, max_grasps: int) -> PerceptionRequest:
    """What a proposer may know: the image, the tote's interior box and the hand."""
    lo, hi = wc.roi()
    gripper = wc.cfg.robot.gripper
    hand = HandGeometry.of(gripper)
    return PerceptionRequest(frame, lo, hi, gripper.max_width_m, max_grasps, hand, wc.source.shape)


def commissioned_heights(wc) -> np.ndarray:
    """The empty tote's heights through the cell's own camera, from the frames of its commissioning."""
    return pile.empty_reference([pile.heights(perception_request(wc, f, 1))[0] for f in wc.empty_frames])


def asked(configs, perception, compute) -> list[tuple[str, object, float]]:
    """(name, proposer, charged slot) for each proposer config: the look's tiers and the ladder's fallbacks. The
    cell re-ranks their candidates as its own, so the re-ranking's slot is theirs too."""
    extra = perception.rerank_slot_s()
    return [(c.proposer, build_proposer(c), charged_slot_s(compute, c, extra)) for c in configs]


def tier_proposers(perception, compute) -> list[tuple[str, object, float]]:
    """The proposers the look asks after the cell's own, in order (perception.tiers)."""
    configs = []
    for tier in perception.tiers:
        configs += perception.fallbacks() if tier == "fallback" else [TiltedConfig()]
    return asked(configs, perception, compute)


class Sensing:
    """`perception`, `checks` and `compute`: those config sections; `budget_s`: the slot of the cell's own
    proposer; `max_plan_grasps`: how many candidates one plan tries; `empty_reference`: the commissioned heights
    of the empty tote, or None to check against the floor alone (episode.empty_check)."""

    def __init__(self, wc, clock, executor, planner, observers, proposer, perception, checks, compute,
                 budget_s: float, max_plan_grasps: int, empty_reference=None):  # fmt: skip
        self.wc, self.clock, self.executor, self.planner, self.observers = wc, clock, executor, planner, observers
        self.proposer, self.perception, self.checks, self.compute = proposer, perception, checks, compute
        self.budget_s, self.max_plan_grasps, self.empty_reference = budget_s, max_plan_grasps, empty_reference
        self.name = perception.proposer  # the cell's own proposer, as the config names it
        self.tiers = tier_proposers(perception, compute)

    def request(self, frame, max_grasps: int) -> PerceptionRequest:
        return perception_request(self.wc, frame, max_grasps)

    def propose(self, frame, proposer=None) -> tuple[Proposal, float]:
        """Run the proposer on a frame; returns its ranked grasps and the measured compute (also billed)."""
        req = self.request(frame, self.perception.max_grasps)
        t0 = time.perf_counter()
        proposal = pipeline.propose(req, proposer or self.proposer, self.perception, self.checks)
        measured = time.perf_counter() - t0
        self.clock.ledger.perception_measured_s += measured
        return proposal, measured

    def perceive(self, frame, proposer=None, budget_s: float | None = None) -> Proposal:
        """Propose with the arm at rest, charging the compute to the clock."""
        proposal, measured = self.propose(frame, proposer)
        own = proposer is None or proposer is self.proposer
        overrun = own and self.perception.charges_overrun  # a policy of unknown cost: what it took counts
        self.executor.charge(measured, self.budget_s if budget_s is None else budget_s, overrun)
        return proposal

    def plan_pick(self, grasps, avoid_failures: bool = True):
        """The plan for the first reachable grasp among the proposal's, or None; and the reason where None."""
        t0 = time.perf_counter()
        tries = self.planner.candidates(grasps, avoid_failures)
        reason = "no_grasp" if not tries else "unreachable"
        result = self.planner.plan(tries[: self.max_plan_grasps])
        measured = time.perf_counter() - t0
        self.clock.ledger.planning_measured_s += measured
        self.executor.charge(measured, self.compute.planning_budget_s)
        return result, reason

    def next_tiers(self, frame):
        """The look's later tiers on the same frame (perception.tiers), each billed to the perception and planning
        phases: first_plan's answer."""
        return self.first_plan(frame, self.tiers, phases=True)

    def first_plan(self, frame, proposers, phases: bool):
        """Each (name, proposer, slot) in turn on the frame, each asked only where those before it gave no plan
        (the look's tiers, and the ladder's rungs that perceive): (proposal, plan, the proposer's name, grasps
        proposed, whether any had candidates that none reached), the last asked where none planned; None where
        none were asked. A proposer of None is the cell's own. `phases`: bill each to the perception and planning
        phases; without, the time stays in the phase around the call (a rung's recovery)."""
        found, proposed, unreachable = None, 0, False
        for name, proposer, slot in proposers:
            with self.clock.phase("perception") if phases else nullcontext():
                proposal = self.perceive(frame, proposer, slot)
            with self.clock.phase("planning") if phases else nullcontext():
                plan, reason = self.plan_pick(proposal.grasps)
            proposed += len(proposal.grasps)
            unreachable |= reason == "unreachable"
            found = (proposal, plan, name, proposed, unreachable)
            if plan is not None:
                break
        return found

    def notify_perceived(self, frame, proposal: Proposal, plan) -> None:
        grasp = plan.grasp if plan is not None else None
        self.observers.notify(Perceived(self.clock.now_s, frame, proposal.grasps, grasp, proposal.maps))

    def tote_empty(self, heights, floor: float) -> bool:
        """The stop rule's look (episode.empty_check): nothing above the cell's own frames of the empty tote, in
        patches a part makes; or, as before issue 38, nothing above the floor at all."""
        if self.empty_reference is None:
            return pile.empty(heights, floor)
        return pile.empty(heights, floor, self.empty_reference, pile.EMPTY_MIN_CELLS)

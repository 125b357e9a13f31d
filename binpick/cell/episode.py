"""The episode: build the work cell, loop pick attempts until a stop rule fires, and count the objects.

Stop rules: the episode ends when the source tote looks empty (nothing above its floor in the depth
image), when the cell clock passes `time_budget_s`, when the recovery ladder has nothing left to try, or
after failed picks in a row: `max_consecutive_failures` with recovery off, `stuck_after_failures` with it on.
Like every decision of the cell, these use only what it senses; the simulator's state judges the outcome.
"""

from __future__ import annotations

import time
from typing import Literal

import numpy as np
from pydantic import Field

from binpick.cell import cycle
from binpick.cell.clock import Clock, perception_budget_s
from binpick.cell.cycle_bounds import bound_cycle_s, ideal_and_bound_s, ideal_cycle_s
from binpick.cell.executor import Executor
from binpick.cell.motion import MotionLimits
from binpick.cell.picks_per_view import Views
from binpick.cell.planner import Planner
from binpick.cell.recovery import STUCK, Ladder
from binpick.cell.referee.drops import Drops
from binpick.cell.referee.forensics import cause
from binpick.cell.referee.truth import Referee
from binpick.cell.reflex import Monitor
from binpick.cell.reperceive import Looks
from binpick.cell.result import EpisodeResult, Progress
from binpick.cell.workcell import Workcell
from binpick.core.base_config import Strict
from binpick.core.errors import BinpickError
from binpick.core.geometry import Frame
from binpick.description.hand import FRANKA_HAND, HandGeometry
from binpick.observe.events import EpisodeStarted, Observers, Perceived, PickDone, StateTick
from binpick.observe.metrics import EpisodeMetrics, PickEvent
from binpick.perception import PerceptionRequest, pile, pipeline
from binpick.perception.grasp import Grasp, Proposal, as_proposal


def stop_rule(looks_empty: bool, streak: int, cell_time_s: float, cfg, interrupted: bool) -> str | None:
    """The rule that ends the episode before the next attempt, or None to go on (cfg: the root config)."""
    ep = cfg.episode
    if looks_empty:
        return "source_empty"
    if streak >= ep.max_consecutive_failures and not cfg.recovery.enabled:
        return "consecutive_failures"
    if streak >= ep.stuck_after_failures:
        return STUCK
    if cell_time_s >= ep.time_budget_s:
        return "time_budget"
    if interrupted:
        return "interrupted"
    return None


def perception_request(wc: Workcell, frame, max_grasps: int) -> PerceptionRequest:
    """What a proposer may know: the image, the tote's interior box and the hand."""
    lo, hi = wc.roi()
    gripper = wc.cfg.robot.gripper
    hand = HandGeometry.of(gripper)
    return PerceptionRequest(frame, lo, hi, gripper.max_width_m, max_grasps, hand, wc.source.shape)


def commissioned_heights(wc: Workcell) -> np.ndarray:
    """The empty tote's heights through the cell's own camera, from the frames of its commissioning."""
    return pile.empty_reference([pile.heights(perception_request(wc, f, 1))[0] for f in wc.empty_frames])


class Cell:
    OPEN_MARGIN_M = FRANKA_HAND.open_margin_m

    def __init__(self, cfg, proposer, observers=(), gui: bool = False):
        """`cfg`: the root config (config.py's Config, which composes every room's section)."""
        self.cfg = cfg
        self.proposer = proposer
        self.perception_budget_s = perception_budget_s(cfg, proposer)
        if cfg.perception.rerank == "quality":
            from binpick.perception.quality import scorer

            scorer(cfg.perception.quality_weights)  # missing or unreadable weights fail here, before the episode
        self.wc = Workcell(cfg, gui=gui, commission=cfg.episode.empty_check == "reference")
        self.reflex = Monitor(self.wc.robot, cfg.robot.reflex, self.wc.world.dt)
        self.clock = Clock(self.wc.world, cfg.compute.clock, on_tick=self._on_tick, after_step=self.reflex)
        self.referee = Referee(self.wc, self.clock, self.tally, cfg.episode.rest_timeout_s)
        self.forensics, self.judge = self.referee.forensics, self.referee.judge
        self.metrics = EpisodeMetrics(objects=self.referee.spawned())
        self.observers = Observers([self.metrics, *observers])  # the tally first: the stop rules read it
        self._check_looks()
        moves = MotionLimits.of(cfg.robot, cfg.motion)
        self.limits, self.fast, self.slow, self.carry = moves.full, moves.fast, moves.slow, moves.carry
        self._links = sorted(set(self.wc.robot.links.values()))
        self.executor = Executor(self.wc, self.clock)
        self.planner = Planner(self.wc, self.referee, moves)
        self.looks = Looks(self)
        self.ladder = Ladder(self)
        self.views = Views(cfg, self.clock, self.executor, self.planner)
        self.drops = Drops(self.wc, self.clock, self.forensics, self.referee)
        self.last_frame = None
        self._view = None  # the observation view that execute() took last, for look()
        self.started_wall = None  # (perf_counter, unix time, physics and render wall s) at the first attempt
        self.looks_empty = False  # the last top view showed nothing above the source tote's floor
        self.empty_reference = None  # the empty tote's heights through this camera (episode.empty_check)
        if cfg.episode.empty_check == "reference":
            self.empty_reference = commissioned_heights(self.wc)
        if len(self.observers.all) > 1:
            self.observers.notify(EpisodeStarted(self.clock.now_s, self.referee.describe()))
            self._tick()

    def _check_looks(self) -> None:
        rp, m = self.cfg.perception.reperceive, self.cfg.motion
        lowest = min(rp.heights())
        floor = m.pregrasp_m + self.wc.camera_height_above_tcp()
        if rp.enabled and lowest < floor - 1e-9:
            raise BinpickError(
                f"the last extra look would be {lowest:.3f} m above the grasp, below the camera at the pre-grasp "
                f"({floor:.3f} m); use fewer looks, a smaller spacing or a greater perception.reperceive.height_m"
            )

    def _on_tick(self) -> None:
        if self.observers.wants_ticks:
            self._tick()

    def _tick(self) -> None:
        links, objects = self.referee.poses(self._links)
        self.observers.notify(StateTick(self.clock.now_s, links, objects))

    # ---- perception and planning, on the clock ----------------------------------------------------
    def request(self, frame, max_grasps: int) -> PerceptionRequest:
        return perception_request(self.wc, frame, max_grasps)

    def propose(self, frame, proposer=None) -> tuple[Proposal, float]:
        """Run the proposer on a frame; returns its ranked grasps and the measured compute (also billed)."""
        req = self.request(frame, self.cfg.perception.max_grasps)
        t0 = time.perf_counter()
        proposal = pipeline.propose(req, proposer or self.proposer, self.cfg.perception, self.cfg.checks)
        measured = time.perf_counter() - t0
        self.clock.ledger.perception_measured_s += measured
        return proposal, measured

    def perceive(self, frame, proposer=None, budget_s: float | None = None) -> Proposal:
        """Propose with the arm at rest, charging the compute to the clock."""
        proposal, measured = self.propose(frame, proposer)
        own = proposer is None or proposer is self.proposer
        overrun = own and self.cfg.perception.charges_overrun  # a policy of unknown cost: what it took counts
        self.executor.charge(measured, self.perception_budget_s if budget_s is None else budget_s, overrun)
        return proposal

    def tote_empty(self, heights, floor: float) -> bool:
        """The stop rule's look (episode.empty_check): nothing above the cell's own frames of the empty tote, in
        patches a part makes; or, as before issue 38, nothing above the floor at all."""
        if self.empty_reference is None:
            return pile.empty(heights, floor)
        return pile.empty(heights, floor, self.empty_reference, pile.EMPTY_MIN_CELLS)

    def notify_perceived(self, frame, proposal: Proposal, plan) -> None:
        grasp = plan.grasp if plan is not None else None
        self.observers.notify(Perceived(self.clock.now_s, frame, proposal.grasps, grasp, proposal.maps))

    def plan_pick(self, grasps, avoid_failures: bool = True):
        t0 = time.perf_counter()
        tries = self.planner.candidates(grasps, avoid_failures)
        reason = "no_grasp" if not tries else "unreachable"
        result = self.planner.plan(tries[: self.cfg.motion.max_plan_grasps])
        measured = time.perf_counter() - t0
        self.clock.ledger.planning_measured_s += measured
        self.executor.charge(measured, self.cfg.compute.planning_budget_s)
        return result, reason

    # ---- the cycle ---------------------------------------------------------------------------------
    def reflex_phase(self, phase: str) -> None:
        """Set the collision thresholds of a phase ("free" or "contact"), with the arm at rest (reflex.py)."""
        self.reflex.switch(phase, self.executor, self.cfg.robot.reflex.switch_s)

    def attempt(self) -> PickEvent:
        return cycle.attempt(self)

    def finish(self, ev: PickEvent, released: bool = False) -> PickEvent:
        """End an attempt. Its outcome is known now, or, `released` over the destination, from the referee
        (once the part rests); either way it is tallied after any earlier pick still settling. The cell learns
        only what it felt: a grasp whose part was not in the fingers when they opened over the destination
        failed there (the judge's verdict is for the report)."""
        ev.end_s = self.clock.now_s
        if ev.executed:
            ev.forensics = self.forensics.end()
        if ev.executed and not ev.felt_at_release:
            self.planner.remember_failure(ev.grasp["position_m"])
        if released:
            self.referee.released(ev)
        else:
            self.judge.done(ev)
        return ev

    def next_index(self) -> int:
        return len(self.metrics.events) + self.judge.waiting()

    def tally(self, ev: PickEvent) -> PickEvent:
        """A judged pick: recorded and counted (a released part's once it rests: see judge.py). A failed grasp
        gets its cause from the judge's notes, for the report and the recording."""
        f = self.forensics
        ev.cause = cause(ev.reason, ev.forensics, f.cone_deg, f.force_n) if ev.executed else None
        self.observers.notify(PickDone(self.clock.now_s, ev))
        return ev

    def ideal_cycle_s(self) -> float:
        return ideal_cycle_s(self)

    def bound_cycle_s(self) -> float:
        return bound_cycle_s(self)

    def ideal_and_bound_s(self) -> tuple[float, float]:
        return ideal_and_bound_s(self)

    # ---- the episode -----------------------------------------------------------------------------
    def _warm_up(self) -> None:
        """One untimed proposal before the clock starts, as a real cell loads its model before the shift:
        first calls pay for lazy initialisation that no later pick pays."""
        request = self.request(self.wc.render(), 1)
        grasps = as_proposal(self.proposer(request), request.max_width_m, request.max_grasps).grasps
        pc = self.cfg.perception
        if pc.rerank == "quality":
            from binpick.perception.quality import scorer

            scorer(pc.quality_weights)(request.frame, grasps)
        self.ladder.warm_up(request)

    def run(self, should_stop=None) -> str:
        """Loop attempts until a stop rule fires; returns the rule that ended the episode."""
        with self.clock.phase("motion"):
            self.executor.move(self.wc.q_observe, self.fast)
        self._warm_up()
        self.started_wall = (time.perf_counter(), time.time(), self.wc.world.physics_wall_s, self.wc.render_wall_s)
        streak = 0
        while True:
            self.judge.ready()
            interrupted = should_stop is not None and should_stop()
            spent_s = self.metrics.cell_time_s + self.judge.pending_s
            rule = stop_rule(self.looks_empty, streak, spent_s, self.cfg, interrupted)
            if rule is not None:
                return rule
            ev = self.attempt()
            if self.looks_empty:
                continue
            if ev.executed:
                self.ladder.picked_after_push(ev)
            else:
                self.views.forget()
                found = self.ladder.recover(self.last_frame, ev.reason)
                if found == STUCK:
                    return ev.reason if not self.ladder.rungs else "stuck"
                if found is None:
                    continue  # the pile was disturbed: look again
                plan, rung = found
                ev = cycle.attempt_from(self, plan, rung)
                self.judge.when_judged(ev, rung)
            # What the cell knows of the pick: the fingers held the part until they opened over the destination.
            streak = 0 if ev.felt_at_release else streak + 1
            if ev.felt_at_release:
                self.ladder.felt_a_pick()

    def wrap_up(self) -> None:
        """The episode is over: judge the picks whose parts were still settling. When the simulator itself
        failed, they are judged where they lie."""
        try:
            self.judge.settle()
        except Exception:  # noqa: BLE001  (the crash is reported by the caller)
            self.judge.ready(force=True)

    # ---- the public API: what code outside cell/ may use -------------------------------------------
    @property
    def workcell(self) -> Workcell:
        """The physical cell (world, robot, totes, camera): for the learning tools that stage scenes in it."""
        return self.wc

    def look(self) -> Frame:
        """The wrist camera's image from the observation pose: the one the last `execute` took on its way back,
        or, before any, a new one (the arm moves there first, on the clock)."""
        if self._view is None:
            with self.clock.phase("motion"):
                self.executor.move(self.wc.q_observe, self.fast)
            self._view = self.executor.capture()
        return self._view

    def execute(self, grasp: Grasp) -> PickEvent:
        """One pick of a grasp chosen outside the cell (an agent's), planned as given (earlier failures are not
        avoided: that is the agent's call) and carried out; then the look for the next pick, and the judgement
        once the part rests. Returns the pick's event."""
        clock = self.clock
        t0 = clock.now_s
        ev = PickEvent(self.next_index(), "failure", "no_grasp", t0, t0)
        with clock.attempt(ev):
            ev.pile = len(self.referee.in_source())
            with clock.phase("planning"):
                chosen, reason = self.plan_pick([grasp], avoid_failures=False)
            if chosen is None:
                ev.reason = reason
                self.finish(ev)
            else:
                cycle.execute(self, ev, chosen)
            with clock.phase("perception"):
                self._view = self.executor.capture()  # the next look, from the observation pose
            ev.end_s = clock.now_s
        self.judge.settle()  # the outcome is the judgement: the released part comes to rest first
        return ev

    def progress(self) -> Progress:
        m = self.metrics
        remaining = len(self.referee.in_source())
        return Progress(len(m.events), m.successes, self.referee.spawned(), remaining, m.cell_time_s, tuple(m.events))

    def result(self, watched=None) -> EpisodeResult:
        """The episode's result, once it is over: the parts still settling are judged first. `watched`: the
        observer whose wall time is the recording's."""
        self.wrap_up()
        ideal, bound = self.ideal_and_bound_s()
        return EpisodeResult(
            metrics=self.metrics,
            where=self.referee.accounting(),
            objects_left=sorted(o.name for o in self.referee.in_source()),
            left_where=self.referee.where_left(),
            drops=self.drops.report(),
            ideal_s=ideal,
            bound_s=bound,
            reflex_switches=self.reflex.switches,
            reflex_unsettled=self.reflex.unsettled,
            unused_s=self.clock.unused_s,
            camera_error=self.wc.camera_error,
            proposer=self.proposer,
            started_wall=self.started_wall,
            physics_wall_s=self.wc.world.physics_wall_s,
            render_wall_s=self.wc.render_wall_s,
            watched_s=self.observers.spent_s(watched) if watched is not None else 0.0,
        )

    def close(self) -> None:
        self.wc.close()


class EpisodeConfig(Strict):
    max_attempts_per_spot: int = Field(
        3, ge=1, description="Failed grasps within avoid_radius_m of a spot before the spot is left alone."
    )
    max_consecutive_failures: int = Field(
        5,
        ge=1,
        description="Failed picks in a row that end the episode when recovery is off (with recovery on, "
        "failed spots are remembered and the ladder decides when the cell is stuck).",
    )
    stuck_after_failures: int = Field(
        25,
        ge=1,
        le=1000,
        description="With recovery on: failed picks in a row (no part felt at the release) after which the cell is "
        "stuck and calls its operator, as the ladder's passes do; else a hand that holds nothing fails on to the "
        "time budget. Far above any run of a working cell: the longest in the 61 episodes logged on tuning and "
        "bench seeds during issue 45 was 16.",
    )
    time_budget_s: float = Field(3600.0, gt=0, description="Simulated cell time at which the episode stops.")
    rest_timeout_s: float = Field(1.5, gt=0, le=60.0, description="Longest wait for a released object to come to rest.")
    avoid_radius_m: float = Field(
        0.025,
        ge=0,
        le=0.2,
        description="Skip proposals this close to a failed grasp while the depth image there is unchanged (at most 20 "
        "cm).",
    )
    empty_check: Literal["reference", "floor"] = Field(
        "reference",
        description="How the cell tells the source tote is empty: reference = nothing stands above its own frames of "
        "the empty tote, taken before the pile is tipped in (issue 38); floor = nothing above the floor and the "
        "tote's designed surface (before issue 38: the sensor's flying pixels and the calibration error at the "
        "corner inserts read as parts).",
    )

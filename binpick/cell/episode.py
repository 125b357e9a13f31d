"""The episode: build the work cell, loop pick attempts until a stop rule fires, and count the objects.

Stop rules: the episode ends when the source tote looks empty (nothing above its floor in the depth
image), when the cell clock passes `time_budget_s`, when the recovery ladder has nothing left to try, or
after failed picks in a row: `max_consecutive_failures` with recovery off, `stuck_after_failures` with it on.
Like every decision of the cell, these use only what it senses; the simulator's state judges the outcome.
"""

from __future__ import annotations

import time
from typing import Literal

from pydantic import Field

from binpick.cell.clock import Clock, perception_budget_s
from binpick.cell.cycle import Cycle
from binpick.cell.cycle_bounds import Bounds, Nominal, ideal_and_bound_s
from binpick.cell.executor import Executor
from binpick.cell.motion import MotionLimits
from binpick.cell.picks_per_view import Views
from binpick.cell.planner import Planner
from binpick.cell.ports import Ports
from binpick.cell.recovery import STUCK, Ladder
from binpick.cell.referee.drops import Drops
from binpick.cell.referee.forensics import cause
from binpick.cell.referee.truth import Referee
from binpick.cell.reflex import Monitor
from binpick.cell.reperceive import Looks
from binpick.cell.result import EpisodeResult, Progress
from binpick.cell.sensing import Sensing, commissioned_heights
from binpick.cell.workcell import Workcell
from binpick.core.base_config import Strict
from binpick.core.errors import BinpickError
from binpick.core.geometry import Frame
from binpick.description.hand import HandGeometry
from binpick.observe.events import EpisodeStarted, Observers, PickDone, StateTick
from binpick.observe.metrics import EpisodeMetrics, PickEvent
from binpick.perception.grasp import Grasp, as_proposal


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


def nominal(cfg, perception_s: float) -> Nominal:
    """The cycle bounds' nominal costs, from the sections that set them."""
    g = cfg.robot.gripper
    return Nominal(g.speed_mps, g.settle_s, cfg.camera.frame_latency_s, perception_s, cfg.compute.planning_budget_s,
                   cfg.compute.refine_budget_s, cfg.robot.reflex.switch_s, cfg.motion.release_lead_s,
                   cfg.motion.picks_per_view, cfg.perception.reperceive)  # fmt: skip


class Cell:
    def __init__(self, cfg, proposer, observers=(), gui: bool = False):
        """`cfg`: the root config (config.py's Config): the Cell hands each room its own sections."""
        self.cfg = cfg
        self.proposer = proposer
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
        self.moves = MotionLimits.of(cfg.robot, cfg.motion)
        self._links = sorted(set(self.wc.robot.links.values()))
        self.executor = Executor(self.wc, self.clock)
        self.planner = Planner(self.wc, self.referee, self.moves)
        empty = commissioned_heights(self.wc) if cfg.episode.empty_check == "reference" else None
        self.sense = Sensing(self.wc, self.clock, self.executor, self.planner, self.observers, proposer,
                             cfg.perception, cfg.checks, cfg.compute, perception_budget_s(cfg, proposer),
                             cfg.motion.max_plan_grasps, empty)  # fmt: skip
        self.ports = Ports(self.wc, HandGeometry.of(cfg.robot.gripper), self.clock, self.executor, self.moves,
                           self.planner, self.sense, self.referee, self.reflex, self.observers)  # fmt: skip
        m = cfg.motion
        gentle = m.contact_speed_mps if m.gentle_contact else None
        self.looks = Looks(self.ports, cfg.perception.reperceive, m.descent_speed_mps, cfg.compute.refine_budget_s,
                           gentle, m.contact_from == "surface")  # fmt: skip
        self.ladder = Ladder(self.ports, cfg.recovery, cfg.perception, cfg.compute, cfg.robot.reflex.recovery_s)
        self.views = Views(cfg.motion, cfg.compute.planning_budget_s, self.clock, self.executor, self.planner)
        self.cycle = Cycle(self.ports, self.views, self.looks, cfg.hold, cfg.motion.release_lead_s,
                           cfg.robot.reflex.recovery_s, self.finish, self.next_index)  # fmt: skip
        self.bounds = Bounds(self.ports, self.looks, nominal(cfg, self.sense.budget_s))
        self.drops = Drops(self.wc, self.clock, self.forensics, self.referee)
        self._view = None  # the observation view that execute() took last, for look()
        self.started_wall = None  # (perf_counter, unix time, physics and render wall s) at the first attempt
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

    # ---- the tally -------------------------------------------------------------------------------
    def attempt(self) -> PickEvent:
        return self.cycle.attempt()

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

    # ---- the episode -----------------------------------------------------------------------------
    def _warm_up(self) -> None:
        """One untimed proposal before the clock starts, as a real cell loads its model before the shift:
        first calls pay for lazy initialisation that no later pick pays."""
        request = self.sense.request(self.wc.render(), 1)
        grasps = as_proposal(self.proposer(request), request.max_width_m, request.max_grasps).grasps
        pc = self.cfg.perception
        if pc.rerank == "quality":
            from binpick.perception.quality import scorer

            scorer(pc.quality_weights)(request.frame, grasps)
        self.ladder.warm_up(request)

    def run(self, should_stop=None) -> str:
        """Loop attempts until a stop rule fires; returns the rule that ended the episode."""
        with self.clock.phase("motion"):
            self.executor.move(self.wc.q_observe, self.moves.fast)
        self._warm_up()
        self.started_wall = (time.perf_counter(), time.time(), self.wc.world.physics_wall_s, self.wc.render_wall_s)
        streak = 0
        while True:
            self.judge.ready()
            interrupted = should_stop is not None and should_stop()
            spent_s = self.metrics.cell_time_s + self.judge.pending_s
            rule = stop_rule(self.cycle.looks_empty, streak, spent_s, self.cfg, interrupted)
            if rule is not None:
                return rule
            ev = self.attempt()
            if self.cycle.looks_empty:
                continue
            if ev.executed:
                self.ladder.picked_after_push(ev)
            else:
                self.views.forget()
                found = self.ladder.recover(self.cycle.last_frame, ev.reason)
                if found == STUCK:
                    return ev.reason if not self.ladder.rungs else "stuck"
                if found is None:
                    continue  # the pile was disturbed: look again
                plan, rung = found
                ev = self.cycle.attempt_from(plan, rung)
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
                self.executor.move(self.wc.q_observe, self.moves.fast)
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
                chosen, reason = self.sense.plan_pick([grasp], avoid_failures=False)
            if chosen is None:
                ev.reason = reason
                self.finish(ev)
            else:
                self.cycle.execute(ev, chosen)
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
        ideal, bound = ideal_and_bound_s(self.bounds)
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

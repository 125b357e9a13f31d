"""The ladder: which rungs run, in what order, how many passes before the cell is stuck, and what the rungs share
(the passes' pushes and drags, planning from a frame, a stroke under the reflex's contact threshold, records on
the clock). Its config is the recovery section."""

from __future__ import annotations

from contextlib import contextmanager
from typing import Literal

import numpy as np
from pydantic import Field

from binpick.cell.legs import timed
from binpick.cell.recovery import closer_look, disturb, drag, fallback, tilted  # noqa: F401  (registers them)
from binpick.cell.recovery.rung import GUARD_RAD, LOOK_AGAIN, RUNGS, STUCK
from binpick.cell.reflex import Reflex
from binpick.cell.sensing import asked
from binpick.core.base_config import Strict
from binpick.observe.events import RecoveryDone
from binpick.observe.metrics import Recovery


class Ladder:
    def __init__(self, ports, cfg: RecoveryConfig, perception, compute, recovery_s: float):
        """`cfg`: the recovery section; `perception` and `compute`: those sections, for the fallback proposers
        and their slots; `recovery_s`: what clearing a reflex's error costs (robot.reflex)."""
        self.p, self.cfg, self.recovery_s = ports, cfg, recovery_s
        rungs = cfg.rungs if cfg.enabled else []
        self.rungs = rungs
        self.by_kind = {kind: RUNGS[kind](self) for kind in rungs}
        self.fallbacks = asked(perception.fallbacks() if "fallback" in rungs else [], perception, compute)
        self.recorded = 0  # recovery actions so far: the next one's index
        self.passes = 0  # passes since the last delivered pick
        self.pushed: list[np.ndarray] = []  # where those passes pushed: the next push goes elsewhere
        self.dragged: list[np.ndarray] = []  # and where they dragged
        self.awaiting = None  # a push that moved the pile, until the next executed pick
        self.leg = ""  # the leg of a push or drag under way (way down, drag, push, way up): a reflex's record names it

    def picked_after_push(self, ev) -> None:
        """The first executed pick after a push that moved the pile is the push's pick."""
        if self.awaiting is not None:
            self.p.referee.judge.when_judged(ev, self.awaiting)
            self.awaiting = None

    def felt_a_pick(self) -> None:
        """The fingers held a part to the destination: the ladder starts again from its first rung."""
        self.passes, self.pushed, self.dragged = 0, [], []

    def warm_up(self, request) -> None:
        for _, proposer, _ in self.fallbacks:
            proposer(request)
        for rung in self.by_kind.values():
            rung.warm_up(request)

    def recover(self, frame, reason: str):
        """One pass: (plan, record) when a rung found a grasp, None when the pile was disturbed (look
        again), or STUCK."""
        if not self.rungs:
            return STUCK
        self.passes += 1
        if self.passes > self.cfg.max_passes:
            return STUCK
        for kind in self.rungs:
            found = self.by_kind[kind](frame, reason)
            if found == LOOK_AGAIN:
                return None
            if found is not None:
                return found
        # A push that moved nothing visible may still have loosened the pile: the next pass pushes elsewhere.
        moved_something = self.pushed or self.dragged
        return None if moved_something and self.passes < self.cfg.max_passes else STUCK

    # ---- what the rungs share -------------------------------------------------------------------
    def plan_from(self, frame, proposers):
        """Each (name, proposer, slot) in turn on the frame, until one gives a plan (Sensing.first_plan, in the
        rung's recovery time); the plan or None. The last proposal is shown to the observers."""
        sense = self.p.sense
        proposal, plan, *_ = sense.first_plan(frame, proposers, phases=False)
        sense.notify_perceived(frame, proposal, plan)
        return plan

    def ik(self, R, p, seed):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        return self.p.wc.ik(T, seed)

    def tcp_moved(self, R, by) -> np.ndarray | None:
        """The joint target that moves the TCP by `by` (world) from where it is now, at rotation R."""
        q = self.p.wc.robot.q()
        return self.ik(R, self.p.wc.fk(q)[:3, 3] + by, q)

    def guarded_down(self, q_near: np.ndarray | None, q_down: np.ndarray) -> bool:
        """Down at the slow limits to q_near (CONTACT_LEG_M above the expected contact), then on to q_down at the
        contact speed, both guarded (the joints' lag, and the push guard's force); True where it met something."""
        p, guard_n = self.p, self.cfg.push_guard_n
        if self.cfg.contact_speed_mps is None:  # at the slow limits all the way (the default: see its field)
            return p.executor.guarded(q_down, p.moves.slow, GUARD_RAD, guard_n)
        if q_near is not None and p.executor.guarded(q_near, p.moves.slow, GUARD_RAD, guard_n):
            return True
        q, fk = p.wc.robot.q(), p.wc.fk
        travel_m = float(np.linalg.norm(fk(q_down)[:3, 3] - fk(q)[:3, 3]))
        limits = timed(p.moves.slow, q, q_down, travel_m / self.cfg.contact_speed_mps)
        return p.executor.guarded(q_down, limits, GUARD_RAD, guard_n)

    def in_contact(self, rec, q_back: np.ndarray, strokes) -> None:
        """A push or drag from rest above the pile, under the collision reflex's contact threshold, back to free
        space at rest where `strokes` ends. Where the reflex stops the arm, it holds while the error is cleared,
        then backs away to q_back."""
        p = self.p
        ex, reflex = p.executor, p.reflex
        reflex.start()
        reflex.stage = rec.kind
        try:
            p.reflex_phase("contact")
            strokes()
            p.reflex_phase("free")
        except Reflex as stop:
            reflex.disarm()
            rec.reflex_n = round(stop.force_n, 1)
            rec.detail += f" (the collision reflex stopped it at {stop.force_n:.0f} N on the {self.leg})"
            ex.q_target = p.wc.robot.q()
            ex.hold(self.recovery_s)
            p.reflex_phase("free")
            ex.move(q_back, p.moves.slow)
        finally:
            reflex.stop()

    def closed_above(self, q_above: np.ndarray) -> None:
        """To q_above at the fast limits with the fingers closing on the way, as a cell overlaps its gripper with
        the arm (the hand's 0.1 m/s takes 0.8 s from open); closed before anything touches the pile."""
        p = self.p
        p.executor.preopen(0.0)
        p.executor.move(q_above, p.moves.fast)
        p.executor.grip(0.0)

    def open_back(self) -> None:
        """Back to the observation pose at the fast limits with the fingers opening on the way; open before the
        camera looks."""
        p = self.p
        p.executor.preopen(p.hand.max_width_m)
        p.executor.move(p.wc.q_observe, p.moves.fast)
        p.executor.grip(p.hand.max_width_m)

    def at_tcp_height(self, q: np.ndarray, above_m: float = 0.0) -> np.ndarray | None:
        """The joint target reaching q's TCP pose, moved to `above_m` over the TCP's height now."""
        wc = self.p.wc
        T = wc.fk(q)
        T[2, 3] = wc.fk(wc.robot.q())[2, 3] + above_m
        return wc.ik(T, wc.robot.q())

    @contextmanager
    def record(self, kind: str, reason: str, detail: str):
        """A recovery action on the clock, billed to the recovery phase and told to the observers."""
        clock = self.p.clock
        rec = Recovery(self.recorded, kind, reason, clock.now_s, clock.now_s, detail=detail)
        self.recorded += 1
        try:
            with clock.attempt(rec), clock.phase("recovery"):
                yield rec
        finally:
            rec.end_s = clock.now_s
            self.p.observers.notify(RecoveryDone(rec.end_s, rec))


class RecoveryConfig(Strict):
    """What the cell does when a look finds nothing it can pick, as real cells do, rung by rung."""

    enabled: bool = Field(True, description="Recover instead of ending the episode at the first empty look.")
    rungs: list[Literal["fallback", "tilted", "drag", "closer_look", "disturb"]] = Field(
        ["drag", "disturb"],
        description="In order: fallback = the fallback proposers on the same image; tilted = grasps leaning "
        "away from the vertical on the same image, for parts against walls and in corners; drag = press the closed "
        "fingertips on a part at a wall or in a corner and slide it toward the centre, then look again; "
        "closer_look = look again from closer over each quarter of the tote; disturb = push the highest point of "
        "the pile with the closed fingers, then look again. The look itself asks the fallbacks and the tilted "
        "proposer first (perception.tiers, since issue 49): their rungs would ask them again on the same image and "
        "find the same nothing, so the default ladder is the rungs that move the pile; before issue 49 it was "
        "[fallback, tilted, drag, disturb], with perception.tiers=[].",
    )
    close_height_m: float = Field(
        0.35, gt=0.15, le=1.0, description="Camera height above the tote floor, closer looks."
    )
    tilted_budget_s: float = Field(0.5, ge=0, le=10.0, description="Compute slot of the tilted proposer.")
    drag_m: float = Field(0.08, gt=0, le=0.3, description="How far a drag slides a part off its wall.")
    push_m: float = Field(0.08, gt=0, le=0.3, description="How far a disturbing push moves the fingers.")
    push_guard_n: float | None = Field(
        50.0,
        gt=0,
        le=200,
        description="A drag or push stops where the external force the arm estimates passes this on any axis: half "
        "the reflex's 100 N contact threshold, so the push stops before the reflex does (as the descent's guard "
        "stops at half of 20 N). null: only the joints' lag stops it (before issue 45: pushes met the reflex at "
        "200-500 N).",
    )
    contact_speed_mps: float | None = Field(
        0.1,
        gt=0,
        le=0.5,
        description="The drag's and the push's guarded descent ends in a leg at this TCP speed from 3 cm above where "
        "the image puts the contact (the pick's own contact speed is 0.05), each joint timed by its own travel "
        "(legs.timed). null: the slow limits all the way, which meet the part at 0.25-0.3 m/s, and the stop at the "
        "contact trips the reflex at 100-400 N (docs/tuning.md has the measurements).",
    )
    drag_press_n: float | None = Field(
        None,
        gt=0,
        lt=100,
        description="The drag slides the part at the height where the fingertips met it, pressing down with this "
        "force, regulated from the sensed external force as a force-controlled stroke is (libfranka's "
        "force_control example). null: the drag's reference runs 3 mm below the contact under position control, "
        "which presses a rigid part with all or nothing (a pad's 0.1 mm is 65 N). At 20 with contact_speed_mps=0.05 "
        "on 400-409, drag reflexes fell from 63 to 17 of about 85, but the drags moved no more parts (57 against 70) "
        "and took longer: MPPH 462 against 485, clearance 0.963 against 0.960 (records/issue49/). So it stays off.",
    )
    max_passes: int = Field(
        4,
        ge=1,
        le=20,
        description="Ladder passes in a row without a delivered pick before the cell is stuck. 4 since issue 49: "
        "passes 5-8 gave 1 pick in 20 episodes on 400-419 (docs/tuning.md).",
    )
    moved_m: float = Field(
        0.005, gt=0, le=0.05, description="Height change of a 3 mm cell that counts as movement (at most 5 cm)."
    )
    moved_area_m2: float = Field(
        4e-4,
        gt=0,
        le=0.05,
        description="Area that must change height for a push to count as having moved the pile (at most 0.05 m^2, "
        "a quarter of the tote's floor).",
    )

"""One pick: capture, propose, plan, approach (with its looks), close, lift, transfer, release, and the
judgement of where the object came to rest. A pick succeeds only when the object rests in the
destination tote.
"""

from __future__ import annotations

from binpick.cell import rim, slip
from binpick.cell.legs import lift_legs
from binpick.cell.reflex import Reflex
from binpick.cell.workcell import HELD_MIN_WIDTH_M
from binpick.observe.metrics import PickEvent
from binpick.perception import pile
from binpick.perception.grasp import Proposal
from binpick.perception.refine import change
from binpick.planning.motion import plan


def holding(width_m: float) -> bool:
    """What the hand senses: fingers that closed to a stop short of touching each other hold something."""
    return width_m >= HELD_MIN_WIDTH_M


class Cycle:
    """The pick cycle over the cell's ports (ports.py). `hold`: the hold section (slip.py); the release's lead
    (motion.release_lead_s) and the reflex's recovery time; `finish` ends an attempt and `next_index` numbers
    the next (the episode's tally)."""

    def __init__(self, ports, views, looks, hold, release_lead_s: float, recovery_s: float, finish, next_index):
        self.p, self.views, self.looks, self.hold = ports, views, looks, hold
        self.release_lead_s, self.recovery_s = release_lead_s, recovery_s
        self.finish, self.next_index = finish, next_index
        self.last_frame = None  # the last top view: the ladder's rungs work from it
        self.looks_empty = False  # the last top view showed nothing above the source tote's floor

    def attempt(self) -> PickEvent:
        """One attempt of the pick cycle, recorded in the returned event."""
        p = self.p
        wc, ex, clock = p.wc, p.executor, p.clock
        t0 = clock.now_s
        ev = PickEvent(self.next_index(), "failure", "no_grasp", t0, t0)
        with clock.attempt(ev):
            p.referee.count_pile(ev)
            reused = self.views.take()
            if reused is not None:
                there, frame = self.views.check(reused)
                p.sense.notify_perceived(frame, Proposal([reused.grasp]), reused if there else None)
                if there:
                    ev.reused_view, ev.proposed_by = True, p.sense.name
                    return self.execute(ev, reused)
                with clock.phase("motion"):  # the target moved: look from the observation pose after all
                    ex.move(wc.q_observe, p.moves.fast)
            with clock.phase("perception"):
                frame = ex.capture()
                heights, lo = pile.heights(p.sense.request(frame, 1))
                self.looks_empty = p.sense.tote_empty(heights, float(lo[2]))
                p.planner.look(heights, lo)
                proposal = p.sense.perceive(frame)
            self.last_frame = frame
            self.views.seen(proposal.grasps)
            ev.candidates = len(proposal.grasps)
            with clock.phase("planning"):
                chosen, reason = p.sense.plan_pick(proposal.grasps)
            ev.proposed_by = p.sense.name if chosen is not None else None
            if chosen is None and not self.looks_empty:
                proposal, chosen, reason, ev.candidates = self.next_tiers(frame, proposal, reason, ev)
            p.sense.notify_perceived(frame, proposal, chosen)
            if chosen is None:
                ev.reason = reason
                return self.finish(ev)
            return self.execute(ev, chosen)

    def next_tiers(self, frame, proposal, reason, ev):
        """The look's later tiers where the cell's own grasps gave no plan; the proposal to show (the tier's that
        planned, else the cell's own), the plan or None, the reason and the grasps proposed in all."""
        found = self.p.sense.next_tiers(frame)
        if found is None:
            return proposal, None, reason, ev.candidates
        tier_proposal, plan, name, proposed, unreachable = found
        if plan is None:
            return proposal, None, "unreachable" if unreachable else reason, ev.candidates + proposed
        ev.proposed_by = name
        return tier_proposal, plan, reason, ev.candidates + proposed

    def attempt_from(self, chosen, recovery) -> PickEvent:
        """A pick whose grasp a recovery rung found: perceiving and planning were that rung's time."""
        p = self.p
        clock = p.clock
        t0 = clock.now_s
        ev = PickEvent(self.next_index(), "failure", "no_grasp", t0, t0, from_recovery=recovery.kind)
        p.referee.count_pile(ev)
        self.views.forget()  # the rung moved the pile or looked from elsewhere
        with clock.attempt(ev):
            return self.execute(ev, chosen)

    def execute(self, ev: PickEvent, chosen) -> PickEvent:
        """A chosen grasp carried out, watched by the collision reflex from the approach to the release."""
        p = self.p
        p.reflex.start()
        try:
            return self._carry_out(ev, chosen)
        except Reflex as stop:
            return self._after_reflex(ev, chosen, stop)
        finally:
            ev.peak_force_n, ev.pressed_n = round(p.reflex.peak_n, 1), round(p.reflex.pressed_n, 1)
            ev.pressed_by_stage_n = {stage: round(n, 1) for stage, n in p.reflex.pressed_by_stage.items()}
            p.reflex.stop()

    def _after_reflex(self, ev: PickEvent, chosen, stop: Reflex) -> PickEvent:
        """The arm stopped itself: it holds while the error is cleared, opens, and backs away to its pre-grasp
        pose and on to the observation pose. The attempt failed."""
        p = self.p
        ex, clock, robot = p.executor, p.clock, p.wc.robot
        p.referee.reflex_tripped(stop.stage)
        p.reflex.disarm()
        ev.reflex_n = round(stop.force_n, 1)
        ev.detail = (
            f"the collision reflex stopped the arm during the {stop.stage} at {stop.force_n:.0f} N "
            f"(threshold {stop.threshold_n:.0f} N)"
        )
        ev.reflex_threshold_n, ev.reflex_stage = round(stop.threshold_n, 1), stop.stage
        ex.q_target = robot.q()
        robot.grip(robot.gripper_width())  # the cell stops the hand too: it would squeeze on through the recovery
        with clock.phase("recovery"):
            ex.hold(self.recovery_s)
            p.reflex_phase("free")  # at rest after the recovery: the way out is in free space
        p.referee.reflexed(ev)
        with clock.phase("gripper"):
            ex.grip(p.hand.max_width_m)
        self.views.forget()  # the press may have moved the pile
        with clock.phase("motion"):
            ex.move(chosen.q_pre, p.moves.slow)
            ex.move(p.wc.q_observe, p.moves.fast)
        return self.finish(ev)

    def _carry_out(self, ev: PickEvent, chosen) -> PickEvent:
        """Approach and close, lift, then carry and release, or give up empty."""
        p = self.p
        chosen = self._approach_and_close(ev, chosen)
        state = self._lift(ev, chosen)
        # The cell's own view: fingers that stopped apart hold something. It carries on by that alone.
        if not holding(p.wc.robot.gripper_width()):
            return self._empty_handed(ev, state)
        p.reflex.stage = "carry"
        held_m = self._carry_and_release(chosen, state)
        p.reflex.stop()  # let go over the destination: the attempt's contact is over
        ev.felt_at_release = holding(held_m)
        if not ev.felt_at_release:  # lost on the way: it may have fallen back onto the pile the view shows
            self.views.forget()
        p.planner.releases += 1
        following = self.views.next
        with p.clock.phase("motion"):
            if following is None:
                p.executor.move(p.wc.q_observe, p.moves.fast)
            else:
                p.executor.execute(rim.to_pregrasp(p, following, p.moves.fast))
        return self.finish(ev, released=True)  # judged by the referee; the cell goes on

    def _approach_and_close(self, ev: PickEvent, chosen):
        """Down to the grasp (with the looks on the way, which may refine it) and close; returns the plan as
        carried out."""
        p = self.p
        ex = p.executor
        ev.grasp = chosen.grasp.to_dict()
        ev.check = chosen.grasp.info.get("check")
        ev.turned = "turned" in chosen.grasp.info
        self.views.tried_at(chosen.grasp.position)
        ex.preopen(chosen.grasp.width_m + p.hand.open_margin_m)
        p.referee.aim(ev, chosen)
        first = chosen.grasp
        # A pick from the last pick's view already looked at the pre-grasp: no looks above it.
        ok, chosen = self.looks.approach(chosen, ev.looks, look=not ev.reused_view)
        if ev.looks:
            ev.refined = any(look["status"] in ("refined", "replanned") for look in ev.looks)
            mm, deg = change(first, chosen.grasp)
            ev.moved_mm, ev.moved_deg = round(mm, 1), round(deg, 1)
            ev.grasp = chosen.grasp.to_dict()
        ev.collision = not ok
        if not ok:
            ev.short_mm = self._short_mm(chosen)
        p.referee.touched_tote(ev)
        p.reflex.stage = "close"
        with p.clock.phase("gripper"):
            ex.grip(0.0)
        ev.closed_width_m = round(p.wc.robot.gripper_width(), 4)
        p.referee.closed(ev)
        return chosen

    def _short_mm(self, chosen) -> float:
        """How far short of the planned grasp, along the approach, the hand stands: the encoders' forward
        kinematics against the grasp's joint solution."""
        fk = self.p.wc.fk
        gap = fk(chosen.q_grasp)[:3, 3] - fk(self.p.wc.robot.q())[:3, 3]
        return round(1000.0 * float(gap @ chosen.rotation[:, 2]), 1)

    def _lift(self, ev: PickEvent, chosen):
        """Up from the grasp; returns the arm's (q, dq, ddq) where a blended lift goes on without stopping, else
        None."""
        p = self.p
        ex, state = p.executor, None
        p.reflex.stage = "lift"
        with p.clock.phase("motion"):
            if chosen.blends or chosen.lift:
                slip.out_straight(p, slip.OUT_M, None)
            if chosen.blends:
                clear, onward = lift_legs(p.moves, chosen)
                ex.through([clear])
                ex.settle(chosen.q_clear)
                p.reflex_phase("free")  # clear of the pile, at rest
                state = ex.through([onward])
            elif chosen.lift:
                # From out_straight's 5 mm on to the second waypoint (4 cm): with the first (2 cm) the lift tripped
                # the reflex 52 times in 9 episodes, for a cause not found (records/issue49/straight_lift_400-419.md).
                ex.track(chosen.lift[1:], p.moves.lift)
            else:
                slip.lift(p, self.hold, chosen, ev)
            p.reflex_phase("free")  # at the lift's end, at rest (done already where the lift blends on)
        p.referee.lifted(ev)
        return state

    def _empty_handed(self, ev: PickEvent, state) -> PickEvent:
        """Nothing felt in the fingers after the lift: open, and back to the observation pose."""
        p = self.p
        ex, clock, wide = p.executor, p.clock, p.hand.max_width_m
        p.referee.lost(ev)
        if state is None:
            with clock.phase("gripper"):
                ex.grip(wide)
        else:  # the arm is moving on from the lift: the fingers open on the way back
            ex.preopen(wide)
        with clock.phase("motion"):
            ex.move(p.wc.q_observe, p.moves.fast)
        return self.finish(ev)

    def _carry_and_release(self, chosen, state) -> float:
        """To the release pose and open, planning the next pick during the carry; returns the width the fingers
        held at the release."""
        p = self.p
        ex, clock, robot, wide = p.executor, p.clock, p.wc.robot, p.hand.max_width_m
        if state is None:
            seg = plan(robot.q(), chosen.q_release, p.moves.carry, dq0=robot.dq())
            k = self.views.plan_during(seg)
            with clock.phase("motion"):
                ex.execute(seg, k)
            held_m = robot.gripper_width()
            p.referee.releasing()
            with clock.phase("gripper"):
                ex.grip(wide, release_from_m=held_m)
            return held_m
        # On from the lift without a stop; the fingers start opening just before the arm stops.
        q, dq, ddq = state
        seg = plan(q, chosen.q_release, p.moves.carry, dq0=dq, ddq0=ddq)
        k_open = max(0, seg.steps(clock.dt) - clock.steps(self.release_lead_s))
        k = self.views.plan_during(seg)
        with clock.phase("motion"):
            k, _ = ex.follow(seg, k, steps=max(0, k_open - k))
            p.referee.releasing()
            held_m = robot.gripper_width()
            opened = ex.open_moving(seg, k, wide, held_m)
        if not opened:
            with clock.phase("gripper"):
                ex.grip(wide, release_from_m=held_m)
        return held_m

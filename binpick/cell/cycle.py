"""One pick: capture, propose, plan, approach (with its looks), close, lift, transfer, release, and the
judgement of where the object came to rest. A pick succeeds only when the object rests in the
destination tote.
"""

from __future__ import annotations

from binpick.cell import slip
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


def attempt(cell) -> PickEvent:
    """One attempt of the pick cycle, recorded in the returned event."""
    wc, ex, clock = cell.wc, cell.executor, cell.clock
    t0 = clock.now_s
    ev = PickEvent(cell.next_index(), "failure", "no_grasp", t0, t0)
    with clock.attempt(ev):
        cell.referee.count_pile(ev)
        reused = cell.views.take()
        if reused is not None:
            there, frame = cell.views.check(reused)
            cell.notify_perceived(frame, Proposal([reused.grasp]), reused if there else None)
            if there:
                ev.reused_view = True
                return execute(cell, ev, reused)
            with clock.phase("motion"):  # the target moved: look from the observation pose after all
                ex.move(wc.q_observe, cell.fast)
        with clock.phase("perception"):
            frame = ex.capture()
            heights, lo = pile.heights(cell.request(frame, 1))
            cell.looks_empty = cell.tote_empty(heights, float(lo[2]))
            cell.planner.look(heights, lo)
            proposal = cell.perceive(frame)
        cell.last_frame = frame
        cell.views.seen(proposal.grasps)
        ev.candidates = len(proposal.grasps)
        with clock.phase("planning"):
            chosen, reason = cell.plan_pick(proposal.grasps)
        cell.notify_perceived(frame, proposal, chosen)
        if chosen is None:
            ev.reason = reason
            return cell.finish(ev)
        return execute(cell, ev, chosen)


def attempt_from(cell, chosen, recovery) -> PickEvent:
    """A pick whose grasp a recovery rung found: perceiving and planning were that rung's time."""
    clock = cell.clock
    t0 = clock.now_s
    ev = PickEvent(cell.next_index(), "failure", "no_grasp", t0, t0, from_recovery=recovery.kind)
    cell.referee.count_pile(ev)
    cell.views.forget()  # the rung moved the pile or looked from elsewhere
    with clock.attempt(ev):
        return execute(cell, ev, chosen)


def execute(cell, ev: PickEvent, chosen) -> PickEvent:
    """A chosen grasp carried out, watched by the collision reflex from the approach to the release."""
    cell.reflex.start()
    try:
        return _carry_out(cell, ev, chosen)
    except Reflex as stop:
        return _after_reflex(cell, ev, chosen, stop)
    finally:
        ev.peak_force_n, ev.pressed_n = round(cell.reflex.peak_n, 1), round(cell.reflex.pressed_n, 1)
        cell.reflex.stop()


def _after_reflex(cell, ev: PickEvent, chosen, stop: Reflex) -> PickEvent:
    """The arm stopped itself: it holds while the error is cleared, opens, and backs away to its pre-grasp
    pose and on to the observation pose. The attempt failed."""
    ex, clock, robot = cell.executor, cell.clock, cell.wc.robot
    cell.referee.reflex_tripped(stop.stage)
    cell.reflex.disarm()
    ev.reflex_n = round(stop.force_n, 1)
    ev.detail = (
        f"the collision reflex stopped the arm during the {stop.stage} at {stop.force_n:.0f} N "
        f"(threshold {stop.threshold_n:.0f} N)"
    )
    ev.reflex_threshold_n, ev.reflex_stage = round(stop.threshold_n, 1), stop.stage
    ex.q_target = robot.q()
    robot.grip(robot.gripper_width())  # the cell stops the hand too: it would squeeze on through the recovery
    with clock.phase("recovery"):
        ex.hold(cell.cfg.robot.reflex.recovery_s)
        cell.reflex_phase("free")  # at rest after the recovery: the way out is in free space
    cell.referee.reflexed(ev)
    with clock.phase("gripper"):
        ex.grip(cell.cfg.robot.gripper.max_width_m)
    cell.views.forget()  # the press may have moved the pile
    with clock.phase("motion"):
        ex.move(chosen.q_pre, cell.slow)
        ex.move(cell.wc.q_observe, cell.fast)
    return cell.finish(ev)


def _carry_out(cell, ev: PickEvent, chosen) -> PickEvent:
    """Approach and close, lift, then carry and release, or give up empty."""
    chosen = _approach_and_close(cell, ev, chosen)
    state = _lift(cell, ev, chosen)
    # The cell's own view: fingers that stopped apart hold something. It carries on by that alone.
    if not holding(cell.wc.robot.gripper_width()):
        return _empty_handed(cell, ev, state)
    cell.reflex.stage = "carry"
    held_m = _carry_and_release(cell, chosen, state)
    cell.reflex.stop()  # let go over the destination: the attempt's contact is over
    ev.felt_at_release = holding(held_m)
    if not ev.felt_at_release:  # lost on the way: it may have fallen back onto the pile the view shows
        cell.views.forget()
    cell.planner.releases += 1
    following = cell.views.next
    with cell.clock.phase("motion"):
        cell.executor.move(following.q_pre if following is not None else cell.wc.q_observe, cell.fast)
    return cell.finish(ev, released=True)  # judged by the referee; the cell goes on


def _approach_and_close(cell, ev: PickEvent, chosen):
    """Down to the grasp (with the looks on the way, which may refine it) and close; returns the plan as
    carried out."""
    ex = cell.executor
    ev.grasp = chosen.grasp.to_dict()
    ev.check = chosen.grasp.info.get("check")
    cell.views.tried_at(chosen.grasp.position)
    ex.preopen(chosen.grasp.width_m + cell.OPEN_MARGIN_M)
    cell.referee.aim(ev, chosen)
    first = chosen.grasp
    # A pick from the last pick's view already looked at the pre-grasp: no looks above it.
    ok, chosen = cell.looks.approach(chosen, ev.looks, look=not ev.reused_view)
    if ev.looks:
        ev.refined = any(look["status"] in ("refined", "replanned") for look in ev.looks)
        mm, deg = change(first, chosen.grasp)
        ev.moved_mm, ev.moved_deg = round(mm, 1), round(deg, 1)
        ev.grasp = chosen.grasp.to_dict()
    ev.collision = not ok
    cell.referee.touched_tote(ev)
    cell.reflex.stage = "close"
    with cell.clock.phase("gripper"):
        ex.grip(0.0)
    ev.closed_width_m = round(cell.wc.robot.gripper_width(), 4)
    cell.referee.closed(ev)
    return chosen


def _lift(cell, ev: PickEvent, chosen):
    """Up from the grasp; returns the arm's (q, dq, ddq) where a blended lift goes on without stopping, else
    None."""
    ex, state = cell.executor, None
    cell.reflex.stage = "lift"
    with cell.clock.phase("motion"):
        if chosen.blends or chosen.lift:
            slip.out_straight(cell, slip.OUT_M, None)
        if chosen.blends:
            clear, onward = lift_legs(cell, chosen)
            ex.through([clear])
            ex.settle(chosen.q_clear)
            cell.reflex_phase("free")  # clear of the pile, at rest
            state = ex.through([onward])
        elif chosen.lift:
            ex.track(chosen.lift, cell.slow)
        else:
            slip.lift(cell, chosen, ev)
        cell.reflex_phase("free")  # at the lift's end, at rest (done already where the lift blends on)
    cell.referee.lifted(ev)
    return state


def _empty_handed(cell, ev: PickEvent, state) -> PickEvent:
    """Nothing felt in the fingers after the lift: open, and back to the observation pose."""
    ex, clock, wide = cell.executor, cell.clock, cell.cfg.robot.gripper.max_width_m
    cell.referee.lost(ev)
    if state is None:
        with clock.phase("gripper"):
            ex.grip(wide)
    else:  # the arm is moving on from the lift: the fingers open on the way back
        ex.preopen(wide)
    with clock.phase("motion"):
        ex.move(cell.wc.q_observe, cell.fast)
    return cell.finish(ev)


def _carry_and_release(cell, chosen, state) -> float:
    """To the release pose and open, planning the next pick during the carry; returns the width the fingers
    held at the release."""
    ex, clock, robot, wide = cell.executor, cell.clock, cell.wc.robot, cell.cfg.robot.gripper.max_width_m
    if state is None:
        seg = plan(robot.q(), chosen.q_release, cell.carry, dq0=robot.dq())
        k = cell.views.plan_during(seg)
        with clock.phase("motion"):
            ex.execute(seg, k)
        held_m = robot.gripper_width()
        cell.referee.releasing()
        with clock.phase("gripper"):
            ex.grip(wide, release_from_m=held_m)
        return held_m
    # On from the lift without a stop; the fingers start opening just before the arm stops.
    q, dq, ddq = state
    seg = plan(q, chosen.q_release, cell.carry, dq0=dq, ddq0=ddq)
    k_open = max(0, seg.steps(clock.dt) - clock.steps(cell.cfg.motion.release_lead_s))
    k = cell.views.plan_during(seg)
    with clock.phase("motion"):
        k, _ = ex.follow(seg, k, steps=max(0, k_open - k))
        cell.referee.releasing()
        held_m = robot.gripper_width()
        opened = ex.open_moving(seg, k, wide, held_m)
    if not opened:
        with clock.phase("gripper"):
            ex.grip(wide, release_from_m=held_m)
    return held_m

"""The ideal cycle: the fastest perfect pick this layout allows, with every phase at its nominal cost."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from binpick.cell.legs import heading, lift_legs, out_legs
from binpick.perception import Grasp
from binpick.perception.grasp import top_down_rotation
from binpick.planning.motion import plan, plan_legs

GRASP_HEIGHT_M = 0.06
CLOSE_STROKE_M = 0.02  # close the last 2 cm onto the object, open 2 cm to let go


@dataclass(frozen=True)
class Nominal:
    """The nominal cost of each phase the bounds add up, from the config sections that set them."""

    gripper_speed_mps: float  # robot.gripper
    gripper_settle_s: float
    frame_latency_s: float  # camera
    perception_s: float  # the cell's proposer's slot (clock.py)
    planning_s: float  # compute
    refine_s: float
    switch_s: float  # robot.reflex: each change of thresholds
    release_lead_s: float  # motion
    picks_per_view: int
    reperceive: object  # perception.reperceive: the looks on the way down


@dataclass(frozen=True)
class Bounds:
    """The cycle bounds of one cell: its ports, its looks (their poses) and its nominal costs."""

    p: object
    looks: object
    nominal: Nominal


def ideal_cycle_s(bounds: Bounds) -> float:
    """Over grasps spread across the source tote, the quickest cycle with nothing failing, as this cell runs
    it with every phase at its nominal cost. 3600 / this is the ideal-cycle MPPH."""
    return _best(bounds, nominal_cycle_s)[0]


def bound_cycle_s(bounds: Bounds) -> float:
    """The physical lower bound for this layout: time-optimal motion at the full limits everywhere, from the
    grasp to the release and straight back, stopping only to close on the object and to let go, plus the
    gripper's strokes and one frame's latency; no compute, no slow approach, no pre-grasp, no top view."""
    return _best(bounds, _bound_s)[0]


def ideal_and_bound_s(bounds: Bounds) -> tuple[float, float]:
    """Both, over one set of planned grasps."""
    ideal, bound = _best(bounds, nominal_cycle_s, _bound_s)
    return ideal, bound


def _best(bounds, *cycles) -> list[float]:
    """For each cycle function, its quickest over grasps spread across the source tote."""
    source, planner = bounds.p.wc.source, bounds.p.planner
    hx, hy = source.half_inner * 0.5
    # The part's top between the fingers, as the checks would see it (motion.contact_from "surface"): the cell's
    # grasps go this deep first (as the labels were made), and the fingertips reach below the TCP.
    hand = bounds.p.hand
    first_contact = hand.grasp_depths_m[0] + hand.finger_below_tcp_m
    best = [float("nan")] * len(cycles)
    # Always the first release spot: the layout's figure, not one that depends on how many parts went before.
    releases, planner.releases = planner.releases, 0
    try:
        for dx, dy in ((0, 0), (-hx, -hy), (-hx, hy), (hx, -hy), (hx, hy)):
            for yaw in ((1.0, 0.0), (0.0, 1.0)):
                grasp = Grasp(source.center + [dx, dy, GRASP_HEIGHT_M], top_down_rotation(yaw), 0.05, 1.0,
                              info={"first_contact_m": first_contact})  # fmt: skip
                chosen = planner.plan([(grasp, None)])
                if chosen is not None:
                    best = [float(np.nanmin([was, cycle(bounds, chosen)])) for was, cycle in zip(best, cycles)]
    finally:
        planner.releases = releases
    return best


def _bound_s(bounds, chosen) -> float:
    n, fast = bounds.nominal, bounds.p.moves.full
    strokes = 2 * CLOSE_STROKE_M / n.gripper_speed_mps
    dq_lift = heading(chosen.q_lift, chosen.q_release, fast.velocity, 1.0)
    # Straight back from the release to the next grasp: no stop is needed at the observation pose either
    # (motion.picks_per_view cycles skip it), so a bound that went through it would not bound them.
    motion = (
        chain_s(chosen.q_grasp, [(chosen.q_lift, dq_lift, fast), (chosen.q_release, np.zeros(len(dq_lift)), fast)])
        + plan(chosen.q_release, chosen.q_grasp, fast).duration_s
    )
    return motion + strokes + n.frame_latency_s


def nominal_cycle_s(bounds, chosen) -> float:
    """With motion.picks_per_view = n, the mean of one cycle from a top view and n - 1 from the same view:
    those return straight to the next pre-grasp, check it with one frame, and plan during the transfer."""
    n = bounds.nominal.picks_per_view
    full = _cycle_s(bounds, chosen, reused=False)
    return full if n == 1 else (full + (n - 1) * _cycle_s(bounds, chosen, reused=True)) / n


def _cycle_s(bounds, chosen, reused: bool) -> float:
    n, q_observe, moves = bounds.nominal, bounds.p.wc.q_observe, bounds.p.moves
    close = CLOSE_STROKE_M / n.gripper_speed_mps + n.gripper_settle_s
    open_ = CLOSE_STROKE_M / n.gripper_speed_mps
    # A reused view: the arm comes back to the pre-grasp, not the observation pose, and waits one frame there.
    latency = n.frame_latency_s
    compute = latency if reused else latency + n.perception_s + n.planning_s
    back_to = chosen.q_pre if reused else q_observe
    # Re-perception: the way down passes the look poses and pays their slots (not on a reused view's pick).
    looks_s, start = (0.0, (q_observe, None, None)) if reused else _looks(bounds, chosen)
    # The reflex's thresholds change twice a pick, with the arm at rest: into the contact phase and out of it.
    switches = 2 * n.switch_s
    if chosen.blends:
        down, last = bounds.looks.descent_legs(chosen)
        approach = chain_s(chosen.q_pre, down[1:]) if reused else looks_s + chain_s(start[0], down, start[1], start[2])
        approach += chain_s(chosen.q_near, [last]) + switches
        clear, onward = lift_legs(moves, chosen)
        lift, state = chain(chosen.q_clear, [onward])
        lift += chain_s(chosen.q_grasp, [clear])
        to_release = plan(*state[:1], chosen.q_release, moves.carry, dq0=state[1]).duration_s
        # The fingers start opening release_lead_s before the stop, so that much of the stroke overlaps.
        open_ = max(0.0, open_ - n.release_lead_s)
        back = plan(chosen.q_release, back_to, moves.fast).duration_s
        return approach + close + lift + to_release + open_ + back + compute
    to_pre = 0.0 if reused else plan(start[0], chosen.q_pre, moves.fast, dq0=start[1], ddq0=start[2]).duration_s
    first = 0.0 if reused else looks_s + to_pre
    legs = [
        (chosen.q_lift, chosen.q_release, moves.carry),
        (chosen.q_release, back_to, moves.fast),
    ]
    if chosen.q_out is None:
        lift = plan(chosen.q_grasp, chosen.q_lift, moves.lift).duration_s
    else:
        lift = chain_s(chosen.q_grasp, out_legs(moves, bounds.p.planner, chosen))
    motion = first + _descent_s(bounds, chosen) + lift + sum(plan(q0, q1, lim).duration_s for q0, q1, lim in legs)
    return motion + close + open_ + compute + switches


def _descent_s(bounds, chosen) -> float:
    """From the pre-grasp to the grasp as the stop-and-go descent runs it: the gentle moves (motion.gentle_contact),
    else at the slow limits all the way."""
    looks = bounds.looks
    if looks.contact_speed_mps is None or chosen.q_near is None:
        return plan(chosen.q_pre, chosen.q_grasp, bounds.p.moves.slow).duration_s
    moves = looks.gentle_moves(chosen)
    starts = [chosen.q_pre] + [legs[-1][0] for legs in moves[:-1]]
    return sum(chain_s(q, legs) for q, legs in zip(starts, moves))


def _looks(bounds, chosen) -> tuple[float, tuple]:
    """Time from the observation pose through the re-perception looks, and the state the arm is in when the
    last look's slots end (heading for the pre-grasp; at rest at the look pose with capture "stop").
    Each look pays its frame latency and its inference and refinement slots, on the move or at rest."""
    n, fast = bounds.nominal, bounds.p.moves.fast
    rp = n.reperceive
    state, total = (bounds.p.wc.q_observe, None, None), 0.0
    if not rp.looks_at(chosen.grasp.info.get("check")):
        return total, state
    slots = n.frame_latency_s + n.perception_s + n.refine_s
    for height in rp.heights():
        waypoint = bounds.looks.waypoint(chosen, height)
        if waypoint is None:
            continue
        q_look, dq_look = waypoint
        total += plan(state[0], q_look, fast, dq0=state[1], ddq0=state[2], dq1=dq_look).duration_s + slots
        if rp.capture == "stop":
            state = (q_look, None, None)
            continue
        onward = plan(q_look, chosen.q_pre, fast, dq0=dq_look)
        state = onward.at(min(slots, onward.duration_s))
    return total, state


def chain(q0, legs, dq0=None, ddq0=None) -> tuple[float, tuple]:
    """Duration of legs as Executor.through runs them (`plan_legs`), and the state reached."""
    segments, (q, dq, _) = plan_legs(q0, legs, dq0, ddq0)
    return sum(seg.duration_s for seg in segments), (q, dq)


def chain_s(q0, legs, dq0=None, ddq0=None) -> float:
    return chain(q0, legs, dq0, ddq0)[0]

"""The ideal cycle: the fastest perfect pick this layout allows, with every phase at its nominal cost."""

from __future__ import annotations

import numpy as np

from binpick.cell.legs import descent_legs, heading, lift_legs
from binpick.perception import Grasp
from binpick.perception.grasp import top_down_rotation
from binpick.planning.motion import plan, plan_legs

GRASP_HEIGHT_M = 0.06
CLOSE_STROKE_M = 0.02  # close the last 2 cm onto the object, open 2 cm to let go


def ideal_cycle_s(cell) -> float:
    """Over grasps spread across the source tote, the quickest cycle with nothing failing, as this cell runs
    it with every phase at its nominal cost. 3600 / this is the ideal-cycle MPPH."""
    return _best(cell, nominal_cycle_s)[0]


def bound_cycle_s(cell) -> float:
    """The physical lower bound for this layout: time-optimal motion at the full limits everywhere, from the
    grasp to the release and straight back, stopping only to close on the object and to let go, plus the
    gripper's strokes and one frame's latency; no compute, no slow approach, no pre-grasp, no top view."""
    return _best(cell, _bound_s)[0]


def ideal_and_bound_s(cell) -> tuple[float, float]:
    """Both, over one set of planned grasps."""
    ideal, bound = _best(cell, nominal_cycle_s, _bound_s)
    return ideal, bound


def _best(cell, *cycles) -> list[float]:
    """For each cycle function, its quickest over grasps spread across the source tote."""
    source = cell.wc.source
    hx, hy = source.half_inner * 0.5
    best = [float("nan")] * len(cycles)
    # Always the first release spot: the layout's figure, not one that depends on how many parts went before.
    releases, cell.planner.releases = cell.planner.releases, 0
    try:
        for dx, dy in ((0, 0), (-hx, -hy), (-hx, hy), (hx, -hy), (hx, hy)):
            for yaw in ((1.0, 0.0), (0.0, 1.0)):
                grasp = Grasp(source.center + [dx, dy, GRASP_HEIGHT_M], top_down_rotation(yaw), 0.05, 1.0)
                chosen = cell.planner.plan([(grasp, None)])
                if chosen is not None:
                    best = [float(np.nanmin([b, cycle(cell, chosen)])) for b, cycle in zip(best, cycles)]
    finally:
        cell.planner.releases = releases
    return best


def _bound_s(cell, chosen) -> float:
    g, fast = cell.cfg.robot.gripper, cell.limits
    strokes = 2 * CLOSE_STROKE_M / g.speed_mps
    dq_lift = heading(chosen.q_lift, chosen.q_release, fast.velocity, 1.0)
    # Straight back from the release to the next grasp: no stop is needed at the observation pose either
    # (motion.picks_per_view cycles skip it), so a bound that went through it would not bound them.
    motion = (
        chain_s(chosen.q_grasp, [(chosen.q_lift, dq_lift, fast), (chosen.q_release, np.zeros(len(dq_lift)), fast)])
        + plan(chosen.q_release, chosen.q_grasp, fast).duration_s
    )
    return motion + strokes + cell.cfg.camera.frame_latency_s


def nominal_cycle_s(cell, chosen) -> float:
    """With motion.picks_per_view = n, the mean of one cycle from a top view and n - 1 from the same view:
    those return straight to the next pre-grasp, check it with one frame, and plan during the transfer."""
    n = cell.cfg.motion.picks_per_view
    full = _cycle_s(cell, chosen, reused=False)
    return full if n == 1 else (full + (n - 1) * _cycle_s(cell, chosen, reused=True)) / n


def _cycle_s(cell, chosen, reused: bool) -> float:
    cfg, q_observe = cell.cfg, cell.wc.q_observe
    g = cfg.robot.gripper
    close = CLOSE_STROKE_M / g.speed_mps + g.settle_s
    open_ = CLOSE_STROKE_M / g.speed_mps
    # A reused view: the arm comes back to the pre-grasp, not the observation pose, and waits one frame there.
    latency = cfg.camera.frame_latency_s
    compute = latency if reused else latency + cell.perception_budget_s + cfg.compute.planning_budget_s
    back_to = chosen.q_pre if reused else q_observe
    # Re-perception: the way down passes the look poses and pays their slots (not on a reused view's pick).
    looks_s, start = (0.0, (q_observe, None, None)) if reused else _looks(cell, chosen)
    # The reflex's thresholds change twice a pick, with the arm at rest: into the contact phase and out of it.
    switches = 2 * cfg.robot.reflex.switch_s
    if chosen.blends:
        down, last = descent_legs(cell, chosen)
        approach = chain_s(chosen.q_pre, down[1:]) if reused else looks_s + chain_s(start[0], down, start[1], start[2])
        approach += chain_s(chosen.q_near, [last]) + switches
        clear, onward = lift_legs(cell, chosen)
        lift, state = chain(chosen.q_clear, [onward])
        lift += chain_s(chosen.q_grasp, [clear])
        to_release = plan(*state[:1], chosen.q_release, cell.carry, dq0=state[1]).duration_s
        # The fingers start opening release_lead_s before the stop, so that much of the stroke overlaps.
        open_ = max(0.0, open_ - cfg.motion.release_lead_s)
        back = plan(chosen.q_release, back_to, cell.fast).duration_s
        return approach + close + lift + to_release + open_ + back + compute
    first = 0.0 if reused else looks_s + plan(start[0], chosen.q_pre, cell.fast, dq0=start[1], ddq0=start[2]).duration_s
    legs = [
        (chosen.q_pre, chosen.q_grasp, cell.slow),
        (chosen.q_grasp, chosen.q_lift, cell.slow),
        (chosen.q_lift, chosen.q_release, cell.carry),
        (chosen.q_release, back_to, cell.fast),
    ]
    motion = first + sum(plan(a, b, lim).duration_s for a, b, lim in legs)
    return motion + close + open_ + compute + switches


def _looks(cell, chosen) -> tuple[float, tuple]:
    """Time from the observation pose through the re-perception looks, and the state the arm is in when the
    last look's slots end (heading for the pre-grasp; at rest at the look pose with capture "stop").
    Each look pays its frame latency and its inference and refinement slots, on the move or at rest."""
    rp, cfg = cell.cfg.perception.reperceive, cell.cfg
    state, total = (cell.wc.q_observe, None, None), 0.0
    if not rp.enabled:
        return total, state
    slots = cfg.camera.frame_latency_s + cell.perception_budget_s + cfg.compute.refine_budget_s
    for height in rp.heights():
        waypoint = cell.looks.waypoint(chosen, height)
        if waypoint is None:
            continue
        q_look, dq_look = waypoint
        total += plan(state[0], q_look, cell.fast, dq0=state[1], ddq0=state[2], dq1=dq_look).duration_s + slots
        if rp.capture == "stop":
            state = (q_look, None, None)
            continue
        onward = plan(q_look, chosen.q_pre, cell.fast, dq0=dq_look)
        state = onward.at(min(slots, onward.duration_s))
    return total, state


def chain(q0, legs, dq0=None, ddq0=None) -> tuple[float, tuple]:
    """Duration of legs as Executor.through runs them (`plan_legs`), and the state reached."""
    segments, (q, dq, _) = plan_legs(q0, legs, dq0, ddq0)
    return sum(seg.duration_s for seg in segments), (q, dq)


def chain_s(q0, legs, dq0=None, ddq0=None) -> float:
    return chain(q0, legs, dq0, ddq0)[0]

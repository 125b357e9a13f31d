"""A grasp trial: the cell's own descent, close and lift from a candidate's pre-grasp, then a shake of the wrist,
under the collision reflex; the world is restored afterwards (learn/trials.py's rows). It sits behind the
referee's door because the simulator judges it: a trial is a measuring instrument, not the cell's decision.

The arm is put at the pre-grasp (data, not the cell: the move there is skipped). Success: a part is still between
the fingers after the shake. A failure gets its cause from the cell's forensics.
"""

from __future__ import annotations

import numpy as np

from binpick.cell import slip
from binpick.cell.cycle import holding
from binpick.cell.referee import lift_failure
from binpick.cell.referee.forensics import cause
from binpick.cell.reflex import Reflex

SHAKE_RAD = 0.5  # wrist turn each way after the lift


def trial(cell, grasp, target) -> dict | None:
    """A trial of one grasp aimed at `target` (the referee's object, or None): success, cause, the body held
    (-1: none) and the hand's rotation as planned; None where the planner finds no way to it."""
    plan = cell.planner.plan([(grasp, target)])
    if plan is None:
        return None
    wc = cell.wc
    client = wc.world.client
    state = client.saveState()
    try:
        out = run_trial(cell, plan)
    finally:
        client.restoreState(state)
        client.removeState(state)
        wc.reset_arm(wc.q_observe)  # the motors' targets are not part of the saved state
    return out | {"rotation": plan.rotation}


def run_trial(cell, plan) -> dict:
    """One grasp from its pre-grasp: descend, close, lift, shake, under the cell's collision reflex (a trip
    fails the trial with cause "reflex"); judged from the simulator."""
    cell.reflex.start()
    try:
        return _attempt(cell, plan)
    except Reflex:
        cell.forensics.end()
        return dict(success=False, cause="reflex", held=-1)
    finally:
        cell.reflex.stop()


def _attempt(cell, plan) -> dict:
    wc, ex = cell.wc, cell.executor
    gripper = cell.cfg.robot.gripper
    g = plan.grasp
    wc.reset_arm(plan.q_pre, min(g.width_m + cell.ports.hand.open_margin_m, gripper.max_width_m))
    ex.q_target = plan.q_pre
    cell.reflex.phase = "contact"  # as the cell sets it at the pre-grasp; a reset arm is at rest, and pays nothing
    cell.reflex.stage = "descent"
    cell.forensics.aim(plan.target, g)
    slow = cell.moves.slow
    ok = ex.track(plan.descent, slow) if plan.descent else ex.descend(plan.q_grasp, slow, plan.rotation[:, 2])
    referee = cell.referee
    collision = not ok or referee.arm_hits_tote()
    cell.reflex.stage = "close"
    ex.grip(0.0)
    held = referee.held_object()
    cell.forensics.closed(held)
    still = None
    if held is not None:  # nothing between the fingers: the outcome is known, the lift would cost time alone
        cell.reflex.stage = "lift"
        slip.out_straight(cell.ports, slip.OUT_M, None)  # as the cell's lifts start
        if plan.lift:
            ex.track(plan.lift, cell.moves.slow)
        else:
            ex.move(plan.q_lift, cell.moves.slow)
        cell.forensics.lifted()
        cell.reflex.stop()  # the shake is the trial's own test, harder than the cell's carry, not the cell's motion
        for turn in (SHAKE_RAD, -SHAKE_RAD, 0.0):
            q = np.array(plan.q_lift, dtype=float)
            q[-1] += turn
            ex.move(q, cell.moves.fast)
        still = referee.held_object()
    success = still is not None and holding(wc.robot.gripper_width())
    reason = lift_failure(held is not None, still is not None, collision)
    if reason is None and not success:
        reason = "slipped"
    f = cell.forensics
    notes = f.end()
    why = None if success else (cause(reason, notes, f.cone_deg, f.force_n) or "other")
    return dict(success=success, cause=why, held=-1 if still is None else still.body)

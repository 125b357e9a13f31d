"""The look's tiers (perception.tiers): where the cell's own proposer finds nothing it can plan, the look asks the
fallbacks and the tilted proposer on the same image, so a part against a wall is taken without the ladder."""

import numpy as np

from binpick.cell import Cell
from binpick.config import load_config
from binpick.experiments.runner import make_proposer_from


def _against_the_wall(overrides):
    # seed 6: a capsule, which no level hand takes at the wall (other seeds draw parts that fit level, or none)
    cfg = load_config(overrides=["scene.objects=1", "scene.object_set=procedural", "seed=6",
                                 "perception.proposer=analytic", "compute.perception_budget_s=0.3",
                                 "recovery.enabled=false", *overrides])  # fmt: skip
    cell = Cell(cfg, make_proposer_from(cfg))
    wc, c = cell.workcell, cell.workcell.world.client
    body = wc.objects[0].body
    pos, orn = c.getBasePositionAndOrientation(body)
    lo, hi = (np.asarray(v) for v in c.getAABB(body))
    floor_y = float(wc.source.center[1] + wc.source.shape.floor[1])  # the +y wall's foot
    shift = np.array([wc.source.center[0] - pos[0], floor_y - 0.004 - hi[1], 0.0])
    c.resetBasePositionAndOrientation(body, (np.asarray(pos) + shift).tolist(), orn)
    wc.world.step(240)
    return cell


def test_a_part_at_a_wall_is_taken_by_the_looks_tilted_tier():
    cell = _against_the_wall([])
    try:
        cell.look()
        ev = cell.attempt()
        assert ev.executed and ev.proposed_by == "tilted"
        approach = np.asarray(ev.grasp["approach"])
        assert np.degrees(np.arccos(-approach[2])) > 20  # leaning: the level hand does not fit there
    finally:
        cell.close()


def test_without_tiers_the_look_finds_nothing_there():
    cell = _against_the_wall(["perception.tiers=[]"])
    try:
        cell.look()
        ev = cell.attempt()
        assert not ev.executed and ev.reason in ("no_grasp", "unreachable") and ev.proposed_by is None
    finally:
        cell.close()


def test_a_gentle_contact_leg_lets_the_drags_guard_stop_the_arm_before_the_reflex():
    """Down at the slow limits the fingertips meet the part at 0.25-0.3 m/s and the impact trips the reflex; with
    recovery.contact_speed_mps (0.1 m/s, the default) the last 3 cm come at that speed and the 50 N guard stops the arm
    first (seed 0: an L-bracket at the wall)."""
    found = {}
    for gentle in (["recovery.contact_speed_mps=null"], []):  # the default: 0.1
        cell = _against_the_wall(["seed=0", "recovery.enabled=true", "recovery.rungs=[drag]", *gentle])
        try:
            cell.ladder.by_kind["drag"](cell.look(), "no_grasp")
            found[not gentle] = cell.metrics.recoveries[-1]
        finally:
            cell.close()
    assert found[False].reflex_n is not None and found[False].reflex_n > 100
    # The default's drag met the part (no "met nothing on the way down") and stroked it without the reflex; here it
    # moved 2.2 cm2 of the pile, under the 4 cm2 that counts as moved (at 0.05 m/s: 4.3 cm2).
    assert found[True].reflex_n is None and "met nothing" not in found[True].detail


def _drag_watching_the_press(overrides):
    """One drag on the part at the wall: its record and the sensed vertical force at each step of a pressing
    stroke (none where the stroke is position-controlled)."""
    cell = _against_the_wall(["seed=0", "recovery.enabled=true", "recovery.rungs=[drag]", *overrides])
    forces, stroke, reflex = [], cell.executor.pressing, cell.clock.after_step

    def step():  # the reflex still watches every step
        forces.append(float(cell.workcell.robot.external_force()[2]))
        reflex()

    def watched(*a, **k):
        cell.clock.after_step = step
        try:
            return stroke(*a, **k)
        finally:
            cell.clock.after_step = reflex

    cell.executor.pressing = watched
    try:
        cell.ladder.by_kind["drag"](cell.look(), "no_grasp")
        return cell.metrics.recoveries[-1], forces
    finally:
        cell.close()


def test_a_pressing_drag_is_not_stopped_by_its_own_press():
    """After the gentle leg the arm rests where its guard fired (Executor.stop), the fingertips on the part (seed 0:
    an L-bracket at the wall). With recovery.drag_press_n the stroke regulates the press from the sensed force: it
    starts in contact, never reaches the reflex's force, and is not blocked. Before Executor.stop the arm ran on
    past the contact, and the position-controlled stroke 3 mm lower was blocked by its own 50 N guard at once; now
    it is not either."""
    gentle = ["recovery.contact_speed_mps=0.05"]
    held, none = _drag_watching_the_press(gentle)
    rec, forces = _drag_watching_the_press([*gentle, "recovery.drag_press_n=20"])
    assert held.reflex_n is None and "blocked on the drag" not in held.detail and not none
    assert rec.reflex_n is None and "blocked on the drag" not in rec.detail
    assert forces[0] > 5 and max(forces) < 100

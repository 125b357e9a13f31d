"""The judge's forensics: each failed grasp's cause, the pads' force and contacts, and where they show."""

import numpy as np
import pytest

from binpick.cell.referee.forensics import CAUSES, cause
from binpick.config import GraspCheckConfig, load_config
from binpick.description.hardware import GripperConfig
from binpick.experiments.bench import STRAIGHT_TOTE
from binpick.experiments.runner import run_episode
from binpick.perception.checks import CHECKS

CONE, FORCE = 50.2, GripperConfig().force_n


def notes(**kw):
    base = {
        "hit": None, "holds": "target", "embedded_mm": 0.0, "under_neighbour": False, "com_across_mm": 0.0,
        "fingers": [{"contacts": 3, "force_n": 70.0, "cone_deg": 10.0, "patch_mm": 8.0}] * 2, "lost_in": "lift",
    }  # fmt: skip
    return base | kw


@pytest.mark.parametrize(
    "reason, kw, expected",
    [
        ("collision", {"hit": {"what": "tote"}}, "approach hit the tote"),
        ("collision", {"hit": {"what": "neighbour"}}, "approach hit a neighbour"),
        ("collision", {}, "approach blocked"),
        ("empty_grasp", {"target_pushed_mm": 25.0}, "target pushed away"),
        ("empty_grasp", {"target_pushed_mm": 1.0}, "closed beside the target"),
        ("slipped", {"embedded_mm": 4.0, "holds": "two"}, "part embedded in the tote"),
        ("slipped", {"holds": "neighbour"}, "closed on a neighbour"),
        ("slipped", {"holds": "two"}, "two parts at once"),
        ("slipped", {"under_neighbour": True}, "pinned under a neighbour"),
        (
            "slipped",
            {"fingers": [{"contacts": 1, "force_n": 70.0, "cone_deg": 60.0, "patch_mm": 0.0}] * 2},
            "outside the friction cone",
        ),  # fmt: skip
        (
            "slipped",
            {"fingers": [{"contacts": 1, "force_n": 0.5 * FORCE, "cone_deg": 5.0, "patch_mm": 0.0}] * 2},
            "weak grip",
        ),  # fmt: skip
        ("slipped", {"com_across_mm": -30.0}, "off the centre of mass"),
        ("slipped", {}, "slid out in the lift"),
        ("slipped", {"lost_in": "transfer"}, "lost in the transfer"),
        ("missed_destination", {"released_over_destination": False}, "released outside the destination"),
        ("missed_destination", {"released_over_destination": True}, "bounced out of the destination"),
    ],
)
def test_causes_first_that_holds(reason, kw, expected):
    assert expected in CAUSES
    assert cause(reason, notes(**kw), CONE, FORCE) == expected


def test_a_delivered_pick_has_no_cause():
    assert cause(None, notes(), CONE, FORCE) is None


@pytest.fixture(scope="module")
def analytic_run(tmp_path_factory):
    # The cell before issue 23 (straight tote, stock fingers), where this seed fails picks the test can name (402
    # did until issue 45's hand; 404 until issue 47's rigid totes asleep; 406 fails three: outside the friction
    # cone, the approach hit the target, closed beside it).
    overrides = ["scene.objects=6", "seed=406", "perception.proposer=analytic", "compute.perception_budget_s=1.0",
                 "robot.reflex.enabled=false",  # the pads' notes at every close, where no reflex cut one short
                 *STRAIGHT_TOTE]  # fmt: skip
    return run_episode(load_config(overrides=overrides), tmp_path_factory.mktemp("run"), record=True)


def test_every_executed_grasp_has_notes_and_every_failed_one_a_cause(analytic_run):
    picks = [p for p in analytic_run["picks"] if p["grasp"] is not None]
    assert picks
    for p in picks:
        f = p["forensics"]
        assert f is not None and len(f["fingers"]) == 2 and f["widths_mm"]
        assert (p["cause"] in CAUSES) == (p["outcome"] == "failure"), p
        used = {CHECKS[name] for name in GraspCheckConfig().use}  # mode drop: none of these failed
        assert p["check"] == "pass" or not used.intersection(p["check"].split("; ")), p["check"]


def test_the_pads_press_with_the_commanded_force(analytic_run):
    """Force-controlled grasp: the pads on a held part carry the commanded force, at the close and through the
    lift."""
    held = [p["forensics"] for p in analytic_run["picks"] if (p["forensics"] or {}).get("holds") == "target"]
    assert len(held) >= 3
    mean = [np.mean([x["force_n"] for x in f["fingers"]]) for f in held]
    assert np.median(mean) == pytest.approx(FORCE, rel=0.1)
    lift = [f["lift_force_n"] for f in held if f.get("lift_force_n")]  # 0: the part left the pads in the lift
    assert np.median(lift) == pytest.approx(FORCE, rel=0.25)  # the weaker pad, while the part hangs


def test_the_recording_draws_the_pads_and_names_each_cause(analytic_run):
    from rerun.chunk import RrdReader

    entities, texts = set(), []
    for chunk in RrdReader(analytic_run["recording"]).stream():
        entities.add(chunk.entity_path)
        if chunk.entity_path == "/picks":
            texts += [t for row in chunk.to_record_batch().column("TextLog:text").to_pylist() for t in row or []]
    assert "/world/pads" in entities
    failed = [p for p in analytic_run["picks"] if p["cause"]]
    assert failed, "the episode has no failed pick to name"
    attempt = {p["index"]: k for k, p in enumerate((p for p in analytic_run["picks"] if p["grasp"]), 1)}
    for p in failed:
        mine = f"attempt {attempt[p['index']]}:"
        assert any(t.startswith(mine) and f"cause: {p['cause']}" in t for t in texts), p["cause"]


def test_position_controlled_fingers_press_with_about_half_the_force(tmp_path):
    """Why the grasp is force-controlled: at the solver's old 50 iterations the position motors delivered far
    less than their rated force (a force that depends on the solver is not the hand's)."""
    overrides = ["scene.objects=4", "seed=402", "perception.proposer=analytic", "robot.gripper.grasp=position",
                 "robot.gripper.force_n=70",  # the hand's rating, where the old cell's motors fell short
                 "compute.perception_budget_s=1.0", "physics.solver_iterations=50"]  # fmt: skip
    report = run_episode(load_config(overrides=overrides), tmp_path, record=False)
    held = [p["forensics"] for p in report["picks"] if (p["forensics"] or {}).get("holds") == "target"]
    assert held
    assert np.median([np.mean([x["force_n"] for x in f["fingers"]]) for f in held]) < 0.8 * 70.0


def test_the_arm_senses_a_push_on_the_hand_through_its_joint_torques():
    """The guard's and the reflex's sensing: the external force at the TCP, from the motors' torques less the
    model's."""
    import pybullet as p

    from binpick.cell.workcell import Workcell

    biased = Workcell(load_config(overrides=["scene.objects=1", "seed=1"]))
    for _ in range(100):
        biased.robot.command(biased.q_observe, np.zeros(7))
        biased.world.step()
    bias = np.linalg.norm(biased.robot.external_force())  # the real estimate's pose-dependent 1-2 N
    assert 0.5 < bias < 1.5 * np.sqrt(3)
    biased.close()
    wc = Workcell(load_config(overrides=["scene.objects=1", "seed=1", "robot.force_bias_n=0"]))
    robot, c = wc.robot, wc.world.client
    for _ in range(100):
        robot.command(wc.q_observe, np.zeros(7))
        wc.world.step()
    assert np.linalg.norm(robot.external_force()) < 1.0
    for force in ([0.0, 0.0, 30.0], [20.0, 0.0, 0.0]):
        for _ in range(240):
            pos = c.getLinkState(robot.body, robot.tcp_link)[0]
            c.applyExternalForce(robot.body, robot.tcp_link, force, pos, p.WORLD_FRAME)
            robot.command(wc.q_observe, np.zeros(7))
            wc.world.step()
        assert robot.external_force() == pytest.approx(force, abs=1.0)

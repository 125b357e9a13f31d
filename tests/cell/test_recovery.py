"""The recovery ladder's senses (the pile's top and whether it moved, from depth alone) and its place in
the episode."""

from types import SimpleNamespace

import pytest
from _scenes import tote_view

from binpick.config import load_config
from binpick.perception import pile


def _view(boxes):
    return tote_view([(x, y, half, 0.0) for x, y, half in boxes])


def test_the_top_of_the_pile_is_found_in_depth_and_others_after_a_push_there():
    req = _view([(0.45, 0.05, [0.03, 0.03, 0.04]), (0.6, -0.08, [0.02, 0.02, 0.02])])
    top = pile.highest_point(req)
    assert top == pytest.approx([0.45, 0.05, 0.08], abs=0.01)
    second = pile.highest_point(req, avoid=[top[:2]])
    assert second == pytest.approx([0.6, -0.08, 0.04], abs=0.01)
    assert pile.highest_point(req, avoid=[top[:2], second[:2]]) is None  # nothing else above the floor


def test_the_height_at_a_point_is_the_pile_under_it_and_the_floor_beside_it():
    req = _view([(0.45, 0.05, [0.03, 0.03, 0.04])])
    assert pile.height_at(req, [0.45, 0.05]) == pytest.approx(0.08, abs=0.01)
    assert pile.height_at(req, [0.6, -0.1]) == pytest.approx(float(req.roi_min[2]), abs=1e-6)


def test_a_moved_box_changes_the_pile_and_the_same_view_does_not():
    before = _view([(0.45, 0.05, [0.03, 0.03, 0.04])])
    again = _view([(0.45, 0.05, [0.03, 0.03, 0.04])])
    moved = _view([(0.52, 0.05, [0.03, 0.03, 0.04])])
    assert pile.changed_area_m2(before, again, 0.005) == 0.0
    # The box's old and new footprints, 6 x 6 cm each where they do not overlap: about 2 x 42 cm2.
    assert 50e-4 < pile.changed_area_m2(before, moved, 0.005) < 120e-4


def test_without_recovery_an_episode_ends_at_the_first_empty_look_and_with_it_never_there(tmp_path):
    from binpick.experiments.runner import run_episode

    base = ["scene.objects=6", "scene.object_set=procedural", "seed=2", "perception.proposer=analytic"]
    plain = run_episode(load_config(overrides=[*base, "recovery.enabled=false"]), tmp_path / "plain", record=False)
    if plain["stop_reason"] != "no_grasp":
        pytest.skip("this seed's pile does not end at an empty look without recovery")
    ladder = run_episode(load_config(overrides=base), tmp_path / "ladder", record=True)
    assert ladder["stop_reason"] in ("source_empty", "stuck", "consecutive_failures")
    assert sum(r["count"] for r in ladder["recoveries"].values()) >= 1
    assert ladder["delivered"] >= plain["delivered"]
    assert ladder["empty_looks"] >= 1 and ladder["stop_reason"] != "no_grasp"


def test_a_push_that_moved_the_pile_owns_the_next_executed_pick_only():
    from binpick.cell.recovery import Ladder
    from binpick.observe.metrics import Recovery

    class Judge:  # judges every pick at once
        def when_judged(self, ev, record):
            record.next_pick = ev.outcome

    ladder = Ladder.__new__(Ladder)  # the bookkeeping alone, without a cell
    ladder.p = SimpleNamespace(referee=SimpleNamespace(judge=Judge()))
    push = Recovery(0, "disturb", "no_grasp", 0.0, 1.0, moved=True)
    ladder.awaiting = push
    ladder.picked_after_push(SimpleNamespace(outcome="success"))
    ladder.picked_after_push(SimpleNamespace(outcome="failure"))
    assert push.next_pick == "success" and ladder.awaiting is None


def test_a_drag_leans_its_fingertips_toward_the_wall_behind_the_part():
    import numpy as np

    from binpick.cell.recovery.drag import drag_rotations

    u = np.array([1.0, 1.0]) / np.sqrt(2)  # off a corner, along the diagonal
    rotations = list(drag_rotations(u))
    assert len(rotations) == 6
    for R in rotations:
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-5)
        approach = R[:, 2]
        assert approach[2] < -0.4 and approach[:2] @ u < -0.5  # down, and back toward the wall
    palm_along = rotations[2][:, 1]  # the palm along the drag: its wall end is raised
    assert abs(palm_along[:2] @ u) > 0.6 and palm_along[2] * np.sign(palm_along[:2] @ u) < -0.5

"""The shared grasp checks: what the depth image tells of a top-down grasp before anything moves."""

import numpy as np
import pytest

from binpick.config import GraspCheckConfig
from binpick.perception.checks import assess, screen
from binpick.perception.grasp import Grasp, top_down_rotation
from tests._scenes import tote_view

MU, MARGIN, CLEAR = 1.2, 10.0, 0.002


def grasp_at(x, y, z, width, opening=(0.0, 1.0)) -> Grasp:
    return Grasp(np.array([x, y, z]), top_down_rotation(opening), width, 1.0)


def verdict(boxes, grasp) -> str:
    req = tote_view(boxes)
    reasons, *_ = assess(req, [grasp], MU, MARGIN, CLEAR)
    return "; ".join(reasons[0])


def test_a_box_with_upright_sides_passes():
    # 4 cm tall, 3 cm across the jaw: pads 1.5 cm below its top on vertical faces.
    assert verdict([(0.5, 0.0, (0.03, 0.015, 0.02), 0.0)], grasp_at(0.5, 0.0, 0.025, 0.05)) == ""


def test_a_ridge_whose_sides_lean_45_degrees_is_outside_the_cone():
    # A square bar stood on its edge: both faces under the pads lean back 45 degrees, past mu 1.2 less 10 deg.
    ridge = (0.5, 0.0, (0.05, 0.02, 0.02), 0.0, np.pi / 4)
    top = 2 * 0.02 * np.sqrt(2)  # the diagonal stands upright
    assert verdict([ridge], grasp_at(0.5, 0.0, top - 0.012, 0.07)) == "outside the friction cone"


def test_a_tall_neighbour_under_a_finger_blocks_the_descent():
    part = (0.5, 0.0, (0.03, 0.012, 0.015), 0.0)
    neighbour = (0.5, 0.032, (0.03, 0.008, 0.03), 0.0)  # 6 cm tall, right where a finger goes down
    assert "fingers blocked on the way down" in verdict([part, neighbour], grasp_at(0.5, 0.0, 0.02, 0.04))


def test_a_grasp_over_nothing_or_too_shallow_is_refused():
    part = (0.5, 0.0, (0.03, 0.015, 0.02), 0.0)
    assert verdict([part], grasp_at(0.6, 0.1, 0.02, 0.05)) == "nothing between the pads"
    assert verdict([part], grasp_at(0.5, 0.0, 0.046, 0.05)) == "too shallow"


def test_a_tilted_approach_is_not_checked():
    req = tote_view([(0.5, 0.0, (0.03, 0.015, 0.02), 0.0)])
    g = grasp_at(0.6, 0.1, 0.02, 0.05)
    tilt = np.deg2rad(40)
    R = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    tilted = Grasp(g.position, R @ g.rotation, g.width_m, g.score)
    assert assess(req, [tilted], MU, MARGIN, CLEAR)[0] == [[]]


@pytest.mark.parametrize("mode", ["drop", "note", "none"])
def test_modes_drop_note_or_pass_everything(mode):
    req = tote_view([(0.5, 0.0, (0.03, 0.015, 0.02), 0.0)])
    good, bad = grasp_at(0.5, 0.0, 0.025, 0.05), grasp_at(0.6, 0.1, 0.02, 0.05)
    kept, failed = screen(req, [good, bad], GraspCheckConfig(mode=mode))
    if mode == "none":
        assert kept == [good, bad] and failed == {}
        return
    assert failed == {"nothing between the pads": 1}
    verdicts = [g.info["check"] for g in kept]
    assert verdicts == (["pass"] if mode == "drop" else ["pass", "nothing between the pads"])


def test_only_the_checks_in_use_drop_a_grasp_but_every_failure_is_noted():
    part = (0.5, 0.0, (0.03, 0.012, 0.015), 0.0)
    neighbour = (0.5, 0.032, (0.03, 0.008, 0.03), 0.0)
    req = tote_view([part, neighbour])
    g = grasp_at(0.5, 0.0, 0.02, 0.04)
    kept, _ = screen(req, [g], GraspCheckConfig(use=["between", "depth"]))
    assert kept[0].info["check"].startswith("fingers blocked")
    assert screen(req, [g], GraspCheckConfig(use=["fingers"]))[0] == []


def test_a_demoted_check_lowers_the_score_and_keeps_the_grasp():
    part = (0.5, 0.0, (0.03, 0.012, 0.015), 0.0)
    neighbour = (0.5, 0.032, (0.03, 0.008, 0.03), 0.0)
    req = tote_view([part, neighbour])
    blocked = grasp_at(0.5, 0.0, 0.02, 0.04)
    cfg = GraspCheckConfig(demote=["fingers", "cone"], demote_weight=0.4)
    kept, _ = screen(req, [blocked], cfg)
    assert kept[0].info["check"].startswith("fingers blocked") and "cone" not in kept[0].info["check"]
    assert kept[0].score == pytest.approx(0.6)
    upright = tote_view([(0.5, 0.0, (0.03, 0.015, 0.02), 0.0)])
    assert screen(upright, [grasp_at(0.5, 0.0, 0.025, 0.05)], cfg)[0][0].score == 1.0  # passes: kept as it was
    # A check in use drops the grasp instead; mode note measures and changes nothing.
    assert len(screen(req, [blocked], cfg.model_copy(update={"use": ["fingers"]}))[0]) == 0
    assert screen(req, [blocked], cfg.model_copy(update={"mode": "note"}))[0][0].score == 1.0


def test_a_palm_that_would_meet_the_wall_top_is_dropped_by_default():
    # 4 cm from the wall, opening toward it: the 20 cm palm reaches over the wall below its top.
    req = tote_view([(0.5, 0.13, (0.012, 0.015, 0.015), 0.0)])
    g = grasp_at(0.5, 0.13, 0.02, 0.04, opening=(0.0, 1.0))
    assert "palm meets a wall on the way down" in verdict([(0.5, 0.13, (0.012, 0.015, 0.015), 0.0)], g)
    assert screen(req, [g], GraspCheckConfig())[0] == []
    assert screen(req, [grasp_at(0.5, 0.13, 0.02, 0.04, opening=(1.0, 0.0))], GraspCheckConfig())[0] != []


def test_the_camera_side_near_a_wall_is_marked_for_the_planner():
    # Opening along the wall, 4 cm from it: the camera hangs over the wall on the grasp's +x side only.
    req = tote_view([(0.5, 0.13, (0.012, 0.025, 0.015), 0.0)])
    kept, failed = screen(req, [grasp_at(0.5, 0.13, 0.02, 0.045, opening=(1.0, 0.0))], GraspCheckConfig())
    assert failed == {} and kept[0].info["camera_blocked"] == [1]


def test_the_preshape_centres_a_grasp_on_the_part_and_opens_just_wider():
    from binpick.perception.preshape import preshape

    req = tote_view([(0.5, 0.0, (0.03, 0.015, 0.02), 0.0)])  # 30 mm across the closing line (y)
    off = grasp_at(0.5, 0.009, 0.025, 0.06)  # 9 mm off the part's middle: one finger would meet it first
    (g,) = preshape(req, [off])
    assert abs(g.position[1]) <= 0.003 and g.position[0] == pytest.approx(0.5)  # within a 3 mm cell of the middle
    assert 0.027 <= g.width_m <= 0.036 and g.info["preshape_mm"][1] == pytest.approx(g.width_m * 1000, abs=0.1)
    (far,) = preshape(req, [grasp_at(0.6, 0.1, 0.02, 0.05)])  # nothing at its centre: left as it was
    assert np.allclose(far.position, [0.6, 0.1, 0.02]) and far.width_m == 0.05


def test_the_first_contact_is_where_the_hand_first_meets_what_the_image_shows():
    """The gentle descent starts above it (motion.contact_from "surface"): the part's top between the fingers,
    or a taller neighbour under a finger's path; a tilted grasp has none."""
    part = (0.5, 0.0, (0.03, 0.015, 0.02), 0.0)  # 4 cm tall
    grasp = grasp_at(0.5, 0.0, 0.025, 0.05)
    req = tote_view([part])
    tip = 0.025 - req.hand.finger_below_tcp_m
    (alone,) = assess(req, [grasp], MU, MARGIN, CLEAR)[2]
    assert alone == pytest.approx(0.04 - tip, abs=0.004)
    neighbour = (0.5, 0.032, (0.03, 0.008, 0.03), 0.0)  # 6 cm tall, under a finger
    (beside,) = assess(tote_view([part, neighbour]), [grasp], MU, MARGIN, CLEAR)[2]
    assert beside == pytest.approx(0.06 - tip, abs=0.004)
    tilt = np.deg2rad(40)
    R = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    tilted = Grasp(grasp.position, R @ grasp.rotation, grasp.width_m, grasp.score)
    assert assess(req, [tilted], MU, MARGIN, CLEAR)[2] == [None]
    kept, _ = screen(req, [grasp], GraspCheckConfig())
    assert kept[0].info["first_contact_m"] == pytest.approx(alone, abs=1e-4)

"""Grasps turned to close along the wall beside them (perception/along_walls.py)."""

import numpy as np
import pytest

from binpick.config import GraspCheckConfig
from binpick.perception import pipeline
from binpick.perception.along_walls import along_walls
from binpick.perception.checks import screen
from binpick.perception.grasp import Grasp, top_down_rotation
from tests._scenes import tote_view


def test_a_grasp_across_the_wall_gets_a_copy_along_it_that_passes_the_checks():
    # A 2.4 x 3 cm part 4 cm from the +y wall, grasped across the wall: the palm's 20 cm length meets the wall's top.
    req = tote_view([(0.5, 0.13, (0.012, 0.015, 0.015), 0.0)])
    across = Grasp(np.array([0.5, 0.13, 0.02]), top_down_rotation((0.0, 1.0)), 0.03, 0.8)
    assert screen(req, [across], GraspCheckConfig())[0] == []
    (turned,) = along_walls(req, [across])
    assert abs(turned.rotation[0, 1]) == pytest.approx(1.0)  # opening along x, the wall's direction
    assert turned.width_m == pytest.approx(0.024, abs=0.004)  # re-measured along the new closing line
    assert turned.score < across.score and turned.info["turned"] == "along the wall"
    assert screen(req, [turned], GraspCheckConfig())[0] != []


def test_grasps_in_the_open_or_already_along_the_wall_get_no_copy():
    req = tote_view([(0.5, 0.13, (0.012, 0.015, 0.015), 0.0), (0.5, 0.0, (0.012, 0.015, 0.015), 0.0)])
    middle = Grasp(np.array([0.5, 0.0, 0.02]), top_down_rotation((0.0, 1.0)), 0.03, 0.8)
    along = Grasp(np.array([0.5, 0.13, 0.02]), top_down_rotation((1.0, 0.0)), 0.024, 0.8)
    assert along_walls(req, [middle, along]) == []


def test_the_pipeline_adds_the_copies_only_where_configured():
    req = tote_view([(0.5, 0.13, (0.012, 0.015, 0.015), 0.0)])
    across = Grasp(np.array([0.5, 0.13, 0.02]), top_down_rotation((0.0, 1.0)), 0.03, 0.8, (100.0, 100.0))

    def proposer(_):
        return [across]

    perception = type("P", (), {"rerank": "none", "centre_weight": 0.0, "width_weight": 0.0})()
    assert pipeline.propose(req, proposer, perception, GraspCheckConfig()).grasps == []
    kept = pipeline.propose(req, proposer, perception, GraspCheckConfig(along_walls=True)).grasps
    assert len(kept) == 1 and kept[0].info["turned"] == "along the wall"

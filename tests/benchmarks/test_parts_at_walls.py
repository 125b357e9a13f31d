"""Issue 49's cause table: how a part's grasps and the stage that dropped it are named."""

from types import SimpleNamespace

import numpy as np

from benchmarks.diagnostics.parts_at_walls import GRASPS, STAGES, grasp_class, stage_of_part, table


def _g(opening, lean=0.0, nudges=False):
    return SimpleNamespace(opening=np.array(opening, dtype=float), lean_rad=lean, nudges=nudges)


def test_grasps_are_named_by_the_best_kind_that_exists():
    across_x, along_x = _g([1.0, 0.0, 0.0]), _g([0.0, 1.0, 0.0])
    assert grasp_class([along_x, across_x], axis=0) == GRASPS[0]  # a wall normal to x: opening along x is across it
    assert grasp_class([along_x], axis=0) == GRASPS[1]
    assert grasp_class([_g([1.0, 0.0, 0.0], lean=0.52)], axis=0) == GRASPS[2]
    assert grasp_class([_g([1.0, 0.0, 0.0], nudges=True)], axis=0) == GRASPS[3]  # a nudge is not a clear grasp
    assert grasp_class([], axis=1) == GRASPS[3]


def test_the_stage_is_the_first_that_kept_nothing_on_the_part():
    assert stage_of_part(7, {"raw": [3], "screened": [3], "candidates": [3]}) == STAGES[0]
    assert stage_of_part(7, {"raw": [7], "screened": [], "candidates": []}) == STAGES[1]
    assert stage_of_part(7, {"raw": [7], "screened": [7], "candidates": []}) == STAGES[2]
    assert stage_of_part(7, {"raw": [7], "screened": [7], "candidates": [7, 3]}) == STAGES[3]


def test_the_table_counts_parts_by_place_and_column():
    rows = [{"place": "wall", "grasps": GRASPS[2]}, {"place": "wall", "grasps": GRASPS[2]},
            {"place": "corner", "grasps": GRASPS[3]}]  # fmt: skip
    lines = table(rows, "grasps", GRASPS)
    assert lines[2] == "| corner | 0 | 0 | 0 | 1 | 1 |"
    assert lines[3] == "| wall | 0 | 0 | 2 | 0 | 2 |"
    assert lines[-1] == "| all | 0 | 0 | 2 | 1 | 3 |"

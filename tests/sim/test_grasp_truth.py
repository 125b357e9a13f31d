"""Ground-truth grasps from the simulator's geometry: antipodal, within the stroke, collision free."""

import numpy as np
import pybullet as p
import pytest

from binpick.config import Config
from binpick.sim.grasp_truth import MU_GRID, GraspLabeller
from binpick.sim.world import World


@pytest.fixture
def world():
    cfg = Config()
    w = World(cfg.physics)
    tote = w.add_tote(cfg.source)
    yield w, tote
    w.close()


def _box(world, half, pos, yaw=0.0):
    c = world.client
    col = c.createCollisionShape(p.GEOM_BOX, halfExtents=half)
    return c.createMultiBody(0.1, col, basePosition=pos, baseOrientation=p.getQuaternionFromEuler([0, 0, yaw]))


def test_a_lone_box_is_grasped_across_its_narrow_side(world):
    w, tote = world
    body = _box(w, [0.02, 0.05, 0.03], [0.52, 0.0, 0.03])
    w.step(60)
    grasps = GraspLabeller(w.client).label([body], [tote.body], np.random.default_rng(0))
    assert grasps, "a 4 cm wide box must be graspable"
    for g in grasps:
        # Closing on the two long faces (the 10 cm side does not fit), within the widest cone, mu = 1.
        assert abs(g.opening[0]) >= np.cos(np.pi / 4) - 1e-6
        assert g.width_m == pytest.approx(0.04 / abs(g.opening[0]), abs=0.002)
        # Flat faces: the cone needs mu >= tan of the closing line's angle to the normal (within 11 degrees).
        angle = np.arccos(abs(g.opening[0]))
        assert g.mu == MU_GRID[MU_GRID >= np.tan(angle) - 1e-9][0]
        assert g.score == pytest.approx(1.1 - g.mu)
        assert g.opening_m >= g.width_m + 0.015
        assert 0.03 < g.center[2] < 0.06 - 0.005  # below the top, pads overlapping it


def test_a_neighbour_in_the_fingers_path_makes_those_grasps_nudges(world):
    """A finger landing on a neighbour (a loose part, here a thin plate) must push it aside: the grasp is kept as a
    nudge, ranked below every clear one; the tote is never nudged."""
    w, tote = world
    body = _box(w, [0.02, 0.02, 0.03], [0.52, 0.0, 0.03])
    free = GraspLabeller(w.client).label([body], [tote.body], np.random.default_rng(0))
    along_x = [g for g in free if abs(g.opening[0]) > 0.95]
    assert along_x
    wall = _box(w, [0.005, 0.05, 0.04], [0.52 + 0.02 + 0.012, 0.0, 0.04])  # 7 mm from the +x face
    blocked = GraspLabeller(w.client).label([body, wall], [tote.body], np.random.default_rng(0))
    along = [g for g in blocked if g.body == body and abs(g.opening[0]) > 0.95]
    assert along and all(g.nudges and g.score < 0 for g in along)
    across = [g for g in blocked if g.body == body and abs(g.opening[1]) > 0.95 and not g.nudges]
    assert across  # across y is still free
    assert min(g.score for g in across) > max(g.score for g in along)
    fixed = GraspLabeller(w.client).label([body], [tote.body, wall], np.random.default_rng(0))
    assert not [g for g in fixed if abs(g.opening[0]) > 0.95]  # the same plate as part of the tote: no nudge


def test_an_object_with_another_resting_on_it_is_labelled_where_the_hand_fits(world):
    """Trials showed grasps on parts that others rest on holding as often as any, so they are labelled too: a
    wide low box under a small one, gripped across its ends, clear of the box on top."""
    w, tote = world
    low = _box(w, [0.025, 0.07, 0.02], [0.52, 0.0, 0.02])
    top = _box(w, [0.015, 0.015, 0.015], [0.52, 0.0, 0.056])
    w.step(120)
    grasps = GraspLabeller(w.client).label([low, top], [tote.body], np.random.default_rng(0))
    assert {g.body for g in grasps} == {low, top}


def test_contexts_from_geometry_while_the_pile_sleeps(world):
    """A box under another is pinned, the one on top only touches, one against a wall leans on it: read from
    the shapes, since a sleeping pile keeps no contact points."""
    from binpick.sim.grasp_truth import contexts

    w, tote = world
    cx, cy = tote.center[:2]
    low = _box(w, [0.04, 0.04, 0.02], [cx, cy, 0.02])
    high = _box(w, [0.02, 0.02, 0.02], [cx, cy, 0.061])
    edge = tote.half_inner[0] - 0.03  # near the +x wall at the floor, inside the slope
    side = _box(w, [0.01, 0.05, 0.01], [cx + edge, cy, 0.011])
    w.step(480)
    w.client.performCollisionDetection()
    ctx = {c.body: c for c in contexts(w.client, [low, high, side], tote.bodies)}
    assert ctx[low].pinned and ctx[low].touching and not ctx[high].pinned and ctx[high].touching
    assert not ctx[side].touching and ctx[side].shape == "flat" and ctx[low].shape == "compact"


def test_a_box_against_a_wall_has_only_leaning_grasps(world):
    """Against the tote's +y wall a level hand fits neither way (a finger between box and wall, or the palm on
    the wall below the rim); leaning about the opening axis, the palm swings back over the tote and it fits.
    Leaning adds grasps only where no level one fits, and draws nothing from the generator."""
    from binpick.description.hand import HandGeometry
    from binpick.description.hardware import GripperConfig

    w, tote = world
    body = _box(w, [0.02, 0.02, 0.03], [0.52, 0.158, 0.03])
    w.step(120)
    hand = HandGeometry.of(GripperConfig())  # the default long fingers
    level = GraspLabeller(w.client, hand).label([body], [tote.body], np.random.default_rng(0))
    leaning = GraspLabeller(w.client, hand)
    both = leaning.label([body], [tote.body], np.random.default_rng(0), leans=np.deg2rad([30, 50]))
    assert level == []
    assert both and all(abs(g.lean_rad) > 0.4 for g in both)
    assert all(abs(g.opening[0]) > 0.9 for g in both)  # the fingers close along the wall
    # The palm leans away from the wall: the hand's back points to -y.
    for g in both:
        up = np.cos(g.lean_rad) * np.array([0, 0, 1.0]) + np.sin(g.lean_rad) * np.cross(g.opening, [0, 0, 1.0])
        assert up[1] < 0

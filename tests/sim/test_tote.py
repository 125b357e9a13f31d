"""The tote's shape: what the world builds is what the checks and the pile's heights assume, and the cell
an integrator would build (sloped walls, corner inserts, long fingers) still starts and sees an empty tote as
empty."""

import numpy as np
import pytest

from binpick.config import GraspCheckConfig, ToteConfig, load_config
from binpick.core.errors import BinpickError
from binpick.description.hand import HandGeometry
from binpick.description.tote import ToteShape
from binpick.perception import pile
from binpick.perception.checks import assess, screen
from binpick.perception.grasp import Grasp, top_down_rotation
from binpick.sim.fingers import bar_mass_kg
from binpick.sim.world import World
from tests._scenes import tote_view

SHAPED = {"wall_slope_deg": 15.0, "corner_m": 0.06, "fillet_m": 0.02}


def test_the_surface_the_checks_assume_is_the_one_the_world_built():
    from binpick.config import PhysicsConfig

    cfg = ToteConfig(center_m=(0.5, 0.0, 0.0), inner_size_m=(0.44, 0.34, 0.15), **SHAPED)
    world = World(PhysicsConfig())
    try:
        world.add_tote(cfg)
        rng = np.random.default_rng(0)
        xy = rng.uniform(-1, 1, (400, 2)) * [0.215, 0.165]
        rays = world.client.rayTestBatch([[0.5 + x, y, 0.4] for x, y in xy], [[0.5 + x, y, -0.01] for x, y in xy])
        hit = np.array([r[3][2] for r in rays])
    finally:
        world.close()
    expected = ToteShape.of(cfg).surface_z(xy)
    # Within 2 mm (a plate's face meets its neighbour's edge), except at the rim's own corners.
    assert np.percentile(np.abs(hit - expected), 98) < 0.002
    assert hit.max() <= 0.151 and np.mean(hit > 0.001) > 0.2  # the slopes and plates are there


def test_a_straight_tote_is_the_five_boxes_it_always_was():
    shape = ToteShape((0.22, 0.17), 0.15)
    pieces = shape.pieces()
    assert shape.straight and shape.floor == shape.rim and len(pieces) == 5
    assert all(p.quaternion == (0.0, 0.0, 0.0, 1.0) for p in pieces)
    assert shape.volume_m3() == pytest.approx(0.44 * 0.34 * 0.15)


def test_sloped_walls_and_inserts_take_volume_and_floor():
    straight = ToteShape((0.22, 0.17), 0.15)
    shaped = ToteShape((0.22, 0.17), 0.15, slope_deg=15, corner_m=0.06)
    assert shaped.floor[0] == pytest.approx(0.22 - 0.15 * np.tan(np.radians(15)))
    assert 0.6 * straight.volume_m3() < shaped.volume_m3() < 0.85 * straight.volume_m3()


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"wall_slope_deg": 40}, "less than or equal to 30"),
        ({"inner_size_m": (0.2, 0.2, 0.3), "wall_slope_deg": 20}, "must be at least 10 cm"),
        ({"corner_m": 0.12, "fillet_m": 0.06, "wall_slope_deg": 15}, "corner_m plus fillet_m"),
    ],
)
def test_a_tote_that_cannot_be_built_is_refused_in_one_line(settings, message):
    overrides = [f"source.{k}={list(v) if isinstance(v, tuple) else v}" for k, v in settings.items()]
    with pytest.raises(BinpickError, match=message) as err:
        load_config(overrides=overrides)
    assert "\n" not in str(err.value)


def test_an_empty_shaped_tote_looks_empty_and_its_slopes_are_no_parts():
    req = tote_view([], **SHAPED)
    h, lo = pile.heights(req)
    assert pile.empty(h, float(lo[2]))
    req = tote_view([(0.5, 0.0, (0.03, 0.02, 0.02), 0.0)], **SHAPED)
    h, lo = pile.heights(req)
    assert not pile.empty(h, float(lo[2]))


def test_the_palm_meeting_a_sloped_wall_is_a_wall_where_a_straight_tote_has_room():
    # 17 cm from the middle, opening along the wall: the palm's side stands 20 mm further out, past the
    # sloped wall at the palm's height (19.4 cm) but inside a straight tote's (22 cm).
    part = (0.67, 0.0, (0.008, 0.012, 0.012), 0.0)
    g = Grasp(np.array([0.67, 0.0, 0.012]), top_down_rotation((0.0, 1.0)), 0.035, 1.0)
    shaped = tote_view([part], wall_slope_deg=15.0)
    assert "palm meets a wall on the way down" in assess(shaped, [g], 1.2, 10.0, 0.002)[0][0]
    assert screen(shaped, [g], GraspCheckConfig())[0] == []
    straight = tote_view([part])
    assert "palm meets a wall on the way down" not in assess(straight, [g], 1.2, 10.0, 0.002)[0][0]


def test_long_fingers_carry_the_tcp_and_the_hand_geometry_further_from_the_palm():
    from binpick.cell.workcell import Workcell

    tcp_to_hand = {}
    for fingers in ("franka", "long"):
        cfg = load_config(overrides=["scene.objects=1", f"robot.gripper.fingers={fingers}"])
        wc = Workcell(cfg)
        try:
            robot = wc.robot
            hand = np.asarray(robot.link_pose(robot.links["panda_hand"])[0])
            tcp_to_hand[fingers] = float(np.linalg.norm(np.asarray(robot.tcp_pose()[0]) - hand))
            mass = wc.world.client.getDynamicsInfo(robot.body, robot.links["panda_leftfinger"])[0]
            geometry = HandGeometry.of(cfg.robot.gripper)
        finally:
            wc.close()
        extra = cfg.robot.gripper.extension_m
        assert mass == pytest.approx(0.1 + (bar_mass_kg(extra) if extra else 0.0))
        assert geometry.palm_above_tcp_m == pytest.approx(0.039 + extra)
    assert tcp_to_hand["long"] - tcp_to_hand["franka"] == pytest.approx(0.04, abs=1e-4)
    assert bar_mass_kg(0.04) == pytest.approx(0.027)


def test_flying_pixels_are_no_part_and_a_part_is():
    floor = 0.0
    h = np.zeros((160, 127), np.float32)
    h[10, 20] = h[40, 50] = h[41, 51] = 0.05  # single cells and a pair, as the sensor's edge noise makes
    assert pile.empty(h, floor, min_cells=pile.EMPTY_MIN_CELLS)
    assert not pile.empty(h, floor)  # the check before issue 38: any cell
    h[80:82, 60:64] = 0.012  # 8 cells 12 mm proud: the smallest patch a lone part made
    assert not pile.empty(h, floor, min_cells=pile.EMPTY_MIN_CELLS)


def test_the_cells_own_frames_of_the_empty_tote_tell_it_empty_where_the_designed_floor_does_not():
    """Seed 401 (a tuning seed): its hand-eye calibration error puts a corner insert's edge over the floor the
    tote's design expects, so every frame of the empty tote showed parts to the floor check and the cell
    looked on until it was stuck (benchmarks/empty_tote.py). Its own frames of the empty tote, taken before
    the pile, know that edge; a part left in the same corner still shows."""
    from binpick.cell.sensing import commissioned_heights, perception_request
    from binpick.cell.workcell import Workcell

    cfg = load_config(overrides=["scene.objects=1", "scene.object_set=random_test"])
    cfg.seed = 401
    wc = Workcell(cfg, commission=True)
    try:
        reference = commissioned_heights(wc)
        part = wc.objects[0].body
        wc.world.client.resetBasePositionAndOrientation(part, [5.0, 5.0, 0.1], [0, 0, 0, 1])
        wc.reset_arm(wc.q_observe)
        h, lo = pile.heights(perception_request(wc, wc.render(rng=wc.camera_rng), 1))
        assert not pile.empty(h, float(lo[2]), min_cells=pile.EMPTY_MIN_CELLS)  # the floor check's misreading
        assert pile.empty(h, float(lo[2]), reference, pile.EMPTY_MIN_CELLS)
        lo_xy = wc.source.center[:2] - wc.source.shape.floor + 0.07  # beside the -x -y corner's insert
        wc.world.client.resetBasePositionAndOrientation(part, [*lo_xy, 0.03], [0, 0, 0, 1])
        wc.world.step(int(1.0 / wc.world.dt))
        h, lo = pile.heights(perception_request(wc, wc.render(rng=wc.camera_rng), 1))
        assert not pile.empty(h, float(lo[2]), reference, pile.EMPTY_MIN_CELLS)
    finally:
        wc.close()

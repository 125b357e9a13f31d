import numpy as np
import pytest

from binpick.config import PhysicsConfig, RobotConfig
from binpick.core.geometry import pose_matrix
from binpick.planning.kinematics import Chain, solve_ik
from binpick.planning.motion import Limits, plan
from binpick.sim.fingers import robot_urdf

CFG = RobotConfig()
CHAIN = Chain.from_urdf(robot_urdf(CFG), CFG.tcp_link, CFG.arm_joints)
LIMITS = Limits(np.array(CFG.max_velocity), np.array(CFG.max_acceleration), np.array(CFG.max_jerk))


def test_fk_matches_pybullet():
    from binpick.sim.robot import Panda
    from binpick.sim.world import World

    world = World(PhysicsConfig())
    robot = Panda(world, CFG)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q = rng.uniform(CHAIN.lower, CHAIN.upper)
        for j, qj in zip(robot.arm, q):
            world.client.resetJointState(robot.body, j, qj)
        np.testing.assert_allclose(CHAIN.fk(q), pose_matrix(*robot.tcp_pose()), atol=1e-6)
    world.close()


def test_ik_reaches_poses_within_joint_limits():
    rng = np.random.default_rng(2)
    home = np.array(CFG.home_q)
    solved = 0
    for _ in range(20):
        q_true = np.clip(home + rng.normal(0, 0.4, 7), CHAIN.lower, CHAIN.upper)
        target = CHAIN.fk(q_true)
        q = solve_ik(CHAIN, target, home, rng, rest_q=home)
        if q is None:
            continue
        solved += 1
        assert np.all(q >= CHAIN.lower) and np.all(q <= CHAIN.upper)
        T = CHAIN.fk(q)
        assert np.linalg.norm(T[:3, 3] - target[:3, 3]) < 0.002
    assert solved >= 18


def test_ik_refuses_an_unreachable_pose():
    target = np.eye(4)
    target[:3, 3] = [1.5, 0.0, 0.3]
    assert solve_ik(CHAIN, target, np.array(CFG.home_q), np.random.default_rng(0)) is None


def _check_limits(seg, limits, dt=1e-3):
    t = np.arange(0, seg.duration_s, dt)
    pos, vel, acc = (np.array(x) for x in zip(*(seg.at(ti) for ti in t)))
    jerk = np.diff(acc, axis=0) / dt
    tol = 1e-6
    assert np.all(np.abs(vel) <= limits.velocity + tol)
    assert np.all(np.abs(acc) <= limits.acceleration + tol)
    # Finite differences of a piecewise-constant jerk overshoot only at switching instants.
    assert np.all(np.percentile(np.abs(jerk), 99, axis=0) <= limits.jerk * 1.001)
    assert np.all(pos >= CHAIN.lower - tol) and np.all(pos <= CHAIN.upper + tol)


@pytest.mark.parametrize("frac", [1.0, 0.3])
def test_trajectories_respect_velocity_acceleration_jerk(frac):
    rng = np.random.default_rng(3)
    limits = LIMITS.scaled(frac)
    for _ in range(5):
        q0 = rng.uniform(CHAIN.lower + 0.3, CHAIN.upper - 0.3)
        q1 = rng.uniform(CHAIN.lower + 0.3, CHAIN.upper - 0.3)
        seg = plan(q0, q1, limits)
        np.testing.assert_allclose(seg.at(seg.duration_s)[0], q1, atol=1e-6)  # targets are snapped to 2**-20
        _check_limits(seg, limits)


def test_slower_speed_takes_longer():
    q0, q1 = np.array(CFG.home_q), np.array(CFG.home_q) + 0.5
    # Jerk-limited moves stretch by between 2 ** (1/3) and 2 when every limit halves.
    assert plan(q0, q1, LIMITS.scaled(0.5)).duration_s > plan(q0, q1, LIMITS).duration_s * 2 ** (1 / 3)


def test_replanning_from_a_moving_state_respects_limits():
    q0, q1 = np.array(CFG.home_q), np.array(CFG.home_q) + 0.6
    first = plan(q0, q1, LIMITS)
    pos, vel, acc = first.at(first.duration_s / 3)
    again = plan(pos, q1 - 0.2, LIMITS, dq0=vel, ddq0=acc)
    np.testing.assert_allclose(again.at(0.0)[1], vel, atol=1e-6)  # ruckig's inputs are snapped to 2**-20
    _check_limits(again, LIMITS)


def test_retimed_motion_from_a_moving_state_is_continuous_and_within_limits():
    """Re-planning mid-motion (as re-perception during the approach will) starts from the current position,
    velocity and acceleration, and keeps every joint inside its velocity and acceleration limits."""
    from binpick.planning.motion import Limits, plan

    lim = Limits(np.full(7, 2.0), np.full(7, 10.0), np.full(7, 5000.0))
    first = plan(np.zeros(7), np.full(7, 0.8), lim)
    q, dq, ddq = first.at(0.4 * first.duration_s)
    assert np.abs(dq).max() > 0.1  # really moving
    target = np.full(7, 0.8) + np.linspace(-0.1, 0.1, 7)
    second = plan(q, target, lim, dq0=dq, ddq0=ddq)
    q0, dq0, ddq0 = second.at(0.0)
    assert np.allclose(q0, q) and np.allclose(dq0, dq) and np.allclose(ddq0, ddq, atol=1e-6)
    _, qs, dqs, ddqs = second.sample(1e-3)
    assert np.abs(dqs).max() <= 2.0 + 1e-6 and np.abs(ddqs).max() <= 10.0 + 1e-6
    assert np.allclose(qs[-1], target, atol=1e-6) and np.allclose(dqs[-1], 0, atol=1e-6)


def test_release_spots_cycle_over_the_destination_floor_inside_its_walls():
    from types import SimpleNamespace

    from binpick.cell.planner import RELEASE_WALL_M, Planner
    from binpick.config import load_config
    from binpick.sim.world import Tote

    cfg = load_config(overrides=["motion.release_spread=1.0"])
    dest = Tote(-1, cfg.destination)
    planner = Planner(SimpleNamespace(cfg=cfg, destination=dest))
    spots = []
    for _ in range(10):
        spots.append(planner.release_point())
        planner.releases += 1
    spots = np.array(spots)
    assert spots[0] == pytest.approx(dest.center + [0, 0, cfg.motion.release_height_m])
    assert spots[9] == pytest.approx(spots[0])  # nine spots, then round again
    assert len({tuple(np.round(s, 4)) for s in spots[:9]}) == 9
    assert np.all(np.abs(spots[:, :2] - dest.center[:2]) <= dest.half_inner - RELEASE_WALL_M + 1e-9)
    assert np.all(spots[:, 2] == pytest.approx(dest.center[2] + cfg.motion.release_height_m))
    planner.cfg = load_config(overrides=["motion.release_spread=0"])
    assert planner.release_point() == pytest.approx(spots[0])  # spread 0: always the centre


def test_a_straight_lift_keeps_the_tcp_on_its_line_and_ends_at_rest():
    from binpick.cell.planner import Planner
    from binpick.cell.workcell import Workcell
    from binpick.config import load_config
    from binpick.perception.grasp import top_down_rotation

    wc = Workcell(load_config(overrides=["scene.objects=1", "motion.straight_moves=true"]))
    try:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = top_down_rotation((1.0, 0.0)), [0.45, 0.0, 0.03]
        q0 = wc.ik(T, wc.q_observe)
        T1 = T.copy()
        T1[2, 3] += 0.25
        planner = Planner(wc)
        path = planner.straight(q0, T, T1, planner.limits_lift)
        tcp = np.array([wc.fk(q)[:3, 3] for q, _ in path])
        assert np.max(np.linalg.norm(tcp[:, :2] - T[:2, 3], axis=1)) < 0.003
        assert tcp[-1] == pytest.approx(T1[:3, 3], abs=0.003)
        assert np.all(np.diff(tcp[:, 2]) > 0)  # upward all the way
        assert np.all(path[-1][1] == 0) and np.any(path[0][1] != 0)  # through the waypoints at speed, then rest
    finally:
        wc.close()


def test_a_target_velocity_at_its_limit_plans_after_snapping():
    """A leg that ends at full speed: snapping its target velocity to the grid must not push it past the limit."""
    v = np.full(7, 2.175)
    limits = Limits(v, np.full(7, 15.0), np.full(7, 7500.0))
    seg = plan(np.zeros(7), np.ones(7), limits, dq1=v * (1 + 1e-9))
    assert seg.duration_s > 0 and np.all(np.abs(seg.at(seg.duration_s)[1]) <= v + 1e-9)


def test_a_lower_release_clears_the_rim_by_the_most_the_part_can_hang():
    from types import SimpleNamespace

    from binpick.cell.planner import Planner
    from binpick.config import load_config
    from binpick.sim.world import Tote

    cfg = load_config(overrides=["motion.release_clearance_m=0.03"])
    planner = Planner(SimpleNamespace(cfg=cfg, destination=Tote(-1, cfg.destination), source=Tote(-1, cfg.source)))
    rim = cfg.destination.inner_size_m[2]
    assert planner.release_height(0.02) == pytest.approx(rim + 0.03 + 0.02)  # a part picked off the floor
    assert planner.release_height(0.2) == cfg.motion.release_height_m  # one off the top of a heap: no lower
    assert planner.release_height(None) == cfg.motion.release_height_m
    planner.cfg = load_config()
    assert planner.release_height(0.02) == cfg.motion.release_height_m  # off by default


def test_the_lift_leans_toward_the_source_centre_and_never_past_it():
    from types import SimpleNamespace

    from binpick.cell.planner import Planner
    from binpick.config import load_config
    from binpick.sim.world import Tote

    cfg = load_config()
    source = Tote(-1, cfg.source)
    planner = Planner(SimpleNamespace(cfg=cfg, destination=Tote(-1, cfg.destination), source=source))
    c = source.center
    near_wall = c + [0.0, source.half_inner[1] - 0.03, 0.05]
    by = planner.lift_by(near_wall)
    assert by[2] == cfg.motion.lift_m
    assert by[:2] == pytest.approx([0.0, -cfg.motion.lift_inward_m])  # away from the +y wall
    assert planner.lift_by(c + [0.02, 0.0, 0.05])[:2] == pytest.approx([-0.02, 0.0])  # to the centre, not past
    assert np.all(planner.lift_by(c)[:2] == 0.0)
    planner.cfg = load_config(overrides=["motion.lift_inward_m=0"])
    assert np.all(planner.lift_by(near_wall)[:2] == 0.0)


def test_a_gentle_transfer_keeps_the_top_speed_and_brakes_within_its_scaled_limits():
    fast = Limits.of(RobotConfig())
    gentle = fast.gentle(0.4)
    assert np.array_equal(gentle.velocity, fast.velocity)
    assert np.allclose(gentle.acceleration, 0.4 * fast.acceleration) and np.allclose(gentle.jerk, 0.4 * fast.jerk)
    q0, q1 = np.zeros(7), np.full(7, 0.8)
    seg_fast, seg_gentle = plan(q0, q1, fast), plan(q0, q1, gentle)
    assert seg_gentle.duration_s > seg_fast.duration_s
    ts = np.linspace(0.0, seg_gentle.duration_s, 200)
    acc = np.array([seg_gentle.at(t)[2] for t in ts])
    assert np.all(np.abs(acc) <= gentle.acceleration + 1e-6)


def test_the_lift_has_its_own_speed_fraction_and_follows_the_descent_without_one():
    from binpick.cell.motion import MotionConfig, MotionLimits

    same = MotionLimits.of(CFG, MotionConfig(approach_speed_frac=0.5, lift_speed_frac=None))
    assert np.array_equal(same.lift.acceleration, same.slow.acceleration)
    own = MotionLimits.of(CFG, MotionConfig(approach_speed_frac=0.5, lift_speed_frac=0.3))
    assert np.allclose(own.lift.velocity, LIMITS.velocity * 0.3) and np.allclose(own.lift.jerk, LIMITS.jerk * 0.3)
    assert np.allclose(own.slow.acceleration, LIMITS.acceleration * 0.5)
    q0, q1 = np.array(CFG.home_q), np.array(CFG.home_q) + 0.2
    assert plan(q0, q1, own.lift).duration_s > plan(q0, q1, own.slow).duration_s


def test_a_lift_that_speeds_up_above_the_pile_rises_all_the_way_and_is_quicker():
    from binpick.cell.legs import out_legs
    from binpick.cell.motion import MotionLimits
    from binpick.cell.planner import Planner
    from binpick.cell.workcell import Workcell
    from binpick.config import load_config
    from binpick.perception.grasp import Grasp, top_down_rotation
    from binpick.planning.motion import plan_legs

    cfg = load_config(overrides=["scene.objects=1", "motion.lift_slow_m=0.05"])
    wc = Workcell(cfg)
    try:
        moves = MotionLimits.of(cfg.robot, cfg.motion)
        planner = Planner(wc, None, moves)
        chosen = planner.plan([(Grasp(wc.source.center + [0.0, 0.0, 0.03], top_down_rotation((1.0, 0.0)), 0.05, 1.0),
                                None)])  # fmt: skip
        assert chosen.q_out is not None and wc.fk(chosen.q_out)[2, 3] == pytest.approx(0.08, abs=0.002)
        segments, _ = plan_legs(chosen.q_grasp, out_legs(moves, planner, chosen))
        z = [wc.fk(seg.at(t)[0])[2, 3] for seg in segments for t in np.linspace(0, seg.duration_s, 40)]
        assert np.all(np.diff(z) > -1e-4)  # never back down into the pile
        assert sum(s.duration_s for s in segments) < plan(chosen.q_grasp, chosen.q_lift, moves.lift).duration_s - 0.05
    finally:
        wc.close()


@pytest.mark.parametrize(
    ("setting", "straight_descent"), [("motion.straight_lift=true", False), ("motion.straight_moves=true", True)]
)
def test_straight_lift_straightens_the_lift_and_leaves_the_gentle_descent(setting, straight_descent):
    from binpick.cell.planner import Planner
    from binpick.cell.workcell import Workcell
    from binpick.config import load_config
    from binpick.perception.grasp import Grasp, top_down_rotation

    wc = Workcell(load_config(overrides=["scene.objects=1", setting]))
    try:
        g = Grasp(np.append(wc.source.center[:2], 0.05), top_down_rotation((1.0, 0.0)), 0.04, 1.0, (0.0, 0.0))
        chosen = Planner(wc).plan([(g, None)])
        assert chosen is not None and chosen.lift is not None
        assert (chosen.descent is not None) == straight_descent
        # The cycle lifts OUT_M straight up first, then tracks the waypoints from the second on: that one must lie
        # above the first leg's end, or the track would start by going back down.
        from binpick.cell.slip import OUT_M

        assert wc.fk(chosen.lift[1][0])[2, 3] - g.position[2] > OUT_M
        if not straight_descent:
            assert chosen.q_near is not None  # the gentle descent's slow-down pose, as without the option
    finally:
        wc.close()

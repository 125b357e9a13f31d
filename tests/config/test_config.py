import pytest

from binpick.config import CONFIG_DIR, Config, load_config
from binpick.core.errors import BinpickError


def test_defaults_load():
    cfg = load_config()
    assert cfg.scene.objects == 30
    assert cfg.perception.proposer == "graspvdn"
    assert cfg.perception.modality == "rgbd"


def test_perception_budget_follows_the_proposer():
    from binpick.config import perception_budget_s
    from binpick.perception.slots import measured_slot

    assert perception_budget_s(load_config()) == measured_slot("graspvdn")
    assert perception_budget_s(load_config(overrides=["perception.proposer=analytic"])) == measured_slot("analytic")
    assert perception_budget_s(load_config(overrides=["compute.perception_budget_s=0.5"])) == 0.5


def test_override_parses_yaml_values():
    cfg = load_config(overrides=["motion.speed_frac=0.5", "physics.sleeping=false", "scene.object_set=procedural"])
    assert cfg.motion.speed_frac == 0.5
    assert cfg.physics.sleeping is False
    assert cfg.scene.object_set == "procedural"


def test_partial_section_keeps_defaults():
    cfg = load_config(overrides=["source.center_m=[0.5,0.0,0.0]"])
    assert cfg.source.inner_size_m == Config().source.inner_size_m


@pytest.mark.parametrize(
    "override, message",
    [
        ("scene.objectz=3", "unknown config key 'scene.objectz'"),
        ("foo=1", "unknown config key 'foo'"),
        ("scene.objects=0", "scene.objects"),
        ("motion.speed_frac=1.5", "motion.speed_frac"),
        ("robot.home_q=[0,0]", "robot.home_q needs 7 values"),
        ("noequals", "expects key=value"),
    ],
)
def test_bad_values_name_the_key(override, message):
    with pytest.raises(BinpickError, match=message.replace(".", r"\.").replace("(", r"\(")):
        load_config(overrides=[override])


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(BinpickError, match="not found"):
        load_config(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("scene: [1, 2\n")
    with pytest.raises(BinpickError, match="not valid YAML"):
        load_config(bad)


@pytest.mark.parametrize("path", sorted(p.name for p in CONFIG_DIR.glob("cell_*.yaml")))
def test_every_shipped_cell_config_loads(path):
    cfg = load_config(CONFIG_DIR / path)
    assert cfg.scene.objects >= 1


def test_reperception_heights_and_their_floor():
    from binpick.cell import Cell
    from binpick.perception.proposers import ReperceiveConfig

    assert ReperceiveConfig(height_m=0.35, looks=3, spacing_m=0.06).heights() == pytest.approx([0.35, 0.29, 0.23])
    # The floor is geometry: the pre-grasp stand-off plus the camera's height above the TCP (0.1225 m with the
    # default long fingertips).
    low = ["scene.objects=1", "scene.object_set=procedural", "perception.reperceive.enabled=true",
           "perception.reperceive.height_m=0.3", "perception.reperceive.looks=3"]  # fmt: skip
    below = r"0.180 m above the grasp, below the camera at the pre-grasp \(0.22[23] m\)"
    with pytest.raises(BinpickError, match=below):
        Cell(load_config(overrides=low), proposer=None)


def test_looks_only_where_the_grasp_fails_a_named_check():
    from binpick.perception.proposers import ReperceiveConfig

    flagged = ReperceiveConfig(enabled=True, only_where=["fingers"])
    assert flagged.looks_at("fingers blocked on the way down; too shallow")
    assert not flagged.looks_at("pass") and not flagged.looks_at(None)
    assert ReperceiveConfig(enabled=True).looks_at("pass")
    assert not ReperceiveConfig(only_where=["fingers"]).looks_at("fingers blocked on the way down")
    cfg = load_config(overrides=["perception.reperceive.only_where=[fingers,palm]"])
    assert cfg.perception.reperceive.only_where == ["fingers", "palm"]
    with pytest.raises(BinpickError, match="no check named finger; the checks are between"):
        load_config(overrides=["perception.reperceive.only_where=[finger]"])


# ---- issue 46: configs a real cell could not have ------------------------------------------------------------------
@pytest.mark.parametrize(
    "override, message",
    [
        (
            "robot.max_velocity=[0,0,0,0,0,0,0]",
            "robot.max_velocity[0] is 0: it must be above 0 and at most the Panda's",
        ),
        ("robot.max_acceleration=[-1,-1,-1,-1,-1,-1,-1]", "robot.max_acceleration[0] is -1"),
        ("robot.max_jerk=[1e9,3750,5000,6250,7500,10000,10000]", "at most the Panda's 7500"),
        ("robot.max_effort_nm=[87,87,87,87,12,12,0]", "robot.max_effort_nm[6] is 0"),
        ("robot.finger_joints=[]", "robot.finger_joints: List should have at least 2 items"),
        ("robot.home_q=[1e308,0,0,0,0,0,0]", "robot.home_q[0] is 1e+308 rad, outside the joint's range"),
        ("robot.base_m=[1e308,0,0]", "must lie within 10 m of the world's origin"),
        ("destination.center_m=[0.52,0,0]", "the source and destination totes overlap"),
        ("destination.center_m=[0.0,0.25,0]", "the destination tote stands on the robot's base"),
        ("motion.lift_m=1e308", "motion.lift_m: Input should be less than or equal to 0.5"),
        ("motion.observe_height_m=1e308", "motion.observe_height_m"),
        ("motion.pregrasp_m=1e308", "motion.pregrasp_m"),
        ("motion.release_height_m=1e308", "motion.release_height_m"),
        ("episode.avoid_radius_m=1e308", "episode.avoid_radius_m"),
        ("recovery.moved_m=1e308", "recovery.moved_m"),
        ("recovery.moved_area_m2=1e308", "recovery.moved_area_m2"),
        ("camera.near_m=1e-300", "camera.near_m: Input should be greater than or equal to 0.01"),
        ("motion.ik_position_tol_m=-1", "motion.ik_position_tol_m: Input should be greater than 0"),
        ("motion.ik_orientation_tol_rad=5", "motion.ik_orientation_tol_rad"),
        ("physics.gravity_mps2=0", "physics.gravity_mps2: Input should be less than or equal to -9.76"),
        ("scene.mass_kg=1e-300", "scene.mass_kg: Input should be greater than or equal to 0.005"),
        ("robot.gripper.force_n=1e-9", "robot.gripper.force_n"),
        (
            "source.inner_size_m=[0.1,0.1,0.15]",
            "floor is 8.4 cm wide (the rim's 10.0 cm less 1.6 cm for walls sloping "
            "3 degrees); it must be at least 10 cm",
        ),
    ],
)
def test_a_config_no_real_cell_could_have_is_one_line_naming_its_cause(override, message):
    with pytest.raises(BinpickError) as err:
        load_config(None, [override])
    assert message in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_failed_picks_in_a_row_end_the_episode_with_recovery_on_too():
    from binpick.cell.episode import stop_rule

    cfg = load_config(None, ["episode.stuck_after_failures=4"])
    assert cfg.recovery.enabled
    assert stop_rule(False, 3, 10.0, cfg, False) is None
    assert stop_rule(False, 4, 10.0, cfg, False) == "stuck"
    off = load_config(None, ["recovery.enabled=false"])
    assert stop_rule(False, off.episode.max_consecutive_failures, 10.0, off, False) == "consecutive_failures"

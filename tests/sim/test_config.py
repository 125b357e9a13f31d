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

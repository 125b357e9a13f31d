"""Typed, validated configuration. YAML files (the packaged ones in binpick/description/configs/) fill these;
unknown keys are an error."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, Field, ValidationError, model_validator

from binpick.core.base_config import Strict
from binpick.core.errors import BinpickError
from binpick.core.paths import CONFIG_DIR
from binpick.description.hardware import CameraConfig, GripperConfig, PhysicsConfig, RobotConfig, ToteConfig
from binpick.description.motion import MotionConfig
from binpick.description.scene import SceneConfig
from binpick.perception import PROPOSERS
from binpick.perception.graspvdn.config import GraspVDNConfig
from binpick.perception.plugin import PluginConfig
from binpick.perception.proposers import common_keys, perception_union, tags
from binpick.perception.slots import slot_source

PerceptionConfig = perception_union(PluginConfig)  # every registered proposer's config, else a plugin's
DEFAULT_CONFIG = CONFIG_DIR / "cell_default.yaml"
# The sections that live in their own modules, importable from here as from one place.
__all__ = ["CONFIG_DIR", "CameraConfig", "Config", "GripperConfig", "MotionConfig", "PhysicsConfig",
           "RobotConfig", "SceneConfig", "ToteConfig", "load_config", "load_yaml_model"]  # fmt: skip


class RecoveryConfig(Strict):
    """What the cell does when a look finds nothing it can pick, as real cells do, rung by rung."""

    enabled: bool = Field(True, description="Recover instead of ending the episode at the first empty look.")
    rungs: list[Literal["fallback", "tilted", "drag", "closer_look", "disturb"]] = Field(
        ["fallback", "tilted", "drag", "disturb"],
        description="In order: fallback = the fallback proposers on the same image; tilted = grasps leaning "
        "away from the vertical on the same image, for parts against walls and in corners; drag = press the closed "
        "fingertips on a part at a wall or in a corner and slide it toward the centre, then look again; "
        "closer_look = look again from closer over each quarter of the tote; disturb = push the highest point of "
        "the pile with the closed fingers, then look again. Behind GraspVDN, [fallback, drag] is faster and clears "
        "less (README, the recovery ladder); the default also serves proposers without a fallback.",
    )
    close_height_m: float = Field(
        0.35, gt=0.15, le=1.0, description="Camera height above the tote floor, closer looks."
    )
    tilted_budget_s: float = Field(0.5, ge=0, le=10.0, description="Compute slot of the tilted proposer.")
    drag_m: float = Field(0.08, gt=0, le=0.3, description="How far a drag slides a part off its wall.")
    push_m: float = Field(0.08, gt=0, le=0.3, description="How far a disturbing push moves the fingers.")
    push_guard_n: float | None = Field(
        50.0,
        gt=0,
        le=200,
        description="A drag or push stops where the external force the arm estimates passes this on any axis: half "
        "the reflex's 100 N contact threshold, so the push stops before the reflex does (as the descent's guard "
        "stops at half of 20 N). null: only the joints' lag stops it (before issue 45: pushes met the reflex at "
        "200-500 N).",
    )
    max_passes: int = Field(
        8, ge=1, le=20, description="Ladder passes in a row without a delivered pick before the cell is stuck."
    )
    moved_m: float = Field(
        0.005, gt=0, le=0.05, description="Height change of a 3 mm cell that counts as movement (at most 5 cm)."
    )
    moved_area_m2: float = Field(
        4e-4,
        gt=0,
        le=0.05,
        description="Area that must change height for a push to count as having moved the pile (at most 0.05 m^2, "
        "a quarter of the tote's floor).",
    )


class ComputeConfig(Strict):
    """How measured compute (perception, planning) is charged to the cell clock."""

    clock: Literal["budget", "measured"] = Field(
        "budget",
        description="budget: charge the budgeted slot, so the same seed gives the same picks and cell time on "
        "every machine; compute that overruns it is reported (compute_overrun_s, mpph_with_overrun) and warned "
        "about. measured: charge the measured compute (MPPH then varies with the machine and its load).",
    )
    perception_budget_s: float | None = Field(
        None,
        ge=0,
        le=10.0,
        description="Slot charged per perception call in budget mode; unset takes the proposer's own "
        "(analytic 0.3 s: it measures ~0.2-0.26 s here; graspvdn 0.1 s).",
    )
    planning_budget_s: float = Field(
        0.2,
        ge=0,
        le=10.0,
        description="Slot charged per planned pick in budget mode; measured here over 1073 picks: median 3 ms, "
        "99th percentile 61 ms, most 106 ms (IK over failing grasps). 0.1 s would do; the default stays 0.2 s so "
        "that the published seeds' picks stay as they were (a pile turns any change of timing into another episode).",
    )
    refine_budget_s: float = Field(
        0.1,
        ge=0,
        le=10.0,
        description="Slot charged per extra look for matching and re-solving IK, in budget mode; re-planning on "
        "a new target measures up to ~0.08 s here.",
    )


def perception_budget_s(cfg: Config, proposer=None) -> float:
    """The slot charged per perception call: the compute section's, else the proposer's own."""
    if cfg.compute.perception_budget_s is not None:
        return cfg.compute.perception_budget_s
    return cfg.perception.slot_s(proposer) + cfg.perception.rerank_slot_s()


def compute_slot_source(cfg: Config) -> str:
    """Where the perception slot comes from, for the report."""
    if cfg.compute.perception_budget_s is not None:
        return "compute.perception_budget_s, as configured"
    return slot_source(cfg.perception.proposer)


class GraspCheckConfig(Strict):
    """The checks every proposer's candidates pass before the cell plans them (perception/checks.py): what the
    depth image tells of a top-down grasp. Their compute is part of perception's."""

    mode: Literal["drop", "note", "none"] = Field(
        "drop",
        description="drop: candidates that fail a check are not planned; note: each candidate carries its verdict "
        "(the executed grasp's is in the report as `check`) but none is dropped, to measure them; none: no checks.",
    )
    friction: float = Field(
        1.2,
        gt=0,
        le=5.0,
        description="Pad-on-part friction the cell is built for (its spec, not the simulator's state): the cone a "
        "side's normal must lie in.",
    )
    cone_margin_deg: float = Field(
        10.0, ge=0, le=45.0, description="Margin inside the friction cone, for the height map's 3 mm cells."
    )
    clearance_m: float = Field(
        0.002, ge=0, le=0.05, description="Least gap under the fingertips and the palm along the descent."
    )
    preshape: bool = Field(
        False,
        description="Before the checks, centre each top-down grasp on the part's extent between the pads in the depth "
        "image and open it just wider (perception/preshape.py), so that both fingers meet the part together.",
    )
    use: list[Literal["between", "depth", "walls", "camera", "fingers", "palm", "cone"]] = Field(
        default_factory=lambda: ["between", "depth", "walls", "camera"],
        description="The checks that drop a grasp in mode drop (mode note notes them all): between (part between "
        "the pads), depth (overlap), walls (the palm's footprint against the tote's walls), camera (the wrist "
        "camera's side, or the hand turns), fingers and palm (their footprints against the pile), cone (sides "
        "inside the friction cone). Why these four: docs/tuning.md.",
    )


class HoldConfig(Strict):
    """Sensing the hold in the lift by the finger width, and grasping again where the part slips (cell/hold.py)."""

    enabled: bool = Field(
        False,
        description="Watch the width in the lift and re-grasp once where it falls. Off since issue 45: under the "
        "reflex's contact threshold the re-grasp's second descent lands a finger on a part that has moved, and the "
        "width falls in the first millimetres of the lift as the grip settles, not only where a part slips "
        "(docs/tuning.md, seeds 400-403).",
    )
    slip_width_m: float = Field(0.003, gt=0, le=0.04, description="A fall of the width this large is a slip.")
    sense_m: float = Field(0.03, gt=0, le=0.25, description="How far above the grasp the lift is watched.")
    deeper_m: float = Field(
        0.005, ge=0, le=0.03, description="The re-grasp goes this much deeper along the approach than the first."
    )


class EpisodeConfig(Strict):
    max_attempts_per_spot: int = Field(
        3, ge=1, description="Failed grasps within avoid_radius_m of a spot before the spot is left alone."
    )
    max_consecutive_failures: int = Field(
        5,
        ge=1,
        description="Failed picks in a row that end the episode when recovery is off (with recovery on, "
        "failed spots are remembered and the ladder decides when the cell is stuck).",
    )
    stuck_after_failures: int = Field(
        25,
        ge=1,
        le=1000,
        description="With recovery on: failed picks in a row (no part felt at the release) after which the cell is "
        "stuck and calls its operator, as the ladder's passes do; else a hand that holds nothing fails on to the "
        "time budget. Far above any run of a working cell: the longest in the 61 episodes logged on tuning and "
        "bench seeds during issue 45 was 16.",
    )
    time_budget_s: float = Field(3600.0, gt=0, description="Simulated cell time at which the episode stops.")
    rest_timeout_s: float = Field(1.5, gt=0, le=60.0, description="Longest wait for a released object to come to rest.")
    avoid_radius_m: float = Field(
        0.025,
        ge=0,
        le=0.2,
        description="Skip proposals this close to a failed grasp while the depth image there is unchanged (at most 20 "
        "cm).",
    )
    empty_check: Literal["reference", "floor"] = Field(
        "reference",
        description="How the cell tells the source tote is empty: reference = nothing stands above its own frames of "
        "the empty tote, taken before the pile is tipped in (issue 38); floor = nothing above the floor and the "
        "tote's designed surface (before issue 38: the sensor's flying pixels and the calibration error at the "
        "corner inserts read as parts).",
    )


BASE_RADIUS_M = 0.11  # the Panda's base, link0, seen from above (Franka's datasheet drawing)


def _footprint(tote: ToteConfig) -> tuple[float, float, float, float]:
    """The tote's outer rectangle on the floor, walls included: x0, y0, x1, y1 in the robot's base frame."""
    hx, hy = tote.inner_size_m[0] / 2 + tote.wall_m, tote.inner_size_m[1] / 2 + tote.wall_m
    x, y = tote.center_m[0], tote.center_m[1]
    return x - hx, y - hy, x + hx, y + hy


class Config(Strict):
    seed: int = Field(0, ge=0, lt=2**32, description="Seeds the pile, planning and camera noise.")
    physics: PhysicsConfig = PhysicsConfig()
    robot: RobotConfig = RobotConfig()
    camera: CameraConfig = CameraConfig()
    # The cell an integrator would build for a parallel gripper (issue 23, README): a stock tote, whose walls
    # have the 3 degree draft of a moulded tote (stock totes have 2-5; issue 37: the 15 degrees chosen on seeds
    # 400-411 is no tote one can buy, `benchmarks/tote_shapes.py`'s "draft15"), 0.48 x 0.38 m at the rim and
    # 0.15 m deep, with 6 cm corner inserts, and a destination as large as the straight tote, since a 30-part
    # pile tops a 0.40 x 0.28 m one. The cell before issue 23 is `benchmarks/tote_shapes.py`'s "straight".
    source: ToteConfig = ToteConfig(
        center_m=(0.52, 0.0, 0.0), inner_size_m=(0.48, 0.38, 0.15), wall_slope_deg=3, corner_m=0.06
    )
    destination: ToteConfig = ToteConfig(center_m=(0.30, 0.45, 0.0), inner_size_m=(0.44, 0.34, 0.15))
    scene: SceneConfig = SceneConfig()
    perception: PerceptionConfig = GraspVDNConfig()  # type: ignore[valid-type]
    checks: GraspCheckConfig = GraspCheckConfig()
    hold: HoldConfig = HoldConfig()
    compute: ComputeConfig = ComputeConfig()
    motion: MotionConfig = MotionConfig()
    episode: EpisodeConfig = EpisodeConfig()
    recovery: RecoveryConfig = RecoveryConfig()

    @model_validator(mode="after")
    def _totes_apart(self) -> Config:
        """Two totes a cell could stand: apart from each other and from the robot's base (a pick counts only in
        the destination, so totes that overlap would count a part lying in both)."""
        boxes = {name: _footprint(getattr(self, name)) for name in ("source", "destination")}
        (ax0, ay0, ax1, ay1), (bx0, by0, bx1, by1) = boxes.values()
        if ax0 < bx1 and bx0 < ax1 and ay0 < by1 and by0 < ay1:
            raise ValueError("the source and destination totes overlap; move destination.center_m or source.center_m")
        for name, (x0, y0, x1, y1) in boxes.items():
            dx, dy = max(x0, -x1, 0.0), max(y0, -y1, 0.0)  # from the base at the origin to the nearest point
            if math.hypot(dx, dy) < BASE_RADIUS_M:
                raise ValueError(f"the {name} tote stands on the robot's base (within {BASE_RADIUS_M * 100:.0f} cm of "
                                 f"its axis); move {name}.center_m")  # fmt: skip
        return self

    @model_validator(mode="after")
    def _guards_below_the_reflex(self) -> Config:
        reflex, guard = self.robot.reflex, self.recovery.push_guard_n
        if guard is not None and guard >= reflex.contact_n:
            raise ValueError(
                f"recovery.push_guard_n ({guard:g} N) must be below robot.reflex.contact_n ({reflex.contact_n:g} N), "
                "or every push would end in the reflex"
            )
        return self


def _format_error(err: ValidationError, source: str) -> str:
    first = err.errors()[0]
    loc = [str(p) for p in first["loc"]]
    proposer = None
    if loc[:1] == ["perception"] and len(loc) > 1 and loc[1] in tags():
        proposer = loc.pop(1)  # the union's tag, not a key the user wrote
    where = ".".join(loc) or "(top level)"
    if first["type"] == "extra_forbidden":
        if proposer is not None:
            return f"{source}: the {proposer} proposer has no option '{where}'"
        return f"{source}: unknown config key '{where}'"
    if first["type"] == "union_tag_invalid":
        tag = first.get("ctx", {}).get("tag")
        return f"{source}: unknown proposer '{tag}'; choose one of: {', '.join(PROPOSERS)}"
    said = first["msg"].removeprefix("Value error, ")
    return f"{source}: {where}: {said}" if loc else f"{source}: {said}"


MAX_VALUES = 100_000  # a config holds a few hundred; YAML aliases that nest each other expand without end


def _bounded(data, source: str):
    """`data` if it expands to few enough values: aliases share their nodes, but a dump or a plugin's walk
    over them does not (nine aliases of nine expand to 9**9 values)."""
    stack, seen = [data], 0
    while stack:
        node = stack.pop()
        seen += 1
        if seen > MAX_VALUES:
            raise BinpickError(
                f"{source}: expands to over {MAX_VALUES:,} values (YAML aliases nested in each other?); "
                "write the values out"
            )
        if isinstance(node, dict):
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)
    return data


def _parse_value(text: str, source: str = "--set"):
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    except RecursionError:
        raise BinpickError(f"{source} {text[:40]!r}...: nested too deep to be a config value") from None
    return _bounded(value, f"{source} {text[:40]!r}")


def apply_override(data: dict, dotted: str) -> None:
    """Set `a.b.c=value` in a nested dict; the value is parsed as YAML (so 0.5, true, [1,2] work)."""
    if "=" not in dotted:
        raise BinpickError(f"--set expects key=value, got '{dotted}'")
    key, value = dotted.split("=", 1)
    set_path(data, key.strip(), _parse_value(value))


def parse_options(items) -> dict:
    """KEY=VALUE pairs (values parsed as YAML) as keyword options."""
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.isidentifier():
            raise BinpickError(f"--option '{item}': expected KEY=VALUE with KEY a Python name")
        out[key] = _parse_value(value, "--option")
    return out


def set_path(data: dict, key: str, value) -> None:
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise BinpickError(f"config key {key}: '{part}' is not a config section")
    node[parts[-1]] = value


def _merge(base: dict, update: dict) -> dict:
    out = dict(base)
    for k, v in update.items():
        out[k] = _merge(base[k], v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def config_file(path: str | Path) -> Path:
    """A config as the user names it: a file that is there; else a packaged one (binpick/description/configs/),
    named `configs/NAME.yaml`, `NAME.yaml` or `NAME`, so that the shipped configs work from any directory."""
    p = Path(path).expanduser()
    if p.exists() or p.is_absolute():
        return p
    name = Path(*p.parts[1:]) if len(p.parts) > 1 and p.parts[0] == "configs" else p
    packaged = CONFIG_DIR / (name if name.suffix else name.with_suffix(".yaml"))
    return packaged if packaged.exists() else p


def load_config(path: str | Path | None = None, overrides: list[str] = (), fields: dict | None = None) -> Config:
    """Load YAML (default: the packaged cell_default.yaml), apply `--set` overrides, then dotted `fields`."""
    return load_yaml_model(Config, config_file(path) if path else DEFAULT_CONFIG, overrides, fields)


def load_train_config(path: str | Path | None = None, overrides=(), fields: dict | None = None):
    """GraspVDN's training config (default: the packaged train_cpu.yaml), as load_config loads the cell's."""
    from binpick.perception.graspvdn.train import TrainConfig

    return load_yaml_model(TrainConfig, config_file(path) if path else CONFIG_DIR / "train_cpu.yaml", overrides, fields)


def _config_defaults() -> dict:
    # Only the keys every proposer shares: the chosen proposer's class supplies its own defaults.
    data = Config().model_dump(mode="json")
    data["perception"] = {k: v for k, v in data["perception"].items() if k in common_keys()}
    return data


def load_yaml_model(cls: type[BaseModel], path: Path, overrides=(), fields: dict | None = None):
    """A typed config from defaults <- YAML <- `--set key=value` <- dotted CLI fields; one-line errors."""
    data = _bounded(_read_yaml(path), str(path))
    if not isinstance(data, dict):
        raise BinpickError(f"{path}: expected a mapping of config sections at the top level")
    defaults = _config_defaults() if cls is Config else cls().model_dump(mode="json")
    data = _merge(defaults, data)  # partial sections keep their defaults
    for item in overrides:
        apply_override(data, item)
    for dotted, value in (fields or {}).items():
        if value is not None:
            set_path(data, dotted, value)
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        loc = ".".join(str(p) for p in exc.errors()[0]["loc"] if p not in tags())
        if (fields or {}).get(loc) is not None:  # a flag's value, not the file's
            source = f"the command line ({loc} = {str(fields[loc])[:40]})"
        else:
            source = f"{path} with --set overrides" if overrides else str(path)
        raise BinpickError(_format_error(exc, source)) from None


def load_model_file(cls: type[BaseModel], path: Path):
    """A typed config with required keys of its own (no defaults to merge), from YAML; one-line errors."""
    data = _bounded(_read_yaml(Path(path)), str(path))
    try:
        return cls.model_validate(data)
    except ValidationError as exc:
        raise BinpickError(_format_error(exc, str(path))) from None


def _read_yaml(path: Path):
    """A config file's YAML, from a file, a pipe or a device (/dev/null, <(...)); one line for what is wrong."""
    if path.is_dir():
        raise BinpickError(f"config {path} is a directory; give a YAML file")
    if not path.exists():
        raise BinpickError(f"config file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise BinpickError(f"{path}: not UTF-8 text (byte {exc.start}); save the config as UTF-8") from None
    except OSError as exc:
        raise BinpickError(f"cannot read config {path}: {exc.strerror or exc}") from None
    try:
        return yaml.safe_load(text) or {}
    except RecursionError:
        raise BinpickError(f"{path}: nested too deep to be a config") from None
    except yaml.YAMLError as exc:
        raise BinpickError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None

"""Typed, validated configuration. YAML files (the packaged ones in binpick/description/configs/) fill these;
unknown keys are an error."""

from __future__ import annotations

import math
from pathlib import Path

import yaml
from pydantic import BaseModel, Field, ValidationError, model_validator

from binpick.cell.clock import ComputeConfig, compute_slot_source, perception_budget_s
from binpick.cell.episode import EpisodeConfig
from binpick.cell.motion import MotionConfig
from binpick.cell.recovery import RecoveryConfig
from binpick.cell.slip import HoldConfig
from binpick.core.base_config import Strict
from binpick.core.errors import BinpickError
from binpick.core.paths import CONFIG_DIR
from binpick.description.hardware import CameraConfig, GripperConfig, PhysicsConfig, RobotConfig, ToteConfig
from binpick.description.scene import SceneConfig
from binpick.perception import PROPOSERS
from binpick.perception.checks import GraspCheckConfig
from binpick.perception.graspvdn.config import GraspVDNConfig
from binpick.perception.plugin import PluginConfig
from binpick.perception.proposers import common_keys, perception_union, tags

PerceptionConfig = perception_union(PluginConfig)  # every registered proposer's config, else a plugin's
DEFAULT_CONFIG = CONFIG_DIR / "cell_default.yaml"
# Every section lives beside the code it configures; config.py composes them and loads YAML. They are
# importable from here as from one place.
__all__ = ["CONFIG_DIR", "CameraConfig", "ComputeConfig", "Config", "EpisodeConfig", "GraspCheckConfig",
           "GripperConfig", "HoldConfig", "MotionConfig", "PhysicsConfig", "RecoveryConfig", "RobotConfig",
           "SceneConfig", "ToteConfig", "compute_slot_source", "load_config", "load_yaml_model",
           "perception_budget_s"]  # fmt: skip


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

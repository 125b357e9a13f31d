"""A learning round's parts that outlive a session (issue 38): what the round is (RoundConfig), the hashes that
check a regenerated scene against the one the round made, the trial table as columns, and the coverage check.

The round's stages (benchmarks/round.py) keep bulk files (scenes, checkpoints) in an ignored work directory and
commit compact ones (manifests, the trial table, weights, the card). A scene is regenerated from its seed when a
later stage needs it and a new session lacks it; its hash must match the manifest's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydantic import Field

from binpick.core import stats
from binpick.core.base_config import Strict
from binpick.core.errors import BinpickError
from binpick.core.paths import CONFIG_DIR
from binpick.learn.scene_file import array_hash, file_hash, read
from binpick.learn.trials import PER_PART_SOURCES, SOURCES, VISIBLE_COLUMNS
from binpick.perception.trial_rows import TRIAL_COLUMNS

ROOT_CONFIG = CONFIG_DIR / "round38.yaml"  # the shipped round
STAGES = ("dataset", "trials", "labels", "train", "evaluate")


class Split(Strict):
    scenes: int = Field(ge=1)
    object_set: str = "random_train"
    seed_offset: int = Field(ge=0, description="the scenes' stream: each split its own")
    min_objects: int = Field(4, ge=1)
    max_objects: int = Field(30, ge=1)


class Training(Strict):
    config: str = "configs/train_cpu.yaml"
    epochs: int = Field(ge=1)
    set: list[str] = Field(default_factory=list, description="TrainConfig overrides, KEY=VALUE")
    init: str = Field("shipped", description="warm start: 'shipped' (the package's weights) or a checkpoint path")


class Evaluation(Strict):
    seeds: list[int] = Field(default_factory=lambda: list(range(300, 305)))
    objects: int = 30
    object_sets: list[str] = Field(default_factory=lambda: ["random", "random_test"])
    # VGN/GIGA's pile clutter removal, one round per seed: 300-304 are the report seeds, 305-319 were never tuned on
    pile5_seeds: list[int] = Field(default_factory=lambda: list(range(300, 320)))
    # Extra settings measured on the held-out set beside the defaults, to tell what the weights do from what the
    # rest of the cell does (not defaults): e.g. the collision reflex off, as the cell was before issue 37.
    diagnostics: dict[str, list[str]] = Field(default_factory=dict)


class RoundConfig(Strict):
    name: str
    out: str = Field(description="committed outputs (manifests, trial table, weights, card)")
    work: str = Field(description="bulk files, not committed: scene files, checkpoints")
    workers: int = Field(2, ge=1)
    train: Split
    val: Split
    test: Split
    trials: Split
    training: Training
    evaluation: Evaluation = Evaluation()
    coverage_bar: float = 0.95


def load_round(path: Path) -> RoundConfig:
    """The round's YAML, validated; one line naming what is wrong."""
    from binpick.config import load_model_file

    return load_model_file(RoundConfig, path)


def check_hashes(files: list[Path], want: list[str], regenerated: frozenset[Path] = frozenset()) -> None:
    """Every file as the manifest recorded it; one line naming the first that is not, with the advice that fits:
    a file regenerated just now that differs means the code or platform changed; one that was already there was
    changed since, and regenerating that one file mends it."""
    if not isinstance(want, list) or len(want) != len(files):
        n = len(want) if isinstance(want, list) else "no list of"
        raise BinpickError(f"the round's manifest has {n} hashes for {len(files)} files in {files[0].parent}: it is "
                           "damaged; restore it, or rerun the stage that wrote it")  # fmt: skip
    for f, h in zip(files, want, strict=True):
        got = file_hash(f)
        if got == h:
            continue
        if f in regenerated:
            raise BinpickError(
                f"{f} regenerated differently from the round's manifest (hash {got[:12]}, manifest {h[:12]}): "
                "the code or the platform changed since the round made it; rerun the round's stages from the start"
            )
        raise BinpickError(f"{f} is not the file the round made (hash {got[:12]}, manifest {h[:12]}): it was changed "
                           "since; delete it and rerun this stage, which regenerates it from its seed")  # fmt: skip


def columns_hash(table: dict[str, np.ndarray]) -> str:
    """sha256 over every column of a table, by name (the trial table's check)."""
    return array_hash(table, sorted(table))


TABLE_COLUMNS = ("scene", "view", "body", "success", "source", "cause", "visible_scene", "visible_view",
                 "visible_body", "visible_label")  # what the labels stage reads  # fmt: skip


def load_table(path: Path, want_hash: str | None) -> dict[str, np.ndarray]:
    """The trial table as the trials stage wrote it, or one line naming the file and the stage to rerun."""
    fix = f"restore it, or delete {path.name} and trials.json beside it and rerun the trials stage"
    try:
        with np.load(path, allow_pickle=False) as d:
            table = {k: d[k] for k in d.files}
    except Exception as exc:  # noqa: BLE001  (BadZipFile, pickled data, a truncated member: all the same to a user)
        raise BinpickError(f"{path} cannot be read ({type(exc).__name__}): {fix}") from None
    missing = [c for c in TABLE_COLUMNS if c not in table]
    if missing:
        raise BinpickError(f"{path} is not a trial table (no {', '.join(missing)}): {fix}")
    if columns_hash(table) != want_hash:
        raise BinpickError(f"{path} is not the table the trials stage wrote (its hash differs from trials.json's "
                           f"table_hash): {fix}")  # fmt: skip
    return table


HEAD_KEYS = {"stage": str, "round": str, "commit": str, "machine": dict, "seconds": int | float}
STAGE_KEYS = {  # what later stages and the card read of each stage's file
    "dataset": {"splits": dict},
    "trials": {"split": dict, "summary": dict, "causes": dict, "hashes": list, "table_hash": str},
    "labels": {"coverage": dict, "coverage_clear_only": list, "bar": int | float, "verdict": str,
               "verdict_clear_only": str, "rule": str, "dataset_label_kinds": dict},
    "train": {"init": str, "history": list, "exported": dict, "hardware": str, "train_s": int | float,
              "regenerate_s": int | float},
    "evaluate": {"test_split": dict, "cells": dict},
}  # fmt: skip
SPLIT_KEYS = {"object_set": str, "seed_offset": int, "scenes": int, "images": int, "labels": int,
              "labelled_parts": dict, "hashes": list}  # fmt: skip


def stage_problem(doc, stage: str) -> str | None:
    """Why a parsed stage file is not that stage's output, or None."""
    if not isinstance(doc, dict):
        return f"a JSON {type(doc).__name__}, not a stage file"
    want = HEAD_KEYS | STAGE_KEYS[stage]
    wrong = [k for k, t in want.items() if not isinstance(doc.get(k), t) or isinstance(doc.get(k), bool)]
    if wrong:
        return f"no {', '.join(wrong)} of the right type"
    if doc["stage"] != stage:
        return f"it says it is the {doc['stage']} stage's"
    if stage == "dataset":
        for split in ("train", "val", "test"):
            d = doc["splits"].get(split)
            bad = [k for k, t in SPLIT_KEYS.items() if not isinstance(d, dict) or not isinstance(d.get(k), t)]
            if bad:
                return f"split {split} has no {', '.join(bad)}"
    if stage == "train" and not (doc["history"] and all(isinstance(h, dict) for h in doc["history"])):
        return "an empty or malformed history"
    return None


def trial_table(files: list[Path]) -> dict[str, np.ndarray]:
    """All trials and visible parts of the trial scenes, as columns with a scene column: compact, no images."""
    cols: dict[str, list] = {"scene": [], **{c: [] for c in TRIAL_COLUMNS}}
    vis: dict[str, list] = {"visible_scene": [], **{f"visible_{c}": [] for c in VISIBLE_COLUMNS}}
    for f in files:
        scene = int(f.stem.split("_")[-1])
        d = read(f, ("trials",), optional=("visible",))
        t = d["trials"]
        v = d.get("visible", np.zeros((0, len(VISIBLE_COLUMNS)), np.float32))
        cols["scene"].append(np.full(len(t), scene, np.int32))
        for i, c in enumerate(TRIAL_COLUMNS):
            cols[c].append(t[:, i])
        vis["visible_scene"].append(np.full(len(v), scene, np.int32))
        for i, c in enumerate(VISIBLE_COLUMNS):
            vis[f"visible_{c}"].append(v[:, i])
    return {k: np.concatenate(v) if v else np.zeros(0, np.float32) for k, v in (cols | vis).items()}


def wilson4(k: int, n: int) -> list[float]:
    """The proportion and its Wilson interval (core/stats.py), to 4 places, as the round's files hold them."""
    return [round(v, 4) for v in stats.wilson(k, n)]


def coverage(table: dict[str, np.ndarray], kinds: tuple[int, ...] = (1, 2)) -> dict:
    """The labels' coverage, checked by the trials: of the parts in view that some trial held (the part's own
    label, or a proposer's grasp aimed at it), the share the labeller labelled with a label of one of `kinds`
    (1 clear, 2 nudging only). Also each label kind's hold rate."""
    scene, view, body = table["scene"], table["view"], table["body"]
    ok = table["success"] > 0.5
    held = set(zip(scene[ok].tolist(), view[ok].tolist(), body[ok].tolist()))
    tried = set(zip(scene.tolist(), view.tolist(), body.tolist()))
    rows = zip(table["visible_scene"].tolist(), table["visible_view"].tolist(), table["visible_body"].tolist(),
               table["visible_label"].tolist())  # fmt: skip
    counts = dict(visible=0, labelled=0, nudge_only=0, tried=0, feasible=0, covered=0)
    missed = []
    kind_of = {}
    for s, v, b, kind in rows:
        key = (s, v, b)
        kind_of[key] = int(kind)
        counts["visible"] += 1
        counts["labelled"] += kind > 0
        counts["nudge_only"] += kind == 2
        counts["tried"] += key in tried
        if key in held:
            counts["feasible"] += 1
            counts["covered"] += kind in kinds
            if kind not in kinds:
                missed.append([int(s), int(v), int(b)])
    truth = table["source"] == SOURCES.index("truth")
    label_kind = np.array([kind_of.get(k, 0) for k in zip(scene.tolist(), view.tolist(), body.tolist())])
    hold = {}
    for name, pick in (("clear", label_kind == 1), ("nudge", label_kind == 2)):
        m = truth & pick
        hold[name] = dict(trials=int(m.sum()), held=wilson4(int(ok[m].sum()), int(m.sum())))
    by_source = {}
    for name in PER_PART_SOURCES:
        m = table["source"] == SOURCES.index(name)
        by_source[name] = dict(trials=int(m.sum()), held=wilson4(int(ok[m].sum()), int(m.sum())))
    return dict(
        **counts,
        coverage=wilson4(counts["covered"], counts["feasible"]),
        label_hold=hold,
        by_source=by_source,
        feasible_unlabelled=missed,
    )


def causes(table: dict[str, np.ndarray], names: tuple[str, ...]) -> dict[str, int]:
    """Failed trials by cause, most first."""
    out: dict[str, int] = {}
    for c in table["cause"][table["success"] < 0.5].astype(int).tolist():
        name = names[c] if 0 <= c < len(names) else "other"
        out[name] = out.get(name, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))

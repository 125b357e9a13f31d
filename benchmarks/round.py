"""GraspVDN's learning round in resumable stages: dataset, trials, labels, train, evaluate (issue 38).

    .venv/bin/python -m benchmarks.round next [--round configs/round38.yaml]     # the first unfinished stage
    .venv/bin/python -m benchmarks.round STAGE [--round ...]                     # one stage
    .venv/bin/python -m benchmarks.round status [--round ...]

Each stage writes its compact output to the round's `out` (committed: <stage>.json, trials.npz, graspvdn_rgbd.pt,
card.md) and its bulk to `work` (ignored: scene files, checkpoints). A stage whose <stage>.json exists is done
and is skipped; one that stopped resumes from its work files (scenes are written one by one, training resumes
from its last epoch). A later stage that finds a scene missing (a new session has no data/) regenerates it from
its seed and checks it against the manifest's hash. Commit `out` after each stage.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from benchmarks.results import commit, headline_stats
from binpick.core.errors import BinpickError, script_main
from binpick.core.paths import CONFIG_DIR
from binpick.experiments import outdir
from binpick.experiments.bench import format_interval, machine
from binpick.learn import rounds as rnd
from binpick.learn import scene_file

ROOT = Path(__file__).resolve().parent.parent


DEFAULT_ROUND = CONFIG_DIR / "round38.yaml"
SPLITS = ("train", "val", "test")


def _paths(rc: rnd.RoundConfig) -> tuple[Path, Path]:
    return ROOT / rc.out, ROOT / rc.work


def _shown(path: Path) -> str:
    """A path as the stage files record it: from the repository's root when inside it, else whole."""
    return str(path.relative_to(ROOT)) if path.resolve().is_relative_to(ROOT) else str(path)


def _state(rc, stage: str) -> str:
    """ "done", "to do", or "damaged: why" (a stage file that does not parse or is not that stage's output, or a
    trial table that is not the one the trials stage wrote)."""
    if not (_paths(rc)[0] / f"{stage}.json").exists():
        return "to do"
    try:
        doc = _read(rc, stage)
        if stage == "trials":
            rnd.load_table(_paths(rc)[0] / "trials.npz", doc["table_hash"])
    except BinpickError as exc:
        return f"damaged: {exc}"
    return "done"


def _done(rc, stage: str) -> bool:
    return _state(rc, stage) == "done"


STARTED_AT = commit()  # the code a stage ran: the tree may change while it runs


def _write(rc, stage: str, doc: dict, started: float) -> None:
    out = _paths(rc)[0]
    out.mkdir(parents=True, exist_ok=True)
    head = dict(stage=stage, round=rc.name, commit=STARTED_AT, machine=machine(),
                finished=datetime.now(UTC).isoformat(timespec="seconds"),
                seconds=round(time.perf_counter() - started, 1))  # fmt: skip
    outdir.write_json(out / f"{stage}.json", head | doc)
    print(f"{stage}: done in {head['seconds'] / 60:.1f} min; commit {out}")


def _read(rc, stage: str) -> dict:
    """A stage's file, parsed and checked; one line naming it and the stage to rerun if it is damaged."""
    path = _paths(rc)[0] / f"{stage}.json"
    if not path.exists():
        run = f"python -m benchmarks.round {stage}"
        raise BinpickError(f"stage {stage} of round {rc.name} has not run: run `{run}` first")
    return _checked(path, stage)


def _checked(path: Path, stage: str) -> dict:
    fix = f"restore it (git checkout), or delete it and rerun `python -m benchmarks.round {stage}`"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise BinpickError(f"{path} is damaged (not JSON): {fix}") from None
    why = rnd.stage_problem(doc, stage)
    if why:
        raise BinpickError(f"{path} is damaged ({why}): {fix}")
    return doc


def _bar(label: str):
    def tick(done: int, total: int) -> None:
        print(f"\r{label}: {done}/{total}", end="" if done < total else "\n", flush=True)

    return tick


def _cell_config():
    from binpick.config import load_config

    return load_config()


def _scene_spec(split: rnd.Split):
    from binpick.learn.scenes import DatasetSpec

    return DatasetSpec(split.object_set, split.min_objects, split.max_objects, split.seed_offset)


def _scenes(rc, split: str) -> list[Path]:
    from binpick.learn.scenes import scene_path

    work = _paths(rc)[1] / split
    return [scene_path(work, i) for i in range(getattr(rc, split).scenes)]


def make_scenes(rc, split: str) -> None:
    """The split's scenes that are not on disk yet (resumable, one file per scene)."""
    from binpick.learn.scenes import build_dataset

    s = getattr(rc, split)
    build_dataset(_cell_config(), _scene_spec(s), _paths(rc)[1] / split, s.scenes, rc.workers, _bar(f"{split} scenes"))


def stage_dataset(rc) -> None:
    from binpick.learn.scenes import summarize

    t0 = time.perf_counter()
    splits = {}
    for split in SPLITS:
        make_scenes(rc, split)
        files = _scenes(rc, split)
        splits[split] = getattr(rc, split).model_dump() | summarize(files[0].parent)
        splits[split]["labelled_parts"] = label_kinds(files)
        splits[split]["hashes"] = [scene_file.file_hash(f) for f in files]
    _write(rc, "dataset", dict(splits=splits), t0)


def label_kinds(files: list[Path]) -> dict:
    """Per image: the parts with a clear label, with only labels that nudge a neighbour (score below zero)."""
    import numpy as np

    images = clear = nudge = 0
    for f in files:
        with np.load(f) as d:
            lab, views = d["labels"], len(d["rgb"])
        images += views
        for v in range(views):
            rows = lab[lab[:, 0] == v]
            best: dict[int, float] = {}
            for body, score in zip(rows[:, 6].astype(int).tolist(), rows[:, 5].tolist()):
                best[body] = max(best.get(body, -9.0), score)
            clear += sum(s >= 0 for s in best.values())
            nudge += sum(s < 0 for s in best.values())
    return dict(images=images, clear_per_image=round(clear / max(images, 1), 2),
                nudge_only_per_image=round(nudge / max(images, 1), 2))  # fmt: skip


def ensure_scenes(rc, split: str) -> list[Path]:
    """The split's scenes as the dataset stage made them: regenerated where missing, checked by hash."""
    manifest = _read(rc, "dataset")["splits"][split]["hashes"]
    files = _scenes(rc, split)
    missing = frozenset(f for f in files if not f.exists())
    if missing:
        make_scenes(rc, split)
    rnd.check_hashes(files, manifest, missing)
    return files


def _trial_spec(rc):
    from binpick.learn.trials import TrialSpec

    s = rc.trials
    return TrialSpec(s.object_set, s.min_objects, s.max_objects, s.seed_offset, per_part=True)


def _trial_files(rc) -> list[Path]:
    from binpick.learn.trials import trial_path

    return [trial_path(_paths(rc)[1] / "trials", i) for i in range(rc.trials.scenes)]


def make_trials(rc) -> None:
    from binpick.learn.trials import build_trials

    spec = _trial_spec(rc)
    build_trials(_cell_config(), spec, _paths(rc)[1] / "trials", rc.trials.scenes * spec.per_scene, rc.workers,
                 _bar("trial scenes"))  # fmt: skip


def stage_trials(rc) -> None:
    import numpy as np

    from binpick.learn.trials import cause_names, summarize_trials

    t0 = time.perf_counter()
    make_trials(rc)
    files = _trial_files(rc)
    table = rnd.trial_table(files)
    out = _paths(rc)[0]
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / ".trials.tmp.npz"
    np.savez_compressed(tmp, **table)
    tmp.replace(out / "trials.npz")
    summary = summarize_trials(files[0].parent)
    doc = dict(split=rc.trials.model_dump(), per_part=True, summary=summary,
               causes=rnd.causes(table, cause_names()), hashes=[scene_file.file_hash(f) for f in files],
               table_hash=rnd.columns_hash(table),
               table="trials.npz: one column per trial field (binpick/perception/trial_rows.py) and per visible "
                     "part (binpick/learn/trials.py VISIBLE_COLUMNS), each with its scene")  # fmt: skip
    _write(rc, "trials", doc, t0)


def ensure_trials(rc) -> list[Path]:
    files = _trial_files(rc)
    missing = frozenset(f for f in files if not f.exists())
    if missing:
        make_trials(rc)
    rnd.check_hashes(files, _read(rc, "trials")["hashes"], missing)
    return files


def stage_labels(rc) -> None:
    t0 = time.perf_counter()
    table = rnd.load_table(_paths(rc)[0] / "trials.npz", _read(rc, "trials")["table_hash"])
    cov = rnd.coverage(table)
    trained = rnd.coverage(table, kinds=(1,))  # the labels training uses (nudges off: TrainConfig.nudge_labels)
    kinds = {split: _read(rc, "dataset")["splits"][split]["labelled_parts"] for split in SPLITS}
    lo = cov["coverage"][1]
    verdict = "met" if cov["coverage"][0] >= rc.coverage_bar else "not met"
    doc = dict(coverage=cov, coverage_clear_only=trained["coverage"], bar=rc.coverage_bar, verdict=verdict,
               verdict_clear_only="met" if trained["coverage"][0] >= rc.coverage_bar else "not met",
               dataset_label_kinds=kinds,
               rule="a part in view (30 px or more) is feasible where any trial on it held: its own best label, "
                    "or GraspVDN's or the analytic baseline's best grasp aimed at it; coverage is the share of "
                    "feasible parts the labeller labels (clear, or nudging a neighbour)")  # fmt: skip
    print(f"coverage {cov['coverage'][0]:.3f} [{lo:.3f}, {cov['coverage'][2]:.3f}] of {cov['feasible']} feasible "
          f"parts ({cov['visible']} in view); bar {rc.coverage_bar}: {verdict}; clear labels only "
          f"{trained['coverage'][0]:.3f}")  # fmt: skip
    _write(rc, "labels", doc, t0)


def _init(rc) -> Path:
    from binpick.perception.graspvdn.proposer import shipped_checkpoint

    return shipped_checkpoint("rgbd") if rc.training.init == "shipped" else ROOT / rc.training.init


def stage_train(rc) -> None:
    import torch

    from binpick.learn.graspvdn_train import SceneImages, calibrate_threshold, export_fp16, load_train_config, train
    from binpick.perception.graspvdn.proposer import load_model

    _read(rc, "labels")
    t0 = time.perf_counter()
    train_files = ensure_scenes(rc, "train") + ensure_trials(rc)
    val_files = ensure_scenes(rc, "val")
    regen_s = time.perf_counter() - t0
    cfg = load_train_config(rc.training.config, rc.training.set, {"epochs": rc.training.epochs})
    work = _paths(rc)[1] / "train"
    t1 = time.perf_counter()
    history = train(train_files, val_files, work, cfg, log=print, init=_init(rc))
    if len(history) < cfg.epochs:
        raise BinpickError("training stopped before its last epoch; rerun the stage to resume")
    train_s = time.perf_counter() - t1
    weights = _paths(rc)[0] / "graspvdn_rgbd.pt"
    val = SceneImages(val_files, cfg.model.modality, nudges=cfg.nudge_labels)
    threshold, acc = calibrate_threshold(load_model(work / "last.pt"), val, cfg)
    size = export_fp16(work / "last.pt", weights, threshold)
    hardware = f"CPU, {torch.get_num_threads()} threads"  # train() runs on the CPU; a GPU is not used yet
    doc = dict(init=_shown(_init(rc)), train_config=cfg.model_dump(mode="json"), hardware=hardware,
               train_images=sum(1 for _ in train_files), regenerate_s=round(regen_s, 1), train_s=round(train_s, 1),
               history=history, exported=dict(path=_shown(weights), bytes=size,
                                              peak_threshold=threshold, val_accuracy=round(acc, 4)))  # fmt: skip
    _write(rc, "train", doc, t0)


def _checkpoint_figures(checkpoint: Path | None, files: list[Path], thresholds: list[float | None]) -> list[dict]:
    from binpick.learn.graspvdn_train import evaluate_checkpoint

    out = []
    for t in thresholds:
        r = evaluate_checkpoint(checkpoint, "rgbd", files, t)
        out.append({k: r[k] for k in ("peak_threshold", "accuracy", "mean_error", "recall", "images", "by_class")})
    return out


def _sweep(rc, name: str, overrides: list[str], seeds: list[int], objects: int | None, protocol=None) -> dict:
    """One cell sweep of the evaluation, kept in out/cells/<name>.json once it has finished: a later session
    skips it (its episodes lived in the work directory)."""
    from binpick.experiments.sweep import SweepSpec, load_rows, run_sweep

    done = _paths(rc)[0] / "cells" / f"{name}.json"
    if done.exists():
        return _cell_file(done, ("name", "stats"))
    t0 = time.perf_counter()
    out = _paths(rc)[1] / "evaluate" / name
    spec = SweepSpec(objects=objects, seeds=seeds, variants={name: overrides}, protocol=protocol, record=False)
    run_sweep(spec, out, rc.workers)
    rows = sorted(load_rows(out).values(), key=lambda r: r["seed"])
    doc = dict(name=name, overrides=overrides, protocol=protocol, objects=objects, seeds=seeds, commit=STARTED_AT,
               seconds=round(time.perf_counter() - t0, 1), stats=cell_figures(rows), rows=rows)  # fmt: skip
    outdir.write_json(done, doc)
    print(f"{name}: {_cell_line(doc['stats'])}")
    return doc


def cell_figures(rows: list[dict]) -> dict:
    """The headline's figures, and the issue's shares: looks that found nothing (of all looks that ended in an
    attempt or in nothing), recovery (of the summed cell time); pile5's DR and GSR."""
    s = headline_stats(rows)
    ok = [r for r in rows if r["status"] == "ok"]
    cell_s = sum(r["sim_time_s"] for r in ok)
    s["empty_look_share"] = round(s["empty_looks"] / max(s["attempts"] + s["empty_looks"], 1), 3)
    s["recovery_share"] = round(sum(r["cycle_breakdown_s"].get("recovery", 0.0) for r in ok) / max(cell_s, 1e-9), 3)
    s["reflexes"] = sum(r.get("reflexes") or 0 for r in ok)
    s["declutter_rate"] = round(sum(r["delivered"] for r in ok) / max(sum(r["objects"] for r in ok), 1), 3)
    return s


def _cell_line(s: dict) -> str:
    return (f"success {format_interval(s['success'], 3)}, clearance {format_interval(s['clearance'], 3)}, MPPH "
            f"{format_interval(s['mpph'], 0)}, looks finding nothing {s['empty_look_share']}, recovery "
            f"{s['recovery_share']}, reflexes {s['reflexes']} of {s['attempts']}")  # fmt: skip


def evaluation_cells(rc, weights: Path) -> list[tuple]:
    """(name, overrides, seeds, objects, protocol): the held-out set's first (it is the headline), then pile5, the
    held-out set's diagnostics and the other sets. Each with the trained weights and the shipped ones beside them."""
    ev = rc.evaluation
    both = (("trained", [f"perception.checkpoint={weights}"]), ("shipped", []))
    sets = sorted(ev.object_sets, key=lambda s: s != "random_test")
    main, later = [], []
    for i, object_set in enumerate(sets):
        extras = {"": [], **(ev.diagnostics if i == 0 else {})}
        for tag, extra in extras.items():
            for who, mine in both:
                setting = [f"scene.object_set={object_set}", *extra, *mine]
                cell = (f"{who}_{object_set}{'_' + tag if tag else ''}", setting, ev.seeds, ev.objects, None)
                (main if i == 0 and not tag else later).append(cell)
    pile5 = [(f"{who}_pile5", mine, ev.pile5_seeds, None, "pile5") for who, mine in both]
    return main + pile5 + later


def stage_evaluate(rc) -> None:
    from binpick.experiments import outdir as od

    t0 = time.perf_counter()
    trained = _read(rc, "train")
    weights = ROOT / trained["exported"]["path"]
    split = _paths(rc)[0] / "cells" / "test_split.json"
    split.parent.mkdir(parents=True, exist_ok=True)
    if not split.exists():
        test = ensure_scenes(rc, "test")
        cell_t = _cell_config().perception.peak_threshold
        figures = {"trained": _checkpoint_figures(weights, test, [cell_t, None]),
                   "shipped": _checkpoint_figures(None, test, [cell_t, None]), "cell_threshold": cell_t}  # fmt: skip
        od.write_json(split, figures)
    figures = _cell_file(split, ("trained", "shipped", "cell_threshold"))
    cells = {}
    for name, overrides, seeds, objects, protocol in evaluation_cells(rc, weights):
        cells[name] = _sweep(rc, name, overrides, seeds, objects, protocol)
        write_card(rc)
    _write(rc, "evaluate", dict(test_split=figures, cells={k: v["stats"] for k, v in cells.items()}), t0)


def write_card(rc) -> None:
    """card.md: the round's data, seeds, commit, settings and metrics, from the stage files."""
    out = _paths(rc)[0]
    stages = {s: _read(rc, s) for s in rnd.STAGES if (out / f"{s}.json").exists()}
    lines = [f"# GraspVDN round {rc.name}: model card", "",
             "Written by `python -m benchmarks.round` from the stage files beside it; every figure was measured by the "
             "stage named, at the commit given.", "",
             "| stage | commit | machine | minutes |", "|---|---|---|---|"]  # fmt: skip
    for s, doc in stages.items():
        cpu = doc["machine"].get("cpu", "?")
        lines.append(f"| {s} | `{doc['commit']}` | {cpu} | {doc['seconds'] / 60:.1f} |")
    if "dataset" in stages:
        lines += ["", "## Data", "", "| split | objects | seed offset | scenes | images | labels | clear / nudge-only "
                  "parts per image |", "|---|---|---|---|---|---|---|"]  # fmt: skip
        for split, d in stages["dataset"]["splits"].items():
            k = d["labelled_parts"]
            lines.append(f"| {split} | {d['object_set']} | {d['seed_offset']} | {d['scenes']} | {d['images']} | "
                         f"{d['labels']} | {k['clear_per_image']} / {k['nudge_only_per_image']} |")  # fmt: skip
    if "trials" in stages:
        t = stages["trials"]
        lines += ["", "## Trials (per part, under the cell's collision reflex)", "",
                  f"{t['summary']['trials']} trials in {t['split']['scenes']} scenes "
                  f"({t['split']['object_set']}, seed offset {t['split']['seed_offset']}); held: "
                  + ", ".join(f"{s} {v['success']} of {v['trials']}" for s, v in t["summary"]["by_source"].items()
                              if v["trials"]) + ".", "",
                  "Failures by cause: " + ", ".join(f"{k} {v}" for k, v in t["causes"].items()) + "."]  # fmt: skip
    if "labels" in stages:
        c, clear = stages["labels"]["coverage"], stages["labels"]["coverage_clear_only"]
        lines += [
            "",
            "## Label coverage, checked by the trials",
            "",
            stages["labels"]["rule"] + ".",
            "",
            f"Parts in view {c['visible']}, labelled {c['labelled']} ({c['nudge_only']} by a nudging grasp "
            f"only), tried {c['tried']}, feasible {c['feasible']}, covered {c['covered']}: **coverage "
            f"{c['coverage'][0]:.3f} [{c['coverage'][1]:.3f}, {c['coverage'][2]:.3f}]** (bar "
            f"{stages['labels']['bar']}: {stages['labels']['verdict']}). Labels held: clear "
            f"{c['label_hold']['clear']['held'][0]} ({c['label_hold']['clear']['trials']}), nudging "
            f"{c['label_hold']['nudge']['held'][0]} ({c['label_hold']['nudge']['trials']}). Clear labels "
            f"alone (what the training uses, `nudge_labels: false`): coverage {clear[0]:.3f} [{clear[1]:.3f}, "
            f"{clear[2]:.3f}] ({stages['labels']['verdict_clear_only']}).",
        ]
    if "train" in stages:
        tr = stages["train"]
        last = tr["history"][-1]
        lines += ["", "## Training", "",
                  f"Warm start from `{tr['init']}`; {len(tr['history'])} epochs on {tr['hardware']} in "
                  f"{tr['train_s'] / 60:.1f} min (scenes regenerated and checked in "
                  f"{tr['regenerate_s'] / 60:.1f} min); "
                  f"settings {', '.join(rc.training.set) or 'the config'} over `{rc.training.config}`. Last epoch: "
                  f"val loss {last['loss']:.4f}, A {last['accuracy']:.3f}. Exported `{tr['exported']['path']}` "
                  f"({tr['exported']['bytes'] / 1e6:.1f} MB), peak threshold {tr['exported']['peak_threshold']} "
                  f"(val A {tr['exported']['val_accuracy']:.3f})."]  # fmt: skip
    split = out / "cells" / "test_split.json"
    if split.exists():
        figures = _cell_file(split, ("trained", "shipped", "cell_threshold"))
        lines += ["", "## Test split (held-out objects, fresh scenes)", "",
                  f"The cell's peak threshold is {figures['cell_threshold']}; the other row is the checkpoint's "
                  "own.", "",
                  "| weights | peak threshold | A | mean E | recall |", "|---|---|---|---|---|"]  # fmt: skip
        for who in ("trained", "shipped"):
            for r in figures[who]:
                lines.append(f"| {who} | {r['peak_threshold']} | {r['accuracy']:.3f} | {r['mean_error']:.3f} | "
                             f"{r['recall']:.3f} |")  # fmt: skip
    cells = sorted((out / "cells").glob("*_*.json")) if (out / "cells").exists() else []
    cells = [_cell_file(p, ("name", "commit", "seeds", "objects", "protocol", "stats")) for p in cells
             if p.name != "test_split.json"]  # fmt: skip
    if cells:
        lines += [
            "",
            "## The cell",
            "",
            "Each cell ran the code of the commit given. Success is per attempt (pile5: GSR); DR is the share of the "
            "piles' parts delivered.",
            "",
            "| weights, set | commit | seeds | objects | success | clearance | MPPH | looks "
            "finding nothing | recovery share | reflexes | DR |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for c in cells:
            s = c["stats"]
            seeds = f"{c['seeds'][0]}-{c['seeds'][-1]}"
            lines.append(f"| {c['name']} | `{c['commit'][:7]}` | {seeds} | {c['objects'] or c['protocol']} | "
                         f"{format_interval(s['success'], 3)} | {format_interval(s['clearance'], 3)} | "
                         f"{format_interval(s['mpph'], 0)} | {s['empty_look_share']} | {s['recovery_share']} | "
                         f"{s['reflexes']} of {s['attempts']} | {s['declutter_rate']} |")  # fmt: skip
    outdir.write_text(out / "card.md", "\n".join(lines) + "\n")


def _cell_file(path: Path, keys: tuple[str, ...]) -> dict:
    """One of the evaluation's files under cells/, or one line: deleting it reruns that cell alone."""
    fix = "restore it, or delete it and rerun `python -m benchmarks.round evaluate`, which reruns that cell alone"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise BinpickError(f"{path} is damaged (not JSON): {fix}") from None
    if not isinstance(doc, dict) or any(k not in doc for k in keys):
        raise BinpickError(f"{path} is damaged (it needs {', '.join(keys)}): {fix}")
    return doc


RUN = {"dataset": stage_dataset, "trials": stage_trials, "labels": stage_labels, "train": stage_train,
       "evaluate": stage_evaluate}  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("stage", choices=[*rnd.STAGES, "next", "status", "card"])
    ap.add_argument("--round", type=Path, default=DEFAULT_ROUND, help="the round's YAML (default: round38)")
    args = ap.parse_args()
    return script_main("round.py", lambda: _main(args))


def _main(args) -> int:
    rc = rnd.load_round(args.round)
    if args.stage == "status":
        for s in rnd.STAGES:
            print(f"{s}: {_state(rc, s)}")
        return 0
    if args.stage == "card":
        write_card(rc)
        return 0
    states = {s: _state(rc, s) for s in rnd.STAGES}
    damaged = [(s, why) for s, why in states.items() if why.startswith("damaged")]
    if damaged:  # a later stage would read it: say so before anything runs
        raise BinpickError(f"stage {damaged[0][0]}: {damaged[0][1]}")
    todo = [s for s in rnd.STAGES if states[s] != "done"] if args.stage == "next" else [args.stage]
    if not todo:
        print(f"round {rc.name}: every stage is done")
        return 0
    if states[todo[0]] == "done":
        print(f"{todo[0]}: done already ({rc.out}/{todo[0]}.json); delete that file to run it again")
        return 0
    RUN[todo[0]](rc)
    write_card(rc)
    out = _paths(rc)[0]
    if out.resolve().is_relative_to(ROOT):
        subprocess.run(["git", "status", "--short", str(out)], cwd=ROOT)
    return 0


if __name__ == "__main__":
    sys.exit(main())

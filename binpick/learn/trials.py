"""Grasp trials: the cell's own hand tries grasps in piles, and the simulator judges each one.

Each scene is a pile as `binpick dataset` makes them, seen from the observation pose; then part of it is taken
away, it settles and it is seen again. On each view, candidates come from three sources: GraspVDN's proposals,
the analytic baseline's and the ground-truth labeller's, so that the failures are the mistakes the proposers
really make. Every candidate goes through the cell's checks and planner. A trial puts the arm at the candidate's
pre-grasp (data, not the cell: the move there is skipped), then runs the cell's own descent, close and lift under
motor control with the same fingers, force and speeds, and shakes the wrist. Success: a part is still between the
fingers after the shake. A failure gets its cause from the cell's forensics. The world is restored after each
trial, so every trial of a view starts from the pile the image shows.

One .npz per scene, written atomically (a rerun resumes). It holds the images, the labeller's vector labels in
the dataset's layout (so trial scenes also train GraspVDN), and one row per trial (TRIAL_COLUMNS).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from binpick.config import Config
from binpick.core.errors import BinpickError
from binpick.learn import scene_file
from binpick.learn.scenes import DatasetSpec
from binpick.perception.trial_rows import COL, TRIAL_COLUMNS

# "unlabelled": the two proposers' candidates on objects the labeller marked nothing on (against a neighbour or a
# wall), so that the grasps seen to hold there teach GraspVDN the objects its labels miss.
SOURCES = ("graspvdn", "analytic", "truth", "unlabelled")


VISIBLE_PX = 30  # a part counts as seen with this many pixels in the view (as evaluate counts them)
VISIBLE_COLUMNS = ("view", "body", "pixels", "label")  # label: 0 none, 1 a clear grasp, 2 only grasps that nudge
PER_PART_SOURCES = ("truth", "graspvdn", "analytic")  # per_part: each part's best label and each proposer's best


@dataclass(frozen=True)
class TrialSpec(DatasetSpec):
    per_source: int = 3  # trials per source per view
    top_k: int = 10  # drawn from each source's best top_k, the best always among them
    stages: int = 2  # pile states per scene
    # Per part instead (issue 38's coverage check): on every part in view, its best label and the best grasp
    # each proposer aims at it; a part is feasible where any of them holds.
    per_part: bool = False

    @property
    def per_scene(self) -> int:
        if self.per_part:
            return 14 * len(PER_PART_SOURCES) * self.stages  # about 14 parts in view on average, 4-30 in a pile
        return self.per_source * len(SOURCES) * self.stages


def trial_path(out: Path, index: int) -> Path:
    return out / f"trials_{index:05d}.npz"


def cause_names() -> tuple[str, ...]:
    from binpick.cell.referee.forensics import CAUSES

    return (*CAUSES, "other", "reflex")  # reflex last: older trial files keep their indices


def _truth_grasps(wc, rng):
    from binpick.cell.referee import labeller as make_labeller
    from binpick.learn.scenes import label_source, true_grasps

    labeller = make_labeller(wc)
    truth = label_source(wc, labeller, rng)
    return truth, true_grasps(truth)


def _sample(grasps: list, k: int, rng: np.random.Generator, top_k: int = 10) -> list[tuple[int, object]]:
    """The best grasp and k - 1 more drawn from the next best: the ones a cell would try."""
    top = grasps[:top_k]
    if not top:
        return []
    rest = rng.choice(np.arange(1, len(top)), size=min(k - 1, len(top) - 1), replace=False) if len(top) > 1 else []
    return [(int(r), top[int(r)]) for r in [0, *sorted(int(x) for x in rest)]]


def _on_unlabelled(referee, sources: dict, labelled: set[int]) -> list:
    """The proposers' candidates whose nearest object has no label, the two proposers' interleaved."""
    pools = []
    for name in ("graspvdn", "analytic"):
        pool = []
        for g in sources[name]:
            target = referee.object_at(g.position)
            if target is not None and target.body not in labelled:
                pool.append(g)
        pools.append(pool)
    mixed = [g for pair in zip(*pools) for g in pair]
    longer = max(pools, key=len)
    return mixed + longer[len(mixed) // 2 :]


def _candidates(referee, sources: dict, rng, spec: TrialSpec, visible: list[int]) -> list[tuple]:
    """(source index, rank, grasp, target) to try. Per source: each one's sampled best. Per part: on each part in
    view, the best of each of PER_PART_SOURCES that aims at it."""
    if not spec.per_part:
        picks = [(s, _sample(sources[name], spec.per_source, rng, spec.top_k)) for s, name in enumerate(SOURCES)]
        return [(s, r, g, referee.object_at(g.position)) for s, sampled in picks for r, g in sampled]
    out = []
    for name in PER_PART_SOURCES:
        first: dict[int, tuple[int, object, object]] = {}
        for r, g in enumerate(sources[name]):
            target = referee.object_at(g.position)
            if target is not None and target.body in visible and target.body not in first:
                first[target.body] = (r, g, target)
        out += [(SOURCES.index(name), *first[b]) for b in visible if b in first]
    return out


def _trial_rows(cell, view: int, frame, candidates, where: np.ndarray) -> list[list[float]]:
    """A trial of each candidate; `where` holds each object's context (dataset.context_rows)."""
    from binpick.cell.referee.trial import trial
    from binpick.core.geometry import project, transform

    names = cause_names()
    context = {int(r[0]): [float(x) for x in r[1:]] for r in where}
    cam_from_world = np.linalg.inv(frame.cam_to_world)
    rows = []
    for s, rank_, g, target in candidates:
        t0 = time.perf_counter()
        out = trial(cell, g, target)
        if out is None:
            continue
        uv = project(transform(cam_from_world, g.position), frame.intrinsics)
        R = out["rotation"]
        rows.append([
            view, s, rank_, *uv, *g.position, *R[:, 1], *R[:, 2], g.width_m, g.score, float(out["success"]),
            -1 if out["cause"] is None else names.index(out["cause"]), -1 if target is None else target.body,
            out["held"], time.perf_counter() - t0, *context.get(-1 if target is None else target.body, [-1.0] * 4),
        ])  # fmt: skip
    return rows


def visible_rows(view: int, mask: np.ndarray, objects: list[int], truth) -> list[list[float]]:
    """VISIBLE_COLUMNS for each object with VISIBLE_PX or more pixels in the view, and its labels' kind."""
    ids, counts = np.unique(mask[mask >= 0], return_counts=True)
    px = dict(zip(ids.tolist(), counts.tolist()))
    kind = {}
    for g in truth:
        kind[g.body] = 1 if not g.nudges or kind.get(g.body) == 1 else 2
    return [[view, b, px[b], kind.get(b, 0)] for b in objects if px.get(b, 0) >= VISIBLE_PX]


def generate_trials(cfg: Config, spec: TrialSpec, index: int, proposers: dict | None = None) -> dict[str, np.ndarray]:
    """One scene's views, labels and trials."""
    from binpick.cell import Cell
    from binpick.cell.sensing import perception_request
    from binpick.learn.scenes import SceneViews, context_rows, fitting, random_light, thin
    from binpick.perception import pipeline
    from binpick.perception.analytic import AnalyticConfig
    from binpick.perception.factory import build_proposer

    rng = np.random.default_rng([spec.seed_offset, index, 11])
    cfg = cfg.model_copy(deep=True)
    cfg.seed = 50_000_000 + spec.seed_offset * 100_000 + index  # a stream apart from the dataset's and the runs'
    cfg.scene.objects = int(rng.integers(spec.min_objects, spec.max_objects + 1))
    cfg.scene.object_set = spec.object_set
    proposers = proposers or {"graspvdn": build_proposer(cfg.perception), "analytic": build_proposer(AnalyticConfig())}
    cell = fitting(lambda c: Cell(c, proposers["graspvdn"]), cfg, spec.min_objects)
    wc, referee = cell.workcell, cell.referee
    views, trials, seen = SceneViews(cfg), [], []
    try:
        for stage in range(spec.stages):
            if stage > 0:
                thin(wc, rng)
            if not referee.in_source():
                break
            truth, truth_grasps = _truth_grasps(wc, rng)
            where = context_rows(wc)
            wc.recolour(rng)
            wc.reset_arm(wc.q_observe)
            T_cam = wc.camera_pose()
            frame = wc.render(T_cam, rng, light=random_light(rng))
            view = views.add(wc, frame, T_cam, truth, where)
            req = perception_request(wc, frame, cfg.perception.max_grasps)
            sources = {
                name: pipeline.propose(req, proposers[name], cfg.perception, cfg.checks).grasps
                for name in ("graspvdn", "analytic")
            }
            sources["truth"] = pipeline.screened(req, truth_grasps, cfg.checks)
            if not spec.per_part:  # per part, every part in view gets its own candidates
                sources["unlabelled"] = _on_unlabelled(referee, sources, {g.body for g in truth})
            in_view = visible_rows(view, views.masks[view], [o.body for o in referee.in_source()], truth)
            seen += in_view
            chosen = _candidates(referee, sources, rng, spec, [int(r[1]) for r in in_view])
            trials += _trial_rows(cell, view, frame, chosen, where)
    finally:
        cell.close()
    rows = np.asarray(trials, np.float32).reshape(-1, len(TRIAL_COLUMNS))
    visible = np.asarray(seen, np.float32).reshape(-1, len(VISIBLE_COLUMNS))
    return views.arrays(trials=rows, visible=visible, objects=np.int32(cfg.scene.objects))


_PROPOSERS: dict = {}


def _work(args) -> tuple[int, int]:
    cfg, spec, out, index = args
    from binpick.core.quiet import quiet_stdout
    from binpick.perception.analytic import AnalyticConfig
    from binpick.perception.factory import build_proposer

    if not _PROPOSERS:  # one model load per worker process, not per scene
        _PROPOSERS.update(graspvdn=build_proposer(cfg.perception), analytic=build_proposer(AnalyticConfig()))
    with quiet_stdout():
        data = generate_trials(cfg, spec, index, _PROPOSERS)
    scene_file.save(data, trial_path(out, index))
    return index, len(data["trials"])


def build_trials(
    cfg: Config, spec: TrialSpec, out: Path, trials: int, workers: int, progress=None, ray: str | None = None
) -> dict:
    """Run the scenes whose files are missing until about `trials` trials are on disk (resumable), over
    worker processes or, with `ray`, as Ray tasks (as the sweeps do)."""
    from binpick.learn.scenes import build_scenes
    from binpick.sim.objects import list_object_set

    if cfg.perception.proposer != "graspvdn":
        raise BinpickError("binpick trials draws from GraspVDN's proposals: use perception.proposer=graspvdn")
    list_object_set(spec.object_set)
    t0 = time.perf_counter()
    scenes = math.ceil(trials / spec.per_scene)
    work = lambda i: (cfg, spec, out, i)  # noqa: E731  (each scene's payload, as build_dataset's)
    made = build_scenes("binpick.learn.trials:_work", out, scenes, trial_path, work, workers, progress, ray)
    elapsed = time.perf_counter() - t0
    summary = summarize_trials(out)
    summary["trials_per_s"] = round(made / elapsed, 2) if made else None
    return summary


def load_trials(root: Path) -> list[Path]:
    files = sorted(Path(root).glob("trials_*.npz"))
    if not files:
        raise BinpickError(f"no trials in {root}; make some with: binpick trials --trials N --out {root}")
    return files


def summarize_trials(root: Path) -> dict:
    """Trials on disk: how many, the success rate per source, and the failures by cause."""
    names = cause_names()
    by_source = {s: [0, 0] for s in SOURCES}
    causes: dict[str, int] = {}
    for f in load_trials(root):
        t = scene_file.read(f, ("trials",))["trials"]
        for row in t:
            s = SOURCES[int(row[COL["source"]])]
            by_source[s][0] += 1
            by_source[s][1] += int(row[COL["success"]])
            if row[COL["success"]] < 0.5:
                name = names[int(row[COL["cause"]])] if row[COL["cause"]] >= 0 else "other"
                causes[name] = causes.get(name, 0) + 1
    total = sum(n for n, _ in by_source.values())
    return dict(
        trials=total,
        success=round(sum(k for _, k in by_source.values()) / max(total, 1), 3),
        by_source={s: dict(trials=n, success=round(k / n, 3) if n else None) for s, (n, k) in by_source.items()},
        failures=dict(sorted(causes.items(), key=lambda kv: -kv[1])),
    )

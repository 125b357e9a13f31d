"""Training data from the simulator: cluttered piles, wrist-camera views and ground-truth vector labels.

Joins sim (piles, rendering, the mesh-based grasp labeller) with the GraspVDN label definition. Each
scene is a pile of a random size, seen from the observation pose and from perturbed poses and heights
under random lighting and colours; then part of the pile is removed, it settles, and it is seen again, as
the cell sees it mid-episode. One compressed .npz per scene, written atomically, so a run that stops can
resume where it was.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from binpick.config import Config
from binpick.core.errors import BinpickError
from binpick.core.geometry import project, top_down_camera, transform
from binpick.learn import scene_file

VIEWS_PER_STAGE = 4
STAGES = 3
MAX_TILT_RAD = 0.12  # within Eq. 1's 0.15 rad of the optical axis, so top-down labels stay valid
APPROACH_MAX_RAD = 0.15  # Eq. 1
SETTLE_S = 1.5  # after part of a pile is taken away
CONTEXT_COLUMNS = ("view", "body", "pinned", "touching", "walled", "shape")  # per view, each object in the source
LABEL_COLUMNS = ("view", "u", "v", "du", "dv", "score", "body", "depth_m", "width_m", "opening_m")


@dataclass(frozen=True)
class DatasetSpec:
    object_set: str = "random_train"
    min_objects: int = 4
    max_objects: int = 30
    seed_offset: int = 0


def scene_path(out: Path, index: int) -> Path:
    return out / f"scene_{index:05d}.npz"


def random_light(rng: np.random.Generator) -> dict:
    d = rng.normal(size=3)
    d[2] = abs(d[2]) + 1.0
    return dict(
        lightDirection=(d / np.linalg.norm(d)).tolist(),
        lightColor=rng.uniform(0.7, 1.0, 3).tolist(),
        lightAmbientCoeff=float(rng.uniform(0.3, 0.8)),
        lightDiffuseCoeff=float(rng.uniform(0.3, 0.8)),
        lightSpecularCoeff=float(rng.uniform(0.0, 0.3)),
        shadow=int(rng.uniform() < 0.5),
    )


def _view_pose(wc, rng: np.random.Generator, nominal: bool) -> np.ndarray:
    """A camera pose near the observation pose: shifted, higher or lower, slightly tilted."""
    T = top_down_camera(wc.source.center, wc.cfg.motion.observe_height_m)
    if nominal:
        return T
    tilt = Rotation.from_rotvec(np.append(rng.normal(size=2), 0) * MAX_TILT_RAD / 2.5)
    tilt = Rotation.from_rotvec(np.clip(tilt.as_rotvec(), -MAX_TILT_RAD, MAX_TILT_RAD))
    T[:3, :3] = tilt.as_matrix() @ T[:3, :3]
    T[:3, 3] += [*rng.uniform(-0.05, 0.05, 2), rng.uniform(-0.15, 0.1)]
    return T


def _labels_in_view(grasps, cam_to_world: np.ndarray, intr, view: int) -> np.ndarray:
    """Vector labels {m', u', s} (Eq. 3) of the grasps whose approach is near the optical axis (Eq. 1)."""
    axis = cam_to_world[:3, 2]
    if np.arccos(np.clip(-axis[2], -1, 1)) > APPROACH_MAX_RAD:  # approach is world -z for these grasps
        return np.zeros((0, len(LABEL_COLUMNS)), np.float32)
    cam_from_world = np.linalg.inv(cam_to_world)
    rows = []
    for g in grasps:
        m = transform(cam_from_world, g.center)
        o = transform(cam_from_world, g.center + 0.02 * g.opening)
        uv, uv_o = project(m, intr), project(o, intr)
        if not (0 <= uv[0] < intr.width and 0 <= uv[1] < intr.height) or m[2] <= 0:
            continue
        du = (uv_o - uv) / max(np.linalg.norm(uv_o - uv), 1e-9)
        rows.append([view, uv[0], uv[1], du[0], du[1], g.score, g.body, m[2], g.width_m, g.opening_m])
    return np.asarray(rows, np.float32).reshape(-1, len(LABEL_COLUMNS))


def context_rows(wc) -> np.ndarray:
    """The context of every object in the source (CONTEXT_COLUMNS after the view), for evaluate's breakdown."""
    from binpick.cell.referee import Referee, contexts
    from binpick.perception.trial_rows import SHAPES

    parts = [o.body for o in Referee(wc).in_source()]
    rows = [[c.body, c.pinned, c.touching, c.walled, SHAPES.index(c.shape)]
            for c in contexts(wc.world.client, parts, wc.source.bodies)]  # fmt: skip
    return np.asarray(rows, np.float32).reshape(-1, len(CONTEXT_COLUMNS) - 1)


def label_source(wc, labeller, rng: np.random.Generator):
    """Ground-truth grasps on every object still in the source tote."""
    from binpick.cell.referee import Referee

    return labeller.label([o.body for o in Referee(wc).in_source()], list(wc.source.bodies), rng)


def fitting(make, cfg: Config, min_objects: int):
    """make(cfg), with five objects fewer each time that draw of objects does not fit (cfg changes in place)."""
    while True:
        try:
            return make(cfg)
        except BinpickError:
            if cfg.scene.objects <= min_objects:
                raise
            cfg.scene.objects = max(min_objects, cfg.scene.objects - 5)


def thin(wc, rng: np.random.Generator) -> None:
    """Take a quarter to a half of the pile away and let the rest settle, as the cell sees it mid-episode."""
    gone = rng.choice(len(wc.objects), size=int(len(wc.objects) * rng.uniform(0.25, 0.5)), replace=False)
    for i in sorted(gone, reverse=True):
        wc.world.remove(wc.objects.pop(i).body)
    wc.world.step(int(SETTLE_S / wc.world.dt))


def true_grasps(truth) -> list:
    """The labeller's grasps as the cell's Grasps: top down, opened as far as the label says."""
    from binpick.perception.grasp import Grasp, top_down_rotation

    return [Grasp(g.center, top_down_rotation(g.opening[:2]), g.opening_m, g.score) for g in truth]


def generate_scene(cfg: Config, spec: DatasetSpec, index: int) -> dict[str, np.ndarray]:
    """One scene: STAGES pile states x VIEWS_PER_STAGE views, with labels per view."""
    from binpick.cell.referee import labeller as make_labeller
    from binpick.cell.workcell import Workcell

    rng = np.random.default_rng([spec.seed_offset, index, 7])
    n = int(rng.integers(spec.min_objects, spec.max_objects + 1))
    cfg = cfg.model_copy(deep=True)
    cfg.seed = spec.seed_offset * 100_000 + index
    cfg.scene.objects = n
    cfg.scene.object_set = spec.object_set
    wc = fitting(Workcell, cfg, spec.min_objects)
    try:
        labeller = make_labeller(wc)  # labels follow the stroke
        views = SceneViews(cfg)
        for stage in range(STAGES):
            if stage > 0:
                thin(wc, rng)
            grasps = label_source(wc, labeller, rng)
            where = context_rows(wc)
            wc.recolour(rng)
            for v in range(VIEWS_PER_STAGE):
                T_cam = _view_pose(wc, rng, nominal=(v == 0))
                q = wc.ik(wc.tcp_for_camera(T_cam), wc.q_observe)
                if q is None:
                    continue
                wc.reset_arm(q)
                T_cam = wc.camera_pose()
                views.add(wc, wc.render(T_cam, rng, light=random_light(rng)), T_cam, grasps, where)
    finally:
        wc.close()
    return views.arrays(objects=np.int32(cfg.scene.objects))


class SceneViews:
    """The views of one scene and what every scene file keeps beside each: its pose, the labels in it (Eq. 3),
    what each pixel sees and the context of every object in the source (the last two for judging only)."""

    def __init__(self, cfg: Config):
        from binpick.sim import camera

        self.camera, self.intr = cfg.camera, camera.intrinsics(cfg.camera)
        self.rgb, self.depth, self.poses, self.labels, self.masks, self.context = [], [], [], [], [], []

    def add(self, wc, frame, T_cam: np.ndarray, grasps, where: np.ndarray) -> int:
        from binpick.sim import camera

        view = len(self.rgb)
        self.rgb.append(frame.rgb)
        self.depth.append(frame.depth_m.astype(np.float16))
        self.poses.append(T_cam)
        self.labels.append(_labels_in_view(grasps, T_cam, self.intr, view))
        self.masks.append(camera.body_mask(wc.world.client, self.camera, T_cam))
        self.context.append(np.column_stack([np.full(len(where), view), where]))
        return view

    def arrays(self, **extra) -> dict[str, np.ndarray]:
        empty = np.zeros((0, len(LABEL_COLUMNS)), np.float32)
        return dict(
            rgb=np.stack(self.rgb),
            depth=np.stack(self.depth),
            cam_to_world=np.stack(self.poses).astype(np.float32),
            K=self.intr.K.astype(np.float32),
            labels=np.concatenate(self.labels) if self.labels else empty,
            masks=np.stack(self.masks),
            context=np.concatenate(self.context).astype(np.float32).reshape(-1, len(CONTEXT_COLUMNS)),
            **extra,
        )


def write_scene(cfg: Config, spec: DatasetSpec, out: Path, index: int) -> int:
    """Generate and save one scene atomically; returns the number of labels."""
    data = generate_scene(cfg, spec, index)
    scene_file.save(data, scene_path(out, index))
    return len(data["labels"])


def _work(args) -> tuple[int, int]:
    cfg, spec, out, index = args
    from binpick.core.quiet import quiet_stdout

    with quiet_stdout():
        return index, write_scene(cfg, spec, out, index)


def build_dataset(cfg: Config, spec: DatasetSpec, out: Path, scenes: int, workers: int, progress=None) -> dict:
    """Generate the scenes not yet on disk (resumable) over the sweep's worker processes."""
    from binpick.sim.objects import list_object_set

    list_object_set(spec.object_set)  # a bad set fails here, in one line, not inside a worker
    build_scenes(
        "binpick.learn.scenes:_work", out, scenes, scene_path, lambda i: (cfg, spec, out, i), workers, progress
    )
    return summarize(out)


def build_scenes(task: str, out: Path, count: int, path_of, payload, workers: int, progress=None, ray=None) -> int:
    """Run `task(payload(i))` for each scene i < count whose file `path_of(out, i)` is missing, over worker
    processes or, with `ray`, as Ray tasks (as the sweeps run them). A task returns (i, how many things it made);
    returns their sum. Scenes that failed are reported in one line once the others are done."""
    from binpick.core.parallel import run_tasks

    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".tmp_*"):
        stale.unlink()
    todo = [i for i in range(count) if not path_of(out, i).exists()]
    done, made = count - len(todo), 0
    if progress is not None:
        progress(done, count)
    failed = []

    def tick(outcome) -> None:
        nonlocal done, made
        done += outcome.ok
        if outcome.ok:
            made += outcome.value[1]
        else:
            failed.append(f"scene {outcome.key}: {outcome.error}")
        if progress is not None:
            progress(done, count)

    tasks = [(str(i), payload(i)) for i in todo]
    if ray and tasks:
        from binpick.core import ray_backend

        ray_backend.connect(ray)
        ray_backend.run_tasks(ray, tasks, tick, task)
    else:
        run_tasks(task, tasks, workers, tick)
    if failed:
        raise BinpickError(f"{len(failed)} scenes failed (rerun to retry them); first: {failed[0]}")
    return made


def load_scenes(root: Path) -> list[Path]:
    """The scenes of a directory: `binpick dataset`'s, and `binpick trials`' (which carry the same views)."""
    files = sorted(Path(root).glob("scene_*.npz")) + sorted(Path(root).glob("trials_*.npz"))
    if not files:
        raise BinpickError(f"no scenes in {root}; make some with: binpick dataset --scenes N --out {root}")
    return files


def summarize(root: Path) -> dict:
    files = load_scenes(root)
    views = labels = 0
    for f in files:
        d = scene_file.read(f, ("rgb", "labels"))
        views += len(d["rgb"])
        labels += len(d["labels"])
    size = sum(f.stat().st_size for f in files)
    return dict(scenes=len(files), images=views, labels=labels, size_mb=round(size / 1e6, 1))


class LabelOracle:
    """A proposer that returns the labeller's ground-truth grasps for the live scene, to check by
    executing them that a labelled grasp is one the cell can pick. It reads the simulator, so it is a
    measuring instrument, not a perception method."""

    def __init__(self):
        self.wc = None

    def __call__(self, req):
        from binpick.cell.referee import labeller

        wc = self.wc
        truth = label_source(wc, labeller(wc), np.random.default_rng(0))
        truth.sort(key=lambda g: -g.score)
        return true_grasps(truth)


def verify_labels(cfg: Config, seeds: list[int]) -> dict:
    """Execute the labelled grasps in full cell episodes; the share that succeed is the agreement."""
    from binpick.cell import Cell

    attempts = successes = 0
    cfg = cfg.model_copy(deep=True)
    cfg.compute.clock = "measured"  # the oracle's ray casting is not perception time
    for seed in seeds:
        cfg.seed = seed
        oracle = LabelOracle()
        cell = Cell(cfg, proposer=oracle)
        oracle.wc = cell.workcell
        try:
            cell.run()
            executed = [e for e in cell.progress().events if e.executed]
            attempts += len(executed)
            successes += sum(e.outcome == "success" for e in executed)
        finally:
            cell.close()
    return dict(seeds=list(seeds), executed=attempts, succeeded=successes, agreement=successes / max(attempts, 1))

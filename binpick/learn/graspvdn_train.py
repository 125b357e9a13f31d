"""Training GraspVDN on scenes from `binpick dataset`: Eq. 9's loss, Adam with LR steps, the random
affine augmentation, and the accuracy metric (Eq. 17-18) on a validation split every epoch.

Checkpoints carry the model and training configs, the optimiser state and the history, so training
resumes from `last.pt` and any checkpoint loads into the network it fits. The curve goes beside them.
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field

from binpick.core.errors import BinpickError
from binpick.learn import scene_file
from binpick.perception.graspvdn import checkpoint, curve, decode
from binpick.perception.graspvdn.inputs import normalise, warp
from binpick.perception.graspvdn.labels import (
    VectorLabel,
    apply_points,
    compose,
    input_to_map,
    invert,
    random_affine,
    resize_matrix,
    targets,
)
from binpick.perception.graspvdn.model import GraspVDN, ModelConfig
from binpick.perception.proposers import MODALITIES
from binpick.perception.trial_rows import COL, SHAPES

FORMAT = "binpick-graspvdn-1"
DETECT_RADIUS_PX = 3.0  # on the output map: a peak this close to an object's labelled grasp detects it
VERIFIED_RADIUS_PX = 6.0  # image pixels (about 1 cm at the observation height): a failed trial's reach
MIN_VISIBLE_PX = 30  # an object showing fewer pixels is not counted as seen
# evaluate's breakdown: every seen object; by context (another rests on it, it touches another, it leans on a
# wall, or none); by shape; with labels or without.
CLASSES = ("all", "free", "touching", "walled", "pinned", *SHAPES, "labelled", "unlabelled")
VERIFIED_SCORE = 1.0  # above any label's 1.1 - mu (at most 0.9): a grasp seen to hold is its object's peak


class TrainConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    model: ModelConfig = ModelConfig()
    epochs: int = Field(30, ge=1, description="zeta in Eq. 9.")
    batch_size: int = Field(16, ge=1)
    lr: float = Field(1e-3, gt=0, description="Base learning rate (the paper's).")
    lr_steps: tuple[float, float] = Field(
        (0.8, 0.9), description="Epoch fractions where LR drops 10x (160/200, 180/200)."
    )
    omega: float = Field(1.0, ge=0, description="omega in Eq. 9.")
    sigma_px: float = Field(
        2.0, gt=0, description="Gaussian sigma in output pixels (Eq. 4); the paper uses 5 on 96x96."
    )
    max_rotation_rad: float = Field(np.pi, ge=0, description="Augmentation: rotation range of T.")
    scale_range: tuple[float, float] = Field((0.85, 1.15), description="Augmentation: scale range of T.")
    nudge_labels: bool = Field(
        False,
        description="Train on the labeller's grasps that nudge a neighbour (score below 0) too. Off: under the "
        "collision reflex they held 0.06 of their trials against 0.56 for clear ones (records/rounds/r38).",
    )
    threads: int = Field(0, ge=0, description="torch threads; 0 leaves torch's default.")
    seed: int = 0


class SceneImages:
    """Every view of every scene in a directory, normalised for one modality, with its vector labels.

    Scenes from `binpick trials` also carry grasps the hand tried. Those feed back into the labels: a grasp
    seen to hold is a positive of its object, scored above any label, even where the labeller marked nothing
    (under or against a neighbour); one seen to fail removes the labels within VERIFIED_RADIUS_PX of it.
    """

    def __init__(
        self, files: list[Path], modality: str, verified: bool = True, truth: bool = False, nudges: bool = False
    ):
        self.inputs, self.labels = [], []
        self.verified = [0, 0]  # positives added, labels removed
        self.masks, self.context = [], []  # with truth: what each pixel sees, and each object's context
        for f in files:
            wanted = ("trials", "cam_to_world", "K") if verified else ()
            wanted += ("masks", "context") if truth else ()
            d = scene_file.read(f, ("rgb", "depth", "labels"), optional=wanted)
            rgb, depth, lab = d["rgb"], d["depth"], d["labels"]
            tried = d["trials"] if verified and "trials" in d else None
            poses, K = (d["cam_to_world"], d["K"]) if tried is not None else (None, None)
            masks, context = (d["masks"], d["context"]) if truth and "masks" in d else (None, None)
            for v in range(len(rgb)):
                if truth:
                    self.masks.append(None if masks is None else masks[v])
                    self.context.append(None if context is None else context[context[:, 0] == v, 1:])
                self.inputs.append(normalise(rgb[v], depth[v], modality))
                rows = lab[lab[:, 0] == v]
                if not nudges:
                    rows = rows[rows[:, 5] >= 0]  # a nudging grasp scores below 0 (sim/grasp_truth.py)
                labels = [VectorLabel(r[1], r[2], r[3], r[4], r[5], int(r[6])) for r in rows]
                if tried is not None:
                    labels = self._feedback(labels, tried[tried[:, 0] == v], poses[v], K)
                self.labels.append(labels)
        self.image_hw = self.inputs[0].shape[:2] if self.inputs else (0, 0)

    def _feedback(self, labels: list[VectorLabel], tried: np.ndarray, cam_to_world, K) -> list[VectorLabel]:
        """Labels with the verified outcomes of the trials on the same view."""
        ok = tried[:, COL["success"]] > 0.5
        failed = tried[~ok][:, [COL["u"], COL["v"]]]
        if len(failed):
            uv = np.array([(g.u, g.v) for g in labels]).reshape(-1, 2)
            near = np.linalg.norm(uv[:, None] - failed[None], axis=-1).min(axis=1) <= VERIFIED_RADIUS_PX
            self.verified[1] += int(near.sum())
            labels = [g for g, n in zip(labels, near) if not n]
        cam_from_world = np.linalg.inv(np.asarray(cam_to_world, float))
        for row in tried[ok]:
            at, opening = row[COL["x"] : COL["x"] + 3].astype(float), row[COL["ox"] : COL["ox"] + 3].astype(float)
            a, b = (cam_from_world[:3, :3] @ x + cam_from_world[:3, 3] for x in (at, at + 0.02 * opening))
            du = (b[:2] / b[2] - a[:2] / a[2]) * np.diag(K)[:2]
            du /= max(float(np.linalg.norm(du)), 1e-9)
            labels.append(
                VectorLabel(row[COL["u"]], row[COL["v"]], du[0], du[1], VERIFIED_SCORE, int(row[COL["held"]]))
            )
            self.verified[0] += 1
        return labels

    def __len__(self) -> int:
        return len(self.inputs)

    def sample(self, i: int, cfg: TrainConfig, rng: np.random.Generator | None):
        """Input, H, S and m* for image i; with an rng, through a random T (Eq. 5)."""
        m = cfg.model
        affine = resize_matrix(self.image_hw, m.input_hw)
        if rng is not None:
            affine = compose(random_affine(rng, m.input_hw, cfg.max_rotation_rad, cfg.scale_range), affine)
        x = warp(self.inputs[i], affine, m.input_hw)
        heat, scalar, centres = targets(self.labels[i], affine, m.shrink, m.output_hw, cfg.sigma_px)
        return x, heat[None], scalar, centres


def loss_fn(heat_hat, scalar_hat, heat, scalar, epoch: int, cfg: TrainConfig) -> torch.Tensor:
    """Eq. 9: L = MSE(H) + omega * (epoch / zeta) * MSE(S)."""
    mse = torch.nn.functional.mse_loss
    return mse(heat_hat, heat) + cfg.omega * (epoch / cfg.epochs) * mse(scalar_hat, scalar)


def _batch(data: SceneImages, idx, cfg: TrainConfig, rng):
    items = [data.sample(i, cfg, rng) for i in idx]
    x, h, s = (torch.from_numpy(np.stack([it[k] for it in items])) for k in range(3))
    return x, h, s, [it[3] for it in items]


def evaluate(model: GraspVDN, data: SceneImages, cfg: TrainConfig, threshold: float | None = None) -> dict:
    """Validation loss at the final epoch's weighting, and accuracy A and mean E (Eq. 17-18)."""
    threshold = threshold or getattr(model, "meta", {}).get("peak_threshold", decode.PEAK_THRESHOLD)
    model.eval()
    errors, losses, hits = [], [], []
    classes = {k: [0, 0] for k in CLASSES}
    with torch.no_grad():
        for start in range(0, len(data), cfg.batch_size):
            idx = range(start, min(start + cfg.batch_size, len(data)))
            x, h, s, centres = _batch(data, idx, cfg, None)
            hh, ss = model(x)
            losses.append(float(loss_fn(hh, ss, h, s, cfg.epochs, cfg)) * len(idx))
            for b, i in enumerate(idx):
                found = decode.peaks(hh[b, 0].numpy(), ss[b].numpy(), threshold)
                pred = np.array([(p.x, p.y) for p in found]).reshape(-1, 2)
                errors.append(decode.total_error(centres[b], pred, cfg.model.output_hw))
                hits += detected(data.labels[i], pred, data.image_hw, cfg)
                if data.masks and data.masks[i] is not None:
                    found_on(classes, data, i, pred, cfg)
    model.train()
    detected_objects, labelled_objects = (sum(v) for v in zip(*hits)) if hits else (0, 0)
    return dict(
        by_class={k: dict(objects=n, recall=round(d / n, 3)) for k, (d, n) in classes.items() if n},
        loss=sum(losses) / max(len(data), 1),
        accuracy=decode.accuracy(errors),
        mean_error=float(np.mean(errors)) if errors else float("nan"),
        recall=detected_objects / labelled_objects if labelled_objects else float("nan"),
        labelled_objects=labelled_objects,
    )


def detected(labels: list[VectorLabel], pred: np.ndarray, image_hw, cfg: TrainConfig) -> list[tuple[int, int]]:
    """(detected, 1) for each object with a ground-truth grasp in the image: detected when a predicted peak
    lies within DETECT_RADIUS_PX of one of its labelled grasp centres, on the output map."""
    if not labels:
        return []
    to_map = compose(input_to_map(cfg.model.shrink), resize_matrix(image_hw, cfg.model.input_hw))
    centres = apply_points(to_map, [(g.u, g.v) for g in labels])
    bodies = np.array([g.body for g in labels])
    out = []
    for body in np.unique(bodies):
        mine = centres[bodies == body]
        near = len(pred) and np.linalg.norm(mine[:, None, :] - pred[None, :, :], axis=-1).min() <= DETECT_RADIUS_PX
        out.append((int(bool(near)), 1))
    return out


def found_on(classes: dict, data: SceneImages, i: int, pred: np.ndarray, cfg: TrainConfig) -> None:
    """Tally, for every object the camera sees in image i, whether a peak lies on it (within 2 image pixels
    of its pixels), under each class it belongs to: its context, its shape, and whether it has labels."""
    mask = data.masks[i]
    to_map = compose(input_to_map(cfg.model.shrink), resize_matrix(data.image_hw, cfg.model.input_hw))
    at = np.round(apply_points(invert(to_map), pred)).astype(int).reshape(-1, 2) if len(pred) else np.zeros((0, 2))
    h, w = mask.shape
    seen = set()
    for u, v in at:
        seen |= set(np.unique(mask[max(v - 2, 0) : min(v + 3, h), max(u - 2, 0) : min(u + 3, w)]).tolist())
    labelled = {g.body for g in data.labels[i]}
    for body, pinned, touching, walled, shape in data.context[i]:
        if int((mask == int(body)).sum()) < MIN_VISIBLE_PX:
            continue
        keys = ["all", "pinned" if pinned else "touching" if touching else "walled" if walled else "free"]
        keys += [SHAPES[int(shape)], "labelled" if int(body) in labelled else "unlabelled"]
        for k in keys:
            classes[k][0] += int(int(body) in seen)
            classes[k][1] += 1


def save(path: Path, model, cfg: TrainConfig, **extra) -> None:
    state = dict(format=FORMAT, model_config=cfg.model.model_dump(), train_config=cfg.model_dump(), **extra)
    state["state_dict"] = model.state_dict()
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    tmp.replace(path)


def calibrate_threshold(model: GraspVDN, data: SceneImages, cfg: TrainConfig) -> tuple[float, float]:
    """The heatmap peak threshold with the best accuracy A on held-out images, and that accuracy."""
    best = (decode.PEAK_THRESHOLD, -1.0)
    for t in (0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5):
        a = evaluate(model, data, cfg, threshold=t)["accuracy"]
        if a > best[1]:
            best = (t, a)
    return best


def export_fp16(src: Path, dst: Path, peak_threshold: float | None = None) -> int:
    """The shipped form: weights in fp16 plus the configs and history; returns its size in bytes."""
    ck = checkpoint.read(src)
    keep = {k: ck[k] for k in ("format", "model_config", "train_config", "history", "epoch") if k in ck}
    if peak_threshold is not None:
        keep["peak_threshold"] = peak_threshold
    keep["state_dict"] = {k: (v.half() if v.is_floating_point() else v) for k, v in ck["state_dict"].items()}
    dst.parent.mkdir(parents=True, exist_ok=True)
    torch.save(keep, dst)
    return dst.stat().st_size


def init_from(model: GraspVDN, path: Path) -> None:
    """Warm-start from another checkpoint, e.g. an rgbd model for an rgb or depth one: every weight that
    fits is copied, and the first convolution keeps the input channels the two modalities share."""
    ck = checkpoint.read(path)
    src_mod = ck["model_config"].get("modality")
    if src_mod not in MODALITIES:
        raise BinpickError(f"checkpoint {path} has no valid model_config.modality")
    channels = {"rgb": [0, 1, 2], "depth": [3], "rgbd": [0, 1, 2, 3]}
    own = model.state_dict()
    for k, v in ck["state_dict"].items():
        v = v.float()
        if k == "stem.0.weight" and v.shape[1] != own[k].shape[1]:
            if src_mod != "rgbd":
                continue
            v = v[:, channels[model.cfg.modality]]
        if k in own and own[k].shape == v.shape:
            own[k] = v
    model.load_state_dict(own)


def follow_schedule(opt, sched, steps: list[int], lr: float) -> None:
    """A resumed run may be given other --epochs: its LR follows this run's steps from the epoch it resumes at."""
    sched.milestones = Counter(steps)
    for group in opt.param_groups:
        group["lr"] = lr * 0.1 ** sum(m <= sched.last_epoch for m in steps)


def train(
    train_files,
    val_files,
    out: Path,
    cfg: TrainConfig,
    progress=None,
    log=print,
    should_stop=None,
    init: Path | None = None,
) -> dict:
    """Train, validating every epoch; resumes from out/last.pt when it exists. Returns the history."""
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    data = SceneImages(train_files, cfg.model.modality, nudges=cfg.nudge_labels)
    val = SceneImages(val_files, cfg.model.modality, nudges=cfg.nudge_labels)
    log(f"loaded {len(data)} train and {len(val)} val images in {time.perf_counter() - t0:.0f} s")
    if any(data.verified):
        added, removed = data.verified
        log(f"trials: {added} held grasps added as labels, {removed} labels near failed grasps removed")
    model = GraspVDN(cfg.model)
    if init is not None and not (out / "last.pt").exists():
        init_from(model, init)
        log(f"initialised from {init}")
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    steps = [int(f * cfg.epochs) for f in cfg.lr_steps]
    sched = torch.optim.lr_scheduler.MultiStepLR(opt, milestones=steps, gamma=0.1)
    last = out / "last.pt"
    history, start, best = _resume(last, model, opt, sched, steps, cfg, log) if last.exists() else ([], 0, -1.0)
    per_epoch = (len(data) + cfg.batch_size - 1) // cfg.batch_size
    for epoch in range(start, cfg.epochs):
        t_ep = time.perf_counter()
        total = _epoch(model, opt, data, cfg, epoch, per_epoch, progress, should_stop)
        if total is None:
            return history
        sched.step()
        metrics = evaluate(model, val, cfg)
        row = dict(epoch=epoch, train_loss=total / per_epoch, seconds=time.perf_counter() - t_ep, **metrics)
        history.append(row)
        log(
            f"epoch {epoch + 1}/{cfg.epochs}: train loss {row['train_loss']:.4f}, val loss {metrics['loss']:.4f}, "
            f"A {metrics['accuracy']:.3f}, mean E {metrics['mean_error']:.3f} ({row['seconds']:.0f} s)"
        )
        if metrics["accuracy"] >= best:
            best = metrics["accuracy"]
            save(out / "best.pt", model, cfg, history=history, epoch=epoch, best_accuracy=best)
        save(
            last,
            model,
            cfg,
            history=history,
            epoch=epoch,
            best_accuracy=best,
            optimizer=opt.state_dict(),
            scheduler=sched.state_dict(),
        )
        curve.write(out, history)
    return history


def _resume(last: Path, model, opt, sched, steps, cfg: TrainConfig, log) -> tuple[list, int, float]:
    """The model, optimiser and schedule as out/last.pt left them; returns (history, next epoch, best A)."""
    ck = checkpoint.read(last)
    if ck.get("model_config") != cfg.model.model_dump():
        raise BinpickError(f"{last} was trained with another model config; use a new --out")
    try:
        model.load_state_dict(ck["state_dict"])
        opt.load_state_dict(checkpoint.section(ck, "optimizer", last))
        sched.load_state_dict(checkpoint.section(ck, "scheduler", last))
        follow_schedule(opt, sched, steps, cfg.lr)
    except (RuntimeError, ValueError, KeyError) as exc:
        raise BinpickError(f"{last} does not fit this training run ({type(exc).__name__}); use a new --out") from None
    history = checkpoint.section(ck, "history", last, list)
    start, best = checkpoint.section(ck, "epoch", last, int) + 1, ck.get("best_accuracy", -1.0)
    log(f"resumed from {last} at epoch {start}")
    return history, start, best


def _epoch(model, opt, data, cfg: TrainConfig, epoch: int, per_epoch: int, progress, should_stop) -> float | None:
    """One pass over the training images; returns the summed loss, or None when asked to stop."""
    rng = np.random.default_rng([cfg.seed, epoch])  # per epoch, so a resumed run draws what an unbroken one does
    order = rng.permutation(len(data))
    total = 0.0
    for k in range(per_epoch):
        x, h, s, _ = _batch(data, order[k * cfg.batch_size : (k + 1) * cfg.batch_size], cfg, rng)
        hh, ss = model(x)
        loss = loss_fn(hh, ss, h, s, epoch, cfg)
        opt.zero_grad()
        loss.backward()
        opt.step()
        total += float(loss.detach())
        if progress is not None:
            progress(epoch * per_epoch + k + 1, cfg.epochs * per_epoch, f"epoch {epoch + 1} loss {total / (k + 1):.4f}")
        if should_stop is not None and should_stop():
            return None
    return total


def evaluate_checkpoint(checkpoint, modality: str, files: list[Path], peak_threshold: float | None = None) -> dict:
    """Accuracy A and mean E (Eq. 17-18) of a checkpoint on held-out scenes, at its training's sigma and at
    the given peak threshold (default: the one exported with it)."""
    from binpick.perception.graspvdn.proposer import load_model, shipped_checkpoint

    path = Path(checkpoint) if checkpoint else shipped_checkpoint(modality)
    model = load_model(path, None if checkpoint else modality)
    try:
        cfg = TrainConfig(**model.meta.get("train_config", {"model": model.cfg.model_dump()}))
    except Exception as exc:  # pydantic's errors, or a train_config that is not a mapping
        raise BinpickError(f"checkpoint {path} has an invalid train_config ({type(exc).__name__})") from None
    data = SceneImages(files, model.cfg.modality, truth=True)
    t0 = time.perf_counter()
    threshold = peak_threshold or model.meta.get("peak_threshold", decode.PEAK_THRESHOLD)
    result = evaluate(model, data, cfg, threshold=threshold)
    seconds = time.perf_counter() - t0
    return dict(
        checkpoint=str(path),
        modality=model.cfg.modality,
        scenes=len(files),
        images=len(data),
        accuracy=result["accuracy"],
        mean_error=result["mean_error"],
        recall=result["recall"],
        labelled_objects=result["labelled_objects"],
        by_class=result["by_class"],
        threshold=decode.ACCURACY_THRESHOLD,
        peak_threshold=threshold,
        ms_per_image=1e3 * seconds / max(len(data), 1),
    )


def load_train_config(path=None, overrides=(), fields: dict | None = None) -> TrainConfig:
    """GraspVDN's training config (default: the packaged train_cpu.yaml), as load_config loads the cell's."""
    from binpick.config import config_file, load_yaml_model
    from binpick.core.paths import CONFIG_DIR

    return load_yaml_model(TrainConfig, config_file(path) if path else CONFIG_DIR / "train_cpu.yaml", overrides, fields)

"""Training scenes from the simulator: images, labels that land on objects, resumable generation."""

import numpy as np
import pytest

from binpick.config import load_config
from binpick.learn.scenes import LABEL_COLUMNS, STAGES, VIEWS_PER_STAGE, DatasetSpec, build_dataset, scene_path

SPEC = DatasetSpec(object_set="procedural", min_objects=3, max_objects=4, seed_offset=9)


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    out = tmp_path_factory.mktemp("scenes")
    seen = []
    summary = build_dataset(load_config(), SPEC, out, 1, workers=1, progress=lambda d, t: seen.append((d, t)))
    return out, summary, seen


def test_scene_holds_views_and_labels_on_objects(scenes):
    out, summary, _ = scenes
    with np.load(scene_path(out, 0)) as d:
        rgb, depth, labels = d["rgb"], d["depth"], d["labels"]
    assert rgb.shape[1:] == (240, 320, 3) and depth.shape == rgb.shape[:3]
    assert 1 <= len(rgb) <= STAGES * VIEWS_PER_STAGE
    assert labels.shape[1] == len(LABEL_COLUMNS) and len(labels) > 0
    u, v, du, dv, depth_m = labels[:, 1], labels[:, 2], labels[:, 3], labels[:, 4], labels[:, 7]
    assert np.allclose(np.hypot(du, dv), 1.0, atol=1e-4)
    assert np.all((u >= 0) & (u < 320) & (v >= 0) & (v < 240))
    # Each label sits just below the surface the camera sees at its pixel: on an object, not beside it.
    seen = depth[labels[:, 0].astype(int), v.astype(int), u.astype(int)].astype(float)
    assert np.median(depth_m - seen) > 0
    assert np.mean(np.abs(depth_m - seen) < 0.04) > 0.8
    assert summary["scenes"] == 1 and summary["images"] == len(rgb)


def test_generation_resumes_without_redoing_scenes(scenes):
    out, _, seen = scenes
    assert seen[-1] == (1, 1)
    before = scene_path(out, 0).stat().st_mtime_ns
    again = []
    build_dataset(load_config(), SPEC, out, 1, workers=1, progress=lambda d, t: again.append((d, t)))
    assert again == [(1, 1)]  # already done: nothing generated
    assert scene_path(out, 0).stat().st_mtime_ns == before


def test_scene_keeps_what_each_pixel_sees_for_the_breakdown(scenes):
    """The body mask and each object's context travel with the views: evaluate's per-class recall reads them."""
    from binpick.learn.scenes import CONTEXT_COLUMNS

    out, _, _ = scenes
    with np.load(scene_path(out, 0)) as d:
        masks, context, labels = d["masks"], d["context"], d["labels"]
    assert masks.shape[1:] == (240, 320) and masks.dtype == np.int16
    assert context.shape[1] == len(CONTEXT_COLUMNS)
    view0 = context[context[:, 0] == 0]
    seen = set(np.unique(masks[0]).tolist())
    # Every labelled object of the first view is in its context table and shows in its mask.
    for body in set(labels[labels[:, 0] == 0, 6].astype(int)):
        assert body in view0[:, 1].astype(int) and body in seen


def test_training_resumed_after_an_epoch_ends_where_an_unbroken_run_does(scenes, tmp_path):
    import torch

    from binpick.learn.graspvdn_train import TrainConfig, train
    from binpick.learn.scenes import load_scenes
    from binpick.perception.graspvdn import checkpoint
    from binpick.perception.graspvdn.model import ModelConfig

    out, _, _ = scenes
    files = load_scenes(out)
    tiny = ModelConfig(input_hw=(64, 96), base_width=8, deconv_width=16)
    cfg = TrainConfig(model=tiny, epochs=2, batch_size=4, lr_steps=[1.0, 1.0], threads=1)
    train(files, files, tmp_path / "whole", cfg)
    train(files, files, tmp_path / "broken", cfg.model_copy(update={"epochs": 1}))
    history = train(files, files, tmp_path / "broken", cfg)
    whole = checkpoint.read(tmp_path / "whole" / "last.pt")["state_dict"]
    broken = checkpoint.read(tmp_path / "broken" / "last.pt")["state_dict"]
    assert [row["epoch"] for row in history] == [0, 1]
    assert all(torch.equal(whole[k], broken[k]) for k in whole)
    assert (tmp_path / "broken" / "curve.png").exists()

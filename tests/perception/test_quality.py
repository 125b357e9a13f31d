"""The grasp-quality network: crops aligned with the grasp, AUC, fp16 weights and re-ranking."""

import numpy as np
import pytest

from binpick.core.errors import BinpickError
from binpick.core.geometry import Frame, Intrinsics
from binpick.learn.quality_train import auc, export
from binpick.perception.factory import build_proposer
from binpick.perception.grasp import Grasp, top_down_rotation
from binpick.perception.quality import CROP_PX, QualityNet, crop, load_net, rerank

INTR = Intrinsics.symmetric(320, 240, 300.0)
CAM = np.eye(4)
CAM[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking straight down from 0.6 m
CAM[:3, 3] = [0.0, 0.0, 0.6]


def bar_depth(angle: float) -> np.ndarray:
    """The floor 0.6 m away and a 3 cm wide bar 5 cm tall through the image centre, along `angle` (image)."""
    v, u = np.mgrid[0:240, 0:320].astype(float)
    across = -(u - INTR.cx) * np.sin(angle) + (v - INTR.cy) * np.cos(angle)  # pixels from the bar's axis
    depth = np.full((240, 320), 0.6)
    depth[np.abs(across) * 0.55 / INTR.fx < 0.015] = 0.55
    return depth.astype(np.float32)


def across_bar(angle: float) -> np.ndarray:
    """The world opening direction square to the bar (the camera's y is the world's -y)."""
    return np.array([-np.sin(angle), -np.cos(angle), 0.0])


def test_crop_turns_with_the_grasp():
    grasp_at = np.array([0.0, 0.0, 0.6 - 0.57])  # 2 cm below the bar's top
    crops = [crop(bar_depth(a), INTR, CAM, grasp_at, across_bar(a)) for a in (0.0, 0.7, 2.0)]
    assert crops[0].shape == (CROP_PX, CROP_PX)
    # The bar runs across the closing line at any angle: one stripe down the crop's middle columns.
    middle = crops[0][:, CROP_PX // 2]
    side = crops[0][:, 2]
    assert np.all(middle < 0) and np.all(side > 0)
    for other in crops[1:]:
        assert np.mean(np.abs(other - crops[0]) > 0.5) < 0.05


def test_auc():
    y = np.array([1, 0, 1, 0])
    assert auc(y, np.array([0.9, 0.1, 0.8, 0.3])) == 1.0
    assert auc(y, np.array([0.1, 0.9, 0.2, 0.8])) == 0.0
    assert auc(y, np.full(4, 0.5)) == 0.5


def _grasps():
    spots = ((0.0, 0.0, 0.03), (0.06, 0.0, 0.0), (0.0, 0.07, 0.03), (0.08, 0.03, -0.01))  # on the bar and beside it
    return [Grasp(np.array(x), top_down_rotation(across_bar(0.0)[:2]), 0.05, 1.0 - k / 10) for k, x in
            enumerate(spots)]  # fmt: skip


def test_rerank_orders_by_quality_and_drops_the_weak(tmp_path):
    import torch

    torch.manual_seed(0)
    path = tmp_path / "q.pt"
    export(QualityNet(8), path, {"threshold": 0.5})
    frame = Frame(np.zeros((240, 320, 3), np.uint8), bar_depth(0.0), INTR, CAM)
    scored = rerank(frame, _grasps(), 0.0, str(path))
    q = [g.info["quality"] for g in scored]
    assert len(scored) == 4 and all(0 < x < 1 for x in q)
    assert [g.info["proposer_score"] for g in scored] == [g.score for g in _grasps()]
    assert len(set(q)) > 1
    cut = sorted(set(q))[1]
    kept = rerank(frame, _grasps(), cut, str(path))
    assert len(kept) == sum(x >= cut for x in q) < 4 and all(g.score >= cut for g in kept)
    assert load_net(path).meta["threshold"] == 0.5


def test_bad_weights_say_what_to_do(tmp_path):
    with pytest.raises(BinpickError, match="train them with binpick train-quality"):
        load_net(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(BinpickError, match="cannot read grasp-quality weights"):
        load_net(bad)


def test_rerank_is_a_perception_setting():
    from binpick.config import load_config

    cfg = load_config(None, ["perception.rerank=quality", "perception.quality_min=0.4"])
    assert cfg.perception.rerank == "quality" and cfg.perception.rerank_slot_s() > 0
    with pytest.raises(BinpickError, match="rerank"):
        load_config(None, ["perception.rerank=best"])


def test_the_cell_reranks_every_proposers_candidates_on_the_clock(tmp_path):
    """With rerank quality, the cell's own ranking carries the network's scores, and its time is measured."""
    import torch

    from binpick.cell import Cell
    from binpick.config import load_config
    from binpick.observe.metrics import PickEvent

    torch.manual_seed(1)
    path = tmp_path / "q.pt"
    export(QualityNet(8), path, {"threshold": 0.5})
    sets = ["scene.objects=5", "scene.object_set=procedural", "perception.proposer=analytic",
            "perception.rerank=quality", "perception.quality_min=0", f"perception.quality_weights={path}"]  # fmt: skip
    cell = Cell(load_config(None, sets), build_proposer(load_config(None, sets).perception))
    try:
        cell.wc.reset_arm(cell.wc.q_observe)
        ev = PickEvent(0, "failure", "no_grasp", 0.0, 0.0)
        with cell.clock.attempt(ev):
            proposal, measured = cell.sense.propose(cell.wc.render())
        assert proposal.grasps and all("quality" in g.info for g in proposal.grasps)
        assert measured > 0 and ev.perception_measured_s == measured
        from binpick.perception.slots import measured_slot

        assert cell.sense.budget_s == pytest.approx(measured_slot("analytic") + 0.05)
    finally:
        cell.close()

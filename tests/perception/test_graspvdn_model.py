"""GraspVDN's network, training step, checkpoints and the shipped weights."""

import numpy as np
import pytest
import torch

from binpick.core.errors import BinpickError
from binpick.learn.graspvdn_train import TrainConfig, export_fp16, loss_fn, save
from binpick.perception.graspvdn.model import GraspVDN, ModelConfig
from binpick.perception.graspvdn.proposer import load_model, shipped_checkpoint

TINY = ModelConfig(modality="rgbd", input_hw=(64, 96), base_width=8, deconv_width=16)


@pytest.mark.parametrize("modality,channels", [("rgb", 3), ("depth", 1), ("rgbd", 4)])
def test_shapes_and_ranges(modality, channels):
    cfg = TINY.model_copy(update={"modality": modality})
    heat, scalar = GraspVDN(cfg)(torch.randn(2, channels, *cfg.input_hw))
    assert heat.shape == (2, 1, 16, 24) and scalar.shape == (2, 2, 16, 24)
    assert cfg.shrink == 0.25 and cfg.output_hw == (16, 24)
    assert heat.min() >= 0 and heat.max() <= 1 and scalar.abs().max() <= 1


def test_bad_model_config_is_refused():
    with pytest.raises(ValueError, match="multiples of 32"):
        ModelConfig(input_hw=(100, 96))
    with pytest.raises(ValueError, match="modality"):
        ModelConfig(modality="thermal")


def test_a_few_training_steps_lower_the_loss():
    torch.manual_seed(0)
    model = GraspVDN(TINY)
    cfg = TrainConfig(model=TINY, epochs=2)
    x = torch.randn(4, 4, *TINY.input_hw)
    heat = torch.zeros(4, 1, 16, 24)
    heat[:, :, 6:10, 8:12] = 1.0
    scalar = torch.zeros(4, 2, 16, 24)
    scalar[:, 0, 6:10, 8:12] = 1.0
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    losses = []
    for _ in range(15):
        hh, ss = model(x)
        loss = loss_fn(hh, ss, heat, scalar, 1, cfg)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.5 * losses[0]


def test_loss_weights_the_scalarmap_by_epoch():
    """Eq. 9: at epoch 0 only the heatmap counts."""
    cfg = TrainConfig(model=TINY, epochs=10)
    h = torch.zeros(1, 1, 4, 4)
    s = torch.ones(1, 2, 4, 4)
    assert float(loss_fn(h, torch.zeros_like(s), h, s, 0, cfg)) == 0.0
    assert float(loss_fn(h, torch.zeros_like(s), h, s, 5, cfg)) == pytest.approx(0.5)


def test_checkpoint_round_trip_fp16_and_errors(tmp_path):
    model = GraspVDN(TINY).eval()
    cfg = TrainConfig(model=TINY)
    save(tmp_path / "a.pt", model, cfg, history=[], epoch=0)
    size = export_fp16(tmp_path / "a.pt", tmp_path / "a16.pt")
    assert size < (tmp_path / "a.pt").stat().st_size
    loaded = load_model(tmp_path / "a.pt", "rgbd")
    x = torch.randn(1, 4, *TINY.input_hw)
    with torch.no_grad():
        assert torch.equal(loaded(x)[0], model(x)[0])  # exact round trip
        half = load_model(tmp_path / "a16.pt")(x)[0]
    assert torch.allclose(half, model(x)[0], atol=2e-2)
    with pytest.raises(BinpickError, match="does not exist"):
        load_model(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(BinpickError, match="not a readable"):
        load_model(tmp_path / "junk.pt")
    with pytest.raises(BinpickError, match="pass --modality rgbd"):
        load_model(tmp_path / "a.pt", "depth")
    ck = torch.load(tmp_path / "a.pt", weights_only=False)
    ck["model_config"]["base_width"] = 16
    torch.save(ck, tmp_path / "wrong.pt")
    with pytest.raises(BinpickError, match="does not fit"):
        load_model(tmp_path / "wrong.pt")


def test_warm_start_keeps_the_shared_input_channels(tmp_path):
    from binpick.learn.graspvdn_train import init_from

    src = GraspVDN(TINY)
    save(tmp_path / "rgbd.pt", src, TrainConfig(model=TINY), history=[], epoch=0)
    for modality, chans in (("rgb", [0, 1, 2]), ("depth", [3])):
        dst = GraspVDN(TINY.model_copy(update={"modality": modality}))
        init_from(dst, tmp_path / "rgbd.pt")
        assert torch.equal(dst.stem[0].weight, src.stem[0].weight[:, chans])
        assert torch.equal(dst.heat_head.weight, src.heat_head.weight)


def test_shipped_checkpoint_loads_runs_and_fits_the_size_limit():
    path = shipped_checkpoint("rgbd")
    assert path.stat().st_size <= 50e6
    model = load_model(path, "rgbd")
    x = torch.zeros(1, 4, *model.cfg.input_hw)
    with torch.no_grad():
        heat, scalar = model(x)
    assert heat.shape[-2:] == model.cfg.output_hw
    assert np.isfinite(heat.numpy()).all() and np.isfinite(scalar.numpy()).all()


def test_a_resumed_run_follows_its_own_lr_steps():
    from binpick.learn.graspvdn_train import follow_schedule

    def resumed(epochs_before: int, done: int, epochs_now: int) -> list[float]:
        opt = torch.optim.Adam(GraspVDN(TINY).parameters(), lr=1e-3)
        steps = [int(f * epochs_before) for f in (0.8, 0.9)]
        sched = torch.optim.lr_scheduler.MultiStepLR(opt, milestones=steps, gamma=0.1)
        for _ in range(done):
            opt.step()
            sched.step()
        state = sched.state_dict()
        opt2 = torch.optim.Adam(GraspVDN(TINY).parameters(), lr=1e-3)
        sched2 = torch.optim.lr_scheduler.MultiStepLR(opt2, milestones=steps, gamma=0.1)
        sched2.load_state_dict(state)
        follow_schedule(opt2, sched2, [int(f * epochs_now) for f in (0.8, 0.9)], 1e-3)
        lrs = []
        for _ in range(done, epochs_now):
            lrs.append(opt2.param_groups[0]["lr"])
            opt2.step()
            sched2.step()
        return lrs

    # 24 planned, cut to 16 after one epoch: drops at 12 and 14 as a 16-epoch run has them.
    assert resumed(24, 1, 16) == pytest.approx([1e-3] * 11 + [1e-4] * 2 + [1e-5] * 2)
    # cut after the new first step has passed: resumes at the lowered rate
    assert resumed(20, 13, 16) == pytest.approx([1e-4] + [1e-5] * 2)


def test_the_training_curve_is_written_beside_the_checkpoints(tmp_path):
    import json

    from binpick.perception.graspvdn import curve

    history = [
        dict(epoch=e, train_loss=0.1 / (e + 1), loss=0.2 / (e + 1), accuracy=0.5 + 0.1 * e, mean_error=0.2, recall=0.6)
        for e in range(3)
    ]
    curve.write(tmp_path, history)
    assert json.loads((tmp_path / "history.json").read_text()) == history
    assert (tmp_path / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

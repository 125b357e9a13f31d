"""Grasp trials: every row is a grasp the cell's hand tried, judged, with the pile put back after it."""

import numpy as np
import pytest

from binpick.config import load_config
from binpick.learn.trials import SOURCES, TrialSpec, build_trials, cause_names, summarize_trials, trial_path
from binpick.perception.trial_rows import COL, TRIAL_COLUMNS

SPEC = TrialSpec(object_set="procedural", min_objects=5, max_objects=5, seed_offset=9, per_source=2, stages=1)


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    out = tmp_path_factory.mktemp("trials")
    seen = []
    summary = build_trials(load_config(), SPEC, out, 1, workers=1, progress=lambda d, t: seen.append((d, t)))
    with np.load(trial_path(out, 0)) as d:
        data = {k: d[k] for k in d.files}
    return out, summary, seen, data


def test_rows_are_judged_trials_from_every_source(trials):
    _, summary, _, data = trials
    t = data["trials"]
    assert t.shape[1] == len(TRIAL_COLUMNS) and 3 <= len(t) <= SPEC.per_scene
    assert set(t[:, COL["source"]].astype(int)) <= set(range(len(SOURCES)))
    ok = t[:, COL["success"]] > 0.5
    # A success has no cause and holds a part; a failure names one of the forensics' causes.
    assert np.all(t[ok, COL["cause"]] == -1) and np.all(t[ok, COL["held"]] >= 0)
    assert np.all((t[~ok, COL["cause"]] >= 0) & (t[~ok, COL["cause"]] < len(cause_names())))
    u, v = t[:, COL["u"]], t[:, COL["v"]]
    assert np.all((u >= 0) & (u < 320) & (v >= 0) & (v < 240))
    assert summary["trials"] == len(t) and summary["trials_per_s"] > 0
    assert sum(s["trials"] for s in summary["by_source"].values()) == len(t)


def test_scene_keeps_images_and_labels_for_graspvdn(trials):
    _, _, _, data = trials
    assert data["rgb"].shape[1:] == (240, 320, 3) and len(data["depth"]) == len(data["rgb"]) == SPEC.stages
    assert len(data["labels"]) > 0


def test_trials_resume_without_redoing_scenes(trials):
    out, _, seen, _ = trials
    assert seen[-1] == (1, 1)
    before = trial_path(out, 0).stat().st_mtime_ns
    build_trials(load_config(), SPEC, out, 1, workers=1)
    assert trial_path(out, 0).stat().st_mtime_ns == before
    assert summarize_trials(out)["trials"] == len(np.load(trial_path(out, 0))["trials"])


def test_trial_restores_the_pile():
    """After a trial the world is put back: the next trial starts from the pile the image shows."""
    from binpick.cell import Cell
    from binpick.cell.referee.trial import trial
    from binpick.cell.sensing import perception_request
    from binpick.perception import pipeline
    from binpick.perception.analytic import AnalyticConfig
    from binpick.perception.factory import build_proposer

    cfg = load_config(None, ["scene.objects=6", "scene.object_set=procedural", "seed=3"])
    cell = Cell(cfg, build_proposer(AnalyticConfig()))
    try:
        wc = cell.workcell
        wc.reset_arm(wc.q_observe)
        req = perception_request(wc, wc.render(), cfg.perception.max_grasps)
        grasps = pipeline.propose(req, build_proposer(AnalyticConfig()), cfg.perception, cfg.checks).grasps
        before = [wc.world.body_position(o.body) for o in wc.objects]
        outs = [trial(cell, g, cell.referee.object_at(g.position)) for g in grasps[:3]]
        assert any(o is not None for o in outs)
        for out in filter(None, outs):
            assert set(out) >= {"success", "cause", "held", "rotation"}
            assert not out["success"] or out["held"] >= 0  # a success holds a part
        after = [wc.world.body_position(o.body) for o in wc.objects]
        assert max(np.linalg.norm(a - b) for a, b in zip(after, before)) < 1e-9
    finally:
        cell.close()


def test_trial_outcomes_feed_back_into_graspvdn_labels(trials):
    """A held grasp is a positive of its part, scored above every label; a failed one clears labels near it."""
    from binpick.learn.graspvdn_train import VERIFIED_RADIUS_PX, VERIFIED_SCORE, SceneImages

    out, _, _, data = trials
    files = [trial_path(out, 0)]
    plain, fed = SceneImages(files, "depth", verified=False), SceneImages(files, "depth")
    t = data["trials"]
    ok = t[:, COL["success"]] > 0.5
    assert fed.verified[0] == int(ok.sum())
    positives = [g for g in fed.labels[0] if g.score == VERIFIED_SCORE]
    assert len(positives) == int(ok.sum()) and all(g.body >= 0 for g in positives)
    assert len(fed.labels[0]) == len(plain.labels[0]) + fed.verified[0] - fed.verified[1]
    for row in t[~ok]:
        left = [g for g in fed.labels[0] if g.score < VERIFIED_SCORE]
        assert all(np.hypot(g.u - row[COL["u"]], g.v - row[COL["v"]]) > VERIFIED_RADIUS_PX for g in left)


@pytest.mark.slow  # Ray's start-up alone takes up to minutes on 2 busy cores
def test_ray_runs_the_same_trials(trials, tmp_path):
    pytest.importorskip("ray")
    _, _, _, data = trials
    build_trials(load_config(), SPEC, tmp_path, 1, workers=1, ray="local")
    with np.load(trial_path(tmp_path, 0)) as d:
        same = d["trials"]
    keep = [i for i, name in enumerate(TRIAL_COLUMNS) if name != "seconds"]  # wall time differs
    assert np.array_equal(same[:, keep], data["trials"][:, keep])

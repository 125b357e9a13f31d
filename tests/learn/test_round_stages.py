"""benchmarks/round.py on a tiny round: each stage leaves its compact output, a finished stage is skipped, and a
scene a later stage needs is regenerated from its seed and checked against the manifest's hash."""

import json
from pathlib import Path

import numpy as np
import pytest
from _helpers import benchmark

from binpick.core.errors import BinpickError
from binpick.core.paths import CONFIG_DIR
from binpick.learn import scene_file


def _tiny(tmp_path: Path) -> Path:
    path = tmp_path / "tiny.yaml"
    path.write_text(
        f"name: tiny\nout: {tmp_path / 'out'}\nwork: {tmp_path / 'work'}\nworkers: 1\n"
        "train: {scenes: 1, object_set: random_train, seed_offset: 90, min_objects: 4, max_objects: 5}\n"
        "val: {scenes: 1, object_set: random_test, seed_offset: 91, min_objects: 4, max_objects: 5}\n"
        "test: {scenes: 1, object_set: random_test, seed_offset: 92, min_objects: 4, max_objects: 5}\n"
        "trials: {scenes: 1, object_set: random_train, seed_offset: 93, min_objects: 4, max_objects: 5}\n"
        "training: {epochs: 1, set: ['model.base_width=8', 'model.deconv_width=8', 'batch_size=4']}\n"
    )
    return path


def test_stages_leave_their_outputs_resume_and_regenerate_by_hash(tmp_path, monkeypatch, capsys):
    rs = benchmark("round")
    cfg = _tiny(tmp_path)
    monkeypatch.setattr("sys.argv", ["round.py", "next", "--round", str(cfg)])
    for _ in range(3):  # dataset, trials, labels
        assert rs.main() == 0
    out = tmp_path / "out"
    assert {p.name for p in out.iterdir()} >= {"dataset.json", "trials.json", "trials.npz", "labels.json", "card.md"}
    labels = json.loads((out / "labels.json").read_text())
    cov = labels["coverage"]
    assert cov["visible"] > 0 and 0 <= cov["covered"] <= cov["feasible"] <= cov["tried"] <= cov["visible"]
    with np.load(out / "trials.npz") as t:
        assert len(t["success"]) == json.loads((out / "trials.json").read_text())["summary"]["trials"] > 0
        assert "rgb" not in t.files  # a table, not images
    capsys.readouterr()
    monkeypatch.setattr("sys.argv", ["round.py", "dataset", "--round", str(cfg)])
    assert rs.main() == 0
    assert "done already" in capsys.readouterr().out

    rc = rs.rnd.load_round(cfg)
    scene = tmp_path / "work" / "train" / "scene_00000.npz"
    made = scene_file.file_hash(scene)
    scene.unlink()  # a new session: the work files are gone
    assert rs.ensure_scenes(rc, "train") == [scene]
    assert scene_file.file_hash(scene) == made

    with np.load(scene) as d:
        data = {k: d[k] for k in d.files}
    data["depth"] = data["depth"] + 1  # every scene has a view (its labels may be none)
    np.savez_compressed(scene, **data)
    with pytest.raises(BinpickError, match="is not the file the round made .* delete it and rerun this stage"):
        rs.ensure_scenes(rc, "train")  # a changed file, not a regenerated one: deleting it mends it


# ---- issue 46: a stage is done only when its file is whole and is that stage's ----------------------------------
R38 = Path(__file__).resolve().parents[2] / "records" / "rounds" / "r38"


def _r38_copy(tmp_path: Path) -> Path:
    """The committed round's compact outputs in a directory outside the repository, under a round of its own."""
    import shutil

    out = tmp_path / "out"
    shutil.copytree(R38, out, ignore=shutil.ignore_patterns("*.pt", "tuning", "*.md"))
    src = (CONFIG_DIR / "round38.yaml").read_text()
    cfg = tmp_path / "r38.yaml"
    cfg.write_text(src.replace("records/rounds/r38", str(out)).replace("data/rounds/r38", str(tmp_path / "work")))
    return cfg


def _round(rs, monkeypatch, capsys, *argv) -> tuple[int, str, str]:
    monkeypatch.setattr("sys.argv", ["round.py", *argv])
    code = rs.main()
    got = capsys.readouterr()
    assert "Traceback" not in got.err
    return code, got.out, got.err


def test_a_truncated_stage_file_is_damaged_not_done(tmp_path, monkeypatch, capsys):
    rs = benchmark("round")
    cfg = _r38_copy(tmp_path)
    code, out, _ = _round(rs, monkeypatch, capsys, "status", "--round", str(cfg))
    assert code == 0 and out.count(": done") == 5
    labels = tmp_path / "out" / "labels.json"
    labels.write_bytes(labels.read_bytes()[:500])
    code, out, _ = _round(rs, monkeypatch, capsys, "status", "--round", str(cfg))
    assert "labels: damaged" in out and "not JSON" in out and "rerun `python -m benchmarks.round labels`" in out
    for stage in ("next", "card"):
        code, out, err = _round(rs, monkeypatch, capsys, stage, "--round", str(cfg))
        assert code == 2 and "every stage is done" not in out
        assert err.count("\n") == 1 and "labels.json is damaged (not JSON)" in err, err


@pytest.mark.parametrize(
    "stage, content, why",
    [
        ("dataset", "{}", "no stage, round, commit, machine, seconds, splits"),
        ("train", "[1, 2]", "a JSON list, not a stage file"),
        ("labels", '{"stage": "labels"}', "no round"),
    ],
)
def test_a_stage_file_of_the_wrong_shape_is_one_line_naming_it(tmp_path, monkeypatch, capsys, stage, content, why):
    rs = benchmark("round")
    cfg = _r38_copy(tmp_path)
    (tmp_path / "out" / f"{stage}.json").write_text(content)
    code, _, err = _round(rs, monkeypatch, capsys, "card", "--round", str(cfg))
    assert code == 2 and f"{stage}.json is damaged ({why}" in err and f"benchmarks.round {stage}`" in err, err


def test_a_forged_trial_table_is_refused_by_the_labels_stage(tmp_path, monkeypatch, capsys):
    rs = benchmark("round")
    cfg = _r38_copy(tmp_path)
    out = tmp_path / "out"
    with np.load(out / "trials.npz") as d:
        table = {k: d[k] for k in d.files}
    np.savez_compressed(out / "trials.npz", **dict(table, success=np.ones_like(table["success"])))
    (out / "labels.json").unlink()
    code, _, err = _round(rs, monkeypatch, capsys, "labels", "--round", str(cfg))
    assert code == 2 and "trials.npz is not the table the trials stage wrote" in err
    assert not (out / "labels.json").exists()
    code, out_text, _ = _round(rs, monkeypatch, capsys, "status", "--round", str(cfg))
    assert "trials: damaged" in out_text


def test_a_stage_with_its_out_outside_the_repository_finishes_without_gits_error(tmp_path, monkeypatch, capsys):
    rs = benchmark("round")
    cfg = _r38_copy(tmp_path)
    labels = json.loads((tmp_path / "out" / "labels.json").read_text())
    (tmp_path / "out" / "labels.json").unlink()
    code, out, err = _round(rs, monkeypatch, capsys, "labels", "--round", str(cfg))
    assert code == 0 and "labels: done" in out and "fatal" not in err and err == "", err
    again = json.loads((tmp_path / "out" / "labels.json").read_text())
    assert again["coverage"] == labels["coverage"]  # the committed table gives the committed figure
    assert rs._shown(tmp_path / "out" / "graspvdn_rgbd.pt") == str(tmp_path / "out" / "graspvdn_rgbd.pt")
    assert rs._shown(rs.ROOT / "docs" / "x.pt") == "docs/x.pt"  # the train stage records paths so, either way


def test_sigterm_to_a_round_stage_leaves_no_worker_behind(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    cfg = _tiny(tmp_path)
    text = cfg.read_text().replace("workers: 1", "workers: 2")
    cfg.write_text(text.replace("train: {scenes: 1", "train: {scenes: 6"))
    root = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, "-m", "benchmarks.round", "dataset", "--round", str(cfg)]
    proc = subprocess.Popen(cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    scenes = tmp_path / "work" / "train"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not list(scenes.glob(".tmp_*")) and not list(scenes.glob("scene_*")):
        time.sleep(0.2)  # the workers are building scenes
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143 and "terminated; what was finished is on disk" in err, err
    left = True
    deadline = time.monotonic() + 20  # the resource tracker leaves once its pipe closes
    while left and time.monotonic() < deadline:
        try:
            os.killpg(proc.pid, 0)
            time.sleep(0.2)
        except ProcessLookupError:  # no process of its group is left: workers, resource tracker
            left = False
    if left:
        os.killpg(proc.pid, signal.SIGKILL)
    assert not left

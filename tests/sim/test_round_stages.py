"""benchmarks/round.py on a tiny round: each stage leaves its compact output, a finished stage is skipped, and a
scene a later stage needs is regenerated from its seed and checked against the manifest's hash."""

import json
from pathlib import Path

import numpy as np
import pytest
from _helpers import benchmark

from binpick.core.errors import BinpickError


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
    made = rs.rnd.file_hash(scene)
    scene.unlink()  # a new session: the work files are gone
    assert rs.ensure_scenes(rc, "train") == [scene]
    assert rs.rnd.file_hash(scene) == made

    with np.load(scene) as d:
        data = {k: d[k] for k in d.files}
    data["labels"] = data["labels"][1:]
    np.savez_compressed(scene, **data)
    with pytest.raises(BinpickError, match="regenerated differently"):
        rs.ensure_scenes(rc, "train")

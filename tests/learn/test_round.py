"""The learning round's durable parts: hashes that tell a regenerated scene from another, the coverage check's
arithmetic, and one-line errors for a bad round config."""

import numpy as np
import pytest

from binpick.core.errors import BinpickError
from binpick.learn import rounds as rnd
from binpick.learn import scene_file
from binpick.learn.trials import SOURCES
from binpick.perception.trial_rows import TRIAL_COLUMNS


def _scene(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    return {
        "rgb": rng.integers(0, 255, (2, 4, 4, 3), dtype=np.uint8),
        "depth": rng.random((2, 4, 4)).astype(np.float16),
        "labels": rng.random((3, 10)).astype(np.float32),
        "cam_to_world": np.eye(4, dtype=np.float32)[None],
    }


def test_the_hash_is_the_arrays_bit_for_bit(tmp_path):
    a = _scene(0)
    assert scene_file.array_hash(a) == scene_file.array_hash({k: v.copy() for k, v in a.items()})
    b = {k: v.copy() for k, v in a.items()}
    b["depth"][0, 0, 0] = np.float16(np.nextafter(np.float16(b["depth"][0, 0, 0]), np.float16(2)))  # one bit
    assert scene_file.array_hash(a) != scene_file.array_hash(b)
    c = dict(a, labels=a["labels"].astype(np.float64))  # the same values, another dtype
    assert scene_file.array_hash(a) != scene_file.array_hash(c)
    np.savez_compressed(tmp_path / "scene_00000.npz", **a)
    assert scene_file.file_hash(tmp_path / "scene_00000.npz") == scene_file.array_hash(
        a
    )  # compression does not enter it


def test_a_scene_that_regenerates_differently_is_one_line(tmp_path):
    np.savez_compressed(tmp_path / "scene_00000.npz", **_scene(0))
    rnd.check_hashes([tmp_path / "scene_00000.npz"], [scene_file.array_hash(_scene(0))])
    made = frozenset([tmp_path / "scene_00000.npz"])
    with pytest.raises(BinpickError, match="regenerated differently .* rerun the round's stages") as err:
        rnd.check_hashes([tmp_path / "scene_00000.npz"], [scene_file.array_hash(_scene(1))], regenerated=made)
    assert "\n" not in str(err.value)
    # A file that was there already was changed since: one scene to delete, not the round to rerun (issue 46).
    with pytest.raises(BinpickError, match="is not the file the round made .* delete it and rerun this stage"):
        rnd.check_hashes([tmp_path / "scene_00000.npz"], [scene_file.array_hash(_scene(1))])
    (tmp_path / "scene_00001.npz").write_bytes(b"not a zip")
    with pytest.raises(BinpickError, match="delete it and rerun"):
        scene_file.file_hash(tmp_path / "scene_00001.npz")


def _table(trials: list[tuple], visible: list[tuple]) -> dict:
    """trials: (scene, view, source, body, success); visible: (scene, view, body, label kind)."""
    t = {c: np.zeros(len(trials), np.float32) for c in TRIAL_COLUMNS}
    t["scene"] = np.array([r[0] for r in trials], np.int32)
    for name, k in (("view", 1), ("source", 2), ("body", 3), ("success", 4)):
        t[name] = np.array([r[k] for r in trials], np.float32)
    t["cause"] = np.where(t["success"] > 0.5, -1, 0).astype(np.float32)
    t["visible_scene"] = np.array([r[0] for r in visible], np.int32)
    for name, k in (("view", 1), ("body", 2), ("label", 3)):
        t[f"visible_{name}"] = np.array([r[k] for r in visible], np.float32)
    t["visible_pixels"] = np.full(len(visible), 100, np.float32)
    return t


def test_coverage_is_labelled_parts_among_those_a_trial_held():
    truth, vdn = SOURCES.index("truth"), SOURCES.index("graspvdn")
    visible = [(0, 0, 5, 1), (0, 0, 6, 2), (0, 0, 7, 0), (0, 0, 8, 0), (1, 0, 5, 1)]
    trials = [
        (0, 0, truth, 5, 1), (0, 0, truth, 6, 0), (0, 0, vdn, 6, 1),  # 5 and 6: labelled, held
        (0, 0, vdn, 7, 1),  # 7: held, no label: a miss
        (0, 0, vdn, 8, 0),  # 8: tried, never held: not feasible
        (1, 0, truth, 5, 0),  # the same body id in another scene is another part
    ]  # fmt: skip
    c = rnd.coverage(_table(trials, visible))
    assert (c["visible"], c["labelled"], c["nudge_only"], c["tried"], c["feasible"], c["covered"]) == (5, 3, 1, 5, 3, 2)
    assert c["coverage"][0] == pytest.approx(2 / 3, abs=1e-4)
    assert c["coverage"][1] < 2 / 3 < c["coverage"][2]
    assert c["feasible_unlabelled"] == [[0, 0, 7]]
    assert c["label_hold"]["clear"] == {"trials": 2, "held": rnd.wilson4(1, 2)}
    assert c["label_hold"]["nudge"]["trials"] == 1 and c["label_hold"]["nudge"]["held"][0] == 0.0
    assert rnd.causes(_table(trials, visible), ("pushed",)) == {"pushed": 3}
    clear = rnd.coverage(_table(trials, visible), kinds=(1,))  # part 6's only labels nudge
    assert (clear["covered"], clear["feasible"]) == (1, 3) and clear["feasible_unlabelled"] == [[0, 0, 6], [0, 0, 7]]


def test_a_bad_round_config_is_one_line(tmp_path):
    path = tmp_path / "round.yaml"
    path.write_text("name: x\nout: o\nwork: w\ntrain: {scenes: 0}\n")
    with pytest.raises(BinpickError, match="train.scenes") as err:
        rnd.load_round(path)
    assert "\n" not in str(err.value)
    path.write_text("name: x\nout: o\nwork: w\ntypo: 1\n")
    with pytest.raises(BinpickError, match="typo|train"):
        rnd.load_round(path)
    shipped = rnd.load_round(rnd.ROOT_CONFIG)
    assert shipped.trials.seed_offset not in {shipped.train.seed_offset, shipped.val.seed_offset}


def test_a_manifest_with_fewer_hashes_than_files_checks_nothing_and_is_refused(tmp_path):
    files = []
    for i in range(2):
        np.savez_compressed(tmp_path / f"scene_{i:05d}.npz", **_scene(0))  # the second a copy of the first
        files.append(tmp_path / f"scene_{i:05d}.npz")
    for want in ([], [scene_file.array_hash(_scene(0))], "not a list"):
        with pytest.raises(BinpickError, match="hashes for 2 files .* damaged"):
            rnd.check_hashes(files, want)


def test_the_trial_table_is_checked_against_its_hash_and_its_columns(tmp_path):
    table = _table([(0, 0, SOURCES.index("truth"), 1, 1.0)], [(0, 0, 1, 1)])
    path = tmp_path / "trials.npz"
    np.savez_compressed(path, **table)
    made = rnd.columns_hash(table)
    assert rnd.load_table(path, made)["success"].tolist() == [1.0]
    forged = dict(table, success=np.zeros(1, np.float32))
    np.savez_compressed(path, **forged)
    with pytest.raises(BinpickError, match="not the table the trials stage wrote"):
        rnd.load_table(path, made)
    np.savez_compressed(path, **{k: v for k, v in table.items() if k != "scene"})
    with pytest.raises(BinpickError, match=r"not a trial table \(no scene\)"):
        rnd.load_table(path, made)
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    for name, data in (("truncated", path.read_bytes()[:100]), ("random", bytes(range(256)) * 4),
                       ("pickled", (tmp_path / "obj.npy").read_bytes())):  # fmt: skip
        path.write_bytes(data)
        with pytest.raises(BinpickError, match="cannot be read .* rerun the trials stage") as err:
            rnd.load_table(path, made)
        assert "\n" not in str(err.value), name

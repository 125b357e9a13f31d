"""Hostile and broken inputs, signals and failing disks: each fault injected, each leaves one clear line
and loses no finished work."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from _helpers import cli as _cli
from _helpers import one_line as _one_line

from binpick.config import load_config
from binpick.core.errors import BinpickError
from binpick.experiments import outdir
from binpick.experiments.sweep import SweepSpec, load_rows, run_sweep
from binpick.sim import objects

TESTS = Path(__file__).resolve().parents[1]  # the helpers beside the layers
RERUN = Path(sys.executable).with_name("rerun")


# ---- checkpoints -----------------------------------------------------------------------------------
class _Payload:
    """Unpickling this calls os.system: what a hostile .pt file does."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_malicious_checkpoint_does_not_execute(tmp_path):
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    torch.save({"model_config": {}, "state_dict": {}, "x": _Payload(marker)}, evil)
    run = _cli("run", "--checkpoint", str(evil), "--objects", "2", "--no-record", "--out", str(tmp_path / "o"))
    assert run.returncode == 2 and "refusing to load it" in _one_line(run)
    (tmp_path / "data").mkdir()
    np.savez(tmp_path / "data" / "scene_00000.npz", nothing=np.zeros(1))
    ev = _cli("evaluate", "--data", str(tmp_path / "data"), "--checkpoint", str(evil))
    assert ev.returncode == 2 and "refusing to load it" in _one_line(ev)
    assert not marker.exists()


@pytest.mark.parametrize(
    "content, message",
    [
        ({"model_config": {"modality": "rgbd"}, "state_dict": [1, 2]}, "not a mapping"),
        ({"model_config": {"modality": "rgbd"}, "state_dict": {"stem.0.weight": 0.5}}, "is not a tensor"),
        ({"state_dict": {"w": torch.zeros(1)}}, "no model_config"),
        ([1, 2, 3], "no model_config"),
        ({"model_config": {"modality": "rgbd", "base_width": "wide"}, "state_dict": {"w": torch.zeros(1)}}, "invalid"),
        ({"model_config": {"modality": "rgbd"}, "state_dict": {"w": torch.zeros(1)}}, "does not fit"),
    ],
)
def test_a_malformed_checkpoint_is_one_error(tmp_path, content, message):
    from binpick.perception.graspvdn.proposer import load_model

    path = tmp_path / "bad.pt"
    torch.save(content, path)
    with pytest.raises(BinpickError, match=message):
        load_model(path)


def test_the_shipped_checkpoints_load_safely():
    from binpick.perception.graspvdn.checkpoint import read
    from binpick.perception.graspvdn.proposer import WEIGHTS

    shipped = sorted(WEIGHTS.glob("*.pt"))
    assert shipped
    for path in shipped:
        assert read(path)["state_dict"]  # weights_only=True


# ---- signals ---------------------------------------------------------------------------------------
def _wait_for(predicate, timeout_s: float) -> None:
    t0 = time.monotonic()
    while not predicate():
        assert time.monotonic() - t0 < timeout_s, "timed out"
        time.sleep(0.2)


def test_sigterm_mid_run_saves_the_report_and_a_valid_recording(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "binpick.cli", "run", "--objects", "12", "--seed", "0", "--proposer", "analytic"]
        + ["--quiet", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    rrd, writing = out / "run.rrd", out / "run.partial.rrd"  # moved into place once complete
    _wait_for(lambda: writing.is_file() and writing.stat().st_size > 400_000, 150)  # the geometry is written
    built = writing.stat().st_size
    _wait_for(lambda: writing.stat().st_size > built + 100_000, 150)  # into the episode: its state ticks flow
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    report = json.loads((out / "report.json").read_text())
    assert report["stop_reason"] == "terminated"
    assert report["attempts"] + report["empty_looks"] == len(report["picks"])
    assert not (out / outdir.LOCK).exists()
    if RERUN.is_file():
        verify = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
        assert verify.returncode == 0, verify.stderr


def test_sigterm_to_a_sweep_stops_its_workers_and_keeps_finished_rows(tmp_path):
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "sweep"
    driver = textwrap.dedent(f"""
        import signal, sys
        sys.path.insert(0, {str(TESTS)!r})
        from binpick.core.errors import Terminated, on_sigterm
        from binpick.experiments.sweep import SweepSpec, run_sweep
        signal.signal(signal.SIGTERM, on_sigterm)  # as binpick sweep does
        try:
            run_sweep(SweepSpec(seeds=[0, 1, 2, 3], record=False), {str(out)!r}, 2, task="_sweep_tasks:slow_episode")
        except Terminated:
            sys.exit(143)
    """)
    proc = subprocess.Popen([sys.executable, "-c", driver])
    _wait_for(lambda: len(load_rows(out)) == 2 if (out / "episodes.jsonl").is_file() else False, 90)
    workers = psutil.Process(proc.pid).children(recursive=True)
    assert workers
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143
    _wait_for(lambda: not [w for w in workers if w.is_running() and w.status() != psutil.STATUS_ZOMBIE], 30)
    assert sorted(r["seed"] for r in load_rows(out).values()) == [0, 1]


# ---- output that cannot be written -----------------------------------------------------------------
def test_a_read_only_out_is_one_line_before_the_episode(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root writes into read-only directories; the full-disk test covers write failures")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    result = _cli("run", "--objects", "2", "--no-record", "--out", str(ro))
    assert result.returncode == 2 and "cannot write to --out" in _one_line(result)


@pytest.fixture
def full_disk(tmp_path):
    """A 2 MB tmpfs, where this machine lets a test mount one (root, no sandbox that forbids it)."""
    mnt = tmp_path / "full"
    mnt.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(mnt)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_a_full_disk_neither_hangs_nor_loses_the_report(full_disk, tmp_path):
    out = full_disk / "run"
    env = os.environ | {"TMPDIR": str(tmp_path)}
    t0 = time.monotonic()
    result = _cli(
        "run", "--objects", "4", "--seed", "0", "--proposer", "analytic", "--quiet", "--out", str(out), env=env
    )
    assert time.monotonic() - t0 < 170
    assert result.returncode == 2
    line = _one_line(result)
    assert "recording" in line
    if "report went to" in line:
        where = Path(line.split("the report went to ")[-1].strip())
        assert where.parent == tmp_path
    else:  # the half-written recording, removed, made room for it
        where = out / "report.json"
    assert json.loads(where.read_text())["attempts"] >= 1
    rrd = out / "run.rrd"  # an unreadable recording is not left where a user would open it
    if rrd.exists() and RERUN.is_file():
        assert subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], timeout=120).returncode == 0


def test_a_report_that_cannot_be_written_falls_back(tmp_path, monkeypatch):
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    blocked = tmp_path / "report.json"
    blocked.mkdir()  # a directory where the file should go: the write fails
    where, problem = outdir.save_report(blocked, {"a": 1})
    assert problem and where.parent == tmp_path and json.loads(where.read_text()) == {"a": 1}
    where.unlink()  # a stand-in payload, not a report: the suite's schema check would refuse it


# ---- the output directory --------------------------------------------------------------------------
def test_two_live_runs_cannot_share_an_out_directory(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / outdir.LOCK).write_text(f"{holder.pid}\n")
        result = _cli("run", "--objects", "2", "--no-record", "--out", str(tmp_path))
        assert result.returncode == 2 and f"PID {holder.pid}" in _one_line(result)
    finally:
        holder.kill()
        holder.wait()
    with outdir.claim(tmp_path):  # its process is gone: the stale lock is taken over
        assert (tmp_path / outdir.LOCK).read_text().strip() == str(os.getpid())
    assert not (tmp_path / outdir.LOCK).exists()


def test_a_failed_start_leaves_no_recording(tmp_path):
    result = _cli("run", "--objects", "2", "--set", "source.center_m=[1.6,0,0]", "--out", str(tmp_path))
    assert result.returncode == 2 and "cannot reach" in _one_line(result)
    assert not (tmp_path / "run.rrd").exists()


def test_a_crash_mid_episode_is_reported_as_an_error(tmp_path):
    driver = textwrap.dedent(f"""
        import sys
        from binpick.cell import Cell
        from binpick.cli import main
        def boom(self):
            raise RuntimeError("the arm fell off")
        Cell.attempt = boom
        sys.exit(main(["run", "--objects", "2", "--proposer", "analytic", "--no-record", "--quiet",
                       "--out", {str(tmp_path)!r}]))
    """)
    result = subprocess.run([sys.executable, "-c", driver], capture_output=True, text=True, timeout=120)
    assert result.returncode == 1 and "the arm fell off" in _one_line(result)
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["stop_reason"] == "error" and "the arm fell off" in report["error"]


def test_without_a_recording_the_printed_report_path_is_the_real_one(tmp_path):
    result = _cli("run", "--objects", "1", "--proposer", "analytic", "--no-record", "--out", str(tmp_path / "x"))
    assert result.returncode == 0, result.stderr
    assert f"report: {tmp_path / 'x' / 'report.json'}" in result.stdout.replace("\n", "")


# ---- sweep files -----------------------------------------------------------------------------------
FAKE = "_sweep_tasks:fake_episode"


def test_a_torn_last_line_costs_no_row(tmp_path):
    out = tmp_path / "sweep"
    run_sweep(SweepSpec(seeds=[0, 1], record=False), out, workers=1, task=FAKE)
    with open(out / "episodes.jsonl", "a") as f:
        f.write('{"key": "default/seed_9", "sta')  # a run killed mid-write
    run_sweep(SweepSpec(seeds=[0, 1, 2], record=False), out, workers=1, task=FAKE)
    assert sorted(r["seed"] for r in load_rows(out).values()) == [0, 1, 2]


def test_a_table_that_is_not_text_is_one_error(tmp_path):
    (tmp_path / "episodes.jsonl").write_bytes(b"\xff\xfe binary\n")
    with pytest.raises(BinpickError, match="not UTF-8"):
        load_rows(tmp_path)


@pytest.mark.parametrize(
    "content, why",
    [
        (b'{"key": 3}\n', "no key"),
        (b'["a list"]\n', "a JSON list, not an object"),
        (b'{"key": "k", "status": "ok", "config": "c", "seed": 0, "dir": "../../etc"}\n', "outside the sweep"),
        (b'{"key": "k", "status": "ok", "config": "c", "seed": 0, "dir": "c/seed_0"}\n', "an ok row without"),
    ],
)
def test_a_line_that_is_not_an_episode_row_is_skipped_and_named(tmp_path, capsys, content, why):
    (tmp_path / "episodes.jsonl").write_bytes(content)
    assert load_rows(tmp_path) == {}
    assert why in capsys.readouterr().err


def test_a_corrupt_sweep_json_is_one_error(tmp_path):
    (tmp_path / "sweep.json").write_text("{not json")
    with pytest.raises(BinpickError, match="corrupt"):
        run_sweep(SweepSpec(seeds=[0], record=False), tmp_path, workers=1, task=FAKE)


# ---- config values ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "override, message",
    [
        ("seed=-1", "seed"),
        ("scene.settle_s=inf", "scene.settle_s: Input should be a finite number"),
        ("compute.planning_budget_s=.inf", "compute.planning_budget_s"),
        ("physics.gravity_mps2=nan", "physics.gravity_mps2"),
        ("scene.friction=.nan", "scene.friction"),
        ("camera.far_m=0.05", "near_m (0.07) must be less than far_m"),
        ("source.inner_size_m=[40,0.3,0.15]", "at most 2 m"),
    ],
)
def test_config_values_are_finite_and_in_range(override, message):
    with pytest.raises(BinpickError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_config(None, [override])


def test_a_negative_seed_on_the_command_line_is_one_line():
    result = _cli("run", "--seed", "-4")
    assert result.returncode == 2 and "seeds are whole numbers" in _one_line(result)


def test_an_unknown_proposer_lists_every_builtin(tmp_path):
    result = _cli("run", "--proposer", "magic", "--no-record", "--out", str(tmp_path))
    line = _one_line(result)
    assert "analytic" in line and "graspvdn" in line


# ---- meshes and the V-HACD cache -------------------------------------------------------------------
@pytest.mark.parametrize(
    "size, message", [((0.05, 0.05, 0.0), "thin"), ((0.001, 0.001, 0.001), "mm across"), ((0.05, 0.04, 0.001), "thin")]
)
def test_meshes_that_cannot_be_simulated_are_rejected(tmp_path, size, message):
    import trimesh

    path = tmp_path / "m.stl"
    trimesh.creation.box(size).export(path)
    with pytest.raises(BinpickError, match=message):
        objects.load_mesh(path)


def test_the_random_set_leaves_out_exactly_the_meshes_load_mesh_rejects():
    import re

    import pybullet_data

    root = Path(pybullet_data.getDataPath()) / "random_urdfs"
    for name in objects.UNSIMULATABLE_RANDOM:
        scale = float(re.search(r'scale="([0-9.eE+-]+)', (root / name / f"{name}.urdf").read_text()).group(1))
        with pytest.raises(BinpickError):
            objects.load_mesh(root / name / f"{name}.obj", scale)
    names = {s.name.split("/")[1] for s in objects.list_object_set("random")}
    assert not names & objects.UNSIMULATABLE_RANDOM


def _l_shape():
    import trimesh

    a = trimesh.creation.box((0.10, 0.02, 0.02))
    b = trimesh.creation.box((0.02, 0.08, 0.02))
    b.apply_translation((0.04, 0.04, 0))
    return trimesh.util.concatenate([a, b])


@pytest.mark.parametrize("corruption", [b"", b"PK\x03\x04 torn zip", b"not a zip at all"])
def test_a_corrupt_cache_entry_is_recomputed(tmp_path, monkeypatch, corruption):
    monkeypatch.setenv("BINPICK_CACHE", str(tmp_path))
    mesh = _l_shape()
    parts = objects.convex_parts(mesh, "l-shape")
    (entry,) = (tmp_path / "vhacd").glob("*.npz")
    entry.write_bytes(corruption)
    again = objects.convex_parts(mesh, "l-shape")
    assert len(again) == len(parts) and all(np.array_equal(x, y) for x, y in zip(parts, again))
    assert objects.read_cached_parts(entry) is not None  # rewritten


def test_cache_writes_use_per_process_temporary_names(tmp_path, monkeypatch):
    monkeypatch.setenv("BINPICK_CACHE", str(tmp_path))
    (tmp_path / "vhacd").mkdir()
    seen = []
    real = np.savez

    def spy(path, **arrays):
        seen.append(Path(path).name)
        real(path, **arrays)

    monkeypatch.setattr(np, "savez", spy)
    objects.convex_parts(_l_shape(), "l-shape-2")
    assert seen and all(f".{os.getpid()}." in name for name in seen)

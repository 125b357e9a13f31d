"""Trust, second pass: a stop at any moment, any file and any plugin leave nothing broken behind."""

import json
import multiprocessing
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from _helpers import cli as _cli
from _helpers import fake_server as _fake_server
from _helpers import free_port as _free_port
from _helpers import one_line as _one_line

from binpick.config import load_config
from binpick.core import wire
from binpick.core.errors import BinpickError
from binpick.experiments import outdir
from binpick.experiments.sweep import SweepSpec, load_rows, run_sweep
from binpick.perception import remote as client
from binpick.remote import server
from binpick.sim import objects

RERUN = Path(sys.executable).with_name("rerun")
WEIGHTS = Path(__file__).resolve().parents[2] / "binpick" / "perception" / "graspvdn" / "weights"
FAKE = "_sweep_tasks:fake_episode"


def _readable(rrd: Path) -> bool:
    if not RERUN.is_file():
        return True
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    return verify.returncode == 0


# ---- 1. a stop at any moment -----------------------------------------------------------------------
# SIGTERM sent by the process to itself as a chosen function starts: the moment is exact, and the signal is
# the real one (its handler runs between two bytecodes, as it would for a kill from outside).
KILL_AT = textwrap.dedent("""
    import importlib, os, signal, sys
    module, name, nth = sys.argv[1], sys.argv[2], int(sys.argv[3])
    which = getattr(signal, os.environ.get("STOP_SIGNAL", "SIGTERM"))
    import binpick.cli as cli
    target = importlib.import_module(module)
    *owners, name = name.split(".")  # a module's function, or a class's method ("Cycle.attempt")
    for owner in owners:
        target = getattr(target, owner)
    original, calls = getattr(target, name), [0]
    def wrapped(*a, **k):
        calls[0] += 1
        if calls[0] == nth:
            os.kill(os.getpid(), which)
        return original(*a, **k)
    setattr(target, name, wrapped)
    sys.exit(cli.main(sys.argv[4:]))
""")


@pytest.mark.parametrize(
    "module, name, nth, moment",
    [
        ("binpick.perception.graspvdn.proposer", "load_model", 1, "setup"),  # the network's load
        ("binpick.sim.scene", "_place", 1, "setup"),  # the scene build (formed or read back), the recording open
        ("binpick.cell.cycle", "Cycle.attempt", 2, "pick"),  # mid-pick
    ],
)
def test_sigterm_at_any_moment_leaves_a_report_or_a_line_and_nothing_broken(tmp_path, module, name, nth, moment):
    out = tmp_path / "run"
    args = ["run", "--objects", "4", "--seed", "0", "--quiet", "--out", str(out)]
    result = subprocess.run(
        [sys.executable, "-c", KILL_AT, module, name, str(nth), *args], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 143, result.stderr
    assert not (out / outdir.LOCK).exists()
    rrd = out / "run.rrd"
    assert not rrd.exists() or _readable(rrd)
    if moment == "setup":
        line = _one_line(result)
        assert "terminated while setting up" in line and "no report" in line
        assert not rrd.exists()
    else:
        report = json.loads((out / "report.json").read_text())
        assert report["stop_reason"] == "terminated" and len(report["picks"]) >= 1
        assert rrd.exists()


def test_sighup_mid_pick_saves_the_report_and_a_recording_that_verifies(tmp_path):
    """A closed terminal or a dropped ssh connection (SIGHUP) stops a run as SIGTERM does (issue 46)."""
    import os

    out = tmp_path / "run"
    args = ["run", "--objects", "4", "--seed", "0", "--quiet", "--out", str(out)]
    env = os.environ | {"STOP_SIGNAL": "SIGHUP"}
    result = subprocess.run([sys.executable, "-c", KILL_AT, "binpick.cell.cycle", "Cycle.attempt", "2", *args],
                            capture_output=True, text=True, timeout=300, env=env)  # fmt: skip
    assert result.returncode == 143, result.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["stop_reason"] == "terminated" and len(report["picks"]) >= 1
    assert (out / "run.rrd").exists() and _readable(out / "run.rrd") and not (out / outdir.LOCK).exists()


# ---- 2. a full disk: tests/test_trust.py, test_a_full_disk_neither_hangs_nor_loses_the_report -----------


# ---- 3. a YAML bomb wherever it sits ---------------------------------------------------------------
BOMB = textwrap.dedent("""
    a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x"]
    b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]
    c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]
    d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]
    e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]
    f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]
    g: &g [*f, *f, *f, *f, *f, *f, *f, *f, *f]
    h: &h [*g, *g, *g, *g, *g, *g, *g, *g, *g]
    i: &i [*h, *h, *h, *h, *h, *h, *h, *h, *h]
""")


def _bomb_config(tmp_path: Path) -> Path:
    (tmp_path / "anyplug.py").write_text("def make(**options):\n    return lambda request: []\n")
    nested = "\n".join("      " + line for line in BOMB.strip().splitlines())
    text = f"perception:\n  proposer: anyplug:make\n  options:\n    depth_m:\n{nested}\n"
    path = tmp_path / "bomb.yaml"
    path.write_text(text)
    return path


def test_a_yaml_bomb_under_plugin_options_is_refused_at_once(tmp_path):
    path = _bomb_config(tmp_path)
    t0 = time.monotonic()
    result = _cli("run", "--config", str(path), "--objects", "2", "--no-record", "--quiet", "--out", "o",
                  cwd=tmp_path, timeout=60)  # fmt: skip
    assert time.monotonic() - t0 < 30
    assert result.returncode == 2 and "expands to over" in _one_line(result)
    with pytest.raises(BinpickError, match="expands to over"):
        load_config(None, ["perception.proposer=anyplug:make", "perception.options.depth_m=" + _inline_bomb()])


def _inline_bomb() -> str:
    return "{" + ", ".join(line.strip() for line in BOMB.strip().splitlines()) + "}"


# ---- 4. a checkpoint knows its modality ------------------------------------------------------------
def test_a_modality_that_contradicts_the_checkpoint_is_one_line(tmp_path):
    depth = WEIGHTS / "graspvdn_depth.pt"
    result = _cli("run", "--modality", "rgb", "--checkpoint", str(depth), "--objects", "2", "--no-record",
                  "--out", str(tmp_path / "o"))  # fmt: skip
    assert result.returncode == 2 and "takes depth input, not rgb" in _one_line(result)
    assert load_config(None, [f"perception.checkpoint={depth}"]).perception.modality == "depth"  # what runs


# ---- 5. corrupt meshes -----------------------------------------------------------------------------
CUBE_V = ["v 0 0 0", "v 0.05 0 0", "v 0 0.05 0", "v 0 0 0.05"]
CUBE_F = ["f 1 3 2", "f 1 2 4", "f 1 4 3", "f 2 3 4"]


@pytest.mark.parametrize(
    "lines, message",
    [
        (["v nan 0.0 nan", *CUBE_V, *CUBE_F], "line 1: vertex 1 is not finite"),
        ([*CUBE_V, "v nan 0.0 nan", *CUBE_F], "line 5: vertex 5 is not finite"),  # unused: trimesh drops it
        ([*CUBE_V, "v 0.1 inf 0", *CUBE_F], "line 5: vertex 5 is not finite"),
        ([*CUBE_V, "v 0.1 0.2", *CUBE_F], "line 5: vertex 5 needs three numbers"),
        ([*CUBE_V, *CUBE_F, "f 1 2 9"], "line 9: face refers to vertex 9, but the file has 4"),
        ([*CUBE_V, *CUBE_F, "f 1 x 2"], "line 9: face vertex 'x' is not a number"),
    ],
)
def test_a_corrupt_obj_names_the_file_and_the_line(tmp_path, lines, message):
    path = tmp_path / "part.obj"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(BinpickError, match=f"{path}, {message}"):
        objects.load_mesh(path)


def test_a_binary_stl_with_a_nan_vertex_is_refused(tmp_path):
    import trimesh

    path = tmp_path / "part.stl"
    trimesh.creation.box((0.05, 0.04, 0.03)).export(path)
    data = bytearray(path.read_bytes())
    data[84 + 50 * 2 + 12 : 84 + 50 * 2 + 16] = np.float32(np.nan).tobytes()  # triangle 3, first vertex x
    path.write_bytes(bytes(data))
    with pytest.raises(BinpickError, match="triangle 3 has a vertex that is not finite"):
        objects.load_mesh(path)


def test_an_object_set_with_a_corrupt_mesh_is_one_line(tmp_path):
    parts = tmp_path / "parts"
    parts.mkdir()
    (parts / "bad.obj").write_text("\n".join(["v nan 0.0 nan", *CUBE_V, *CUBE_F]) + "\n")
    result = _cli("run", "--object-set", str(parts), "--objects", "2", "--proposer", "analytic", "--no-record",
                  "--out", str(tmp_path / "o"))  # fmt: skip
    assert result.returncode == 2 and "bad.obj, line 1: vertex 1 is not finite" in _one_line(result)


# ---- 6. the output directory -----------------------------------------------------------------------
@pytest.mark.parametrize("out, message", [("", "--out is empty"), ("/", "the filesystem's root")])
def test_an_empty_or_root_out_is_refused(tmp_path, out, message):
    result = _cli("run", "--objects", "2", "--no-record", "--out", out, cwd=tmp_path)
    assert result.returncode == 2 and message in _one_line(result)
    assert not (tmp_path / "report.json").exists()


def _contend(out: str, start, done, results) -> None:
    start.wait()
    try:
        with outdir.claim(Path(out)):
            results.put("won")
            done.wait()  # hold it until every contender has tried
    except BinpickError:
        results.put("refused")
        done.wait()


def test_a_stale_lock_is_taken_over_by_exactly_one_of_many(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # its PID is no longer a live process
    ctx = multiprocessing.get_context("fork")
    contenders = 6
    for trial in range(40):
        out = tmp_path / f"t{trial}"
        out.mkdir()
        (out / outdir.LOCK).write_text(f"{dead.pid}\n")
        start, done, results = ctx.Barrier(contenders), ctx.Barrier(contenders), ctx.Queue()
        procs = [ctx.Process(target=_contend, args=(str(out), start, done, results)) for _ in range(contenders)]
        for p in procs:
            p.start()
        outcomes = sorted(results.get(timeout=60) for _ in procs)
        for p in procs:
            p.join(timeout=60)
        assert outcomes.count("won") == 1, f"trial {trial}: {outcomes}"
        assert not (out / outdir.LOCK).exists()


def test_a_refused_checkpoint_leaves_no_empty_out(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    out = tmp_path / "new" / "run"
    result = _cli("run", "--checkpoint", str(bad), "--objects", "2", "--no-record", "--out", str(out))
    assert result.returncode == 2 and "not a readable torch file" in _one_line(result)
    assert not out.exists() and not out.parent.exists()


# ---- 7. plugins are the user's code ----------------------------------------------------------------
PLUGIN = textwrap.dedent("""
    import time
    from binpick.perception import make_proposer

    def broken():
        raise RuntimeError("no licence server")

    def slow_after(calls=2):
        analytic, seen = make_proposer("analytic"), [0]

        def propose(request):
            seen[0] += 1
            if seen[0] > calls:
                time.sleep(60)
            return analytic(request)
        return propose
""")


def test_a_factory_that_raises_is_named_as_the_plugin(tmp_path):
    (tmp_path / "myplug.py").write_text(PLUGIN)
    result = _cli("run", "--proposer", "myplug:broken", "--objects", "2", "--no-record", "--out", "o", cwd=tmp_path)
    line = _one_line(result)
    assert result.returncode == 2 and "internal error" not in line
    assert "myplug:broken" in line and "RuntimeError: no licence server" in line


def test_a_proposer_past_its_time_limit_ends_the_episode_with_its_picks(tmp_path):
    (tmp_path / "myplug.py").write_text(PLUGIN)
    t0 = time.monotonic()
    result = _cli("run", "--proposer", "myplug:slow_after", "--objects", "3", "--seed", "2", "--no-record",
                  "--quiet", "--out", "o", "--set", "perception.timeout_s=2", cwd=tmp_path)  # fmt: skip
    assert time.monotonic() - t0 < 170
    line = _one_line(result)
    assert result.returncode == 2 and "took over 2 s on one call" in line and "the picks so far are in" in line
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["stop_reason"] == "error" and "took over 2 s" in report["error"]
    assert report["attempts"] >= 1


# ---- 8. sweep tables -------------------------------------------------------------------------------
def test_rows_that_are_not_episode_rows_are_skipped_with_one_warning(tmp_path, capsys):
    from binpick.experiments.report import write

    out = tmp_path / "sweep"
    run_sweep(SweepSpec(seeds=[0, 1], record=False), out, workers=1, task=FAKE)
    rows = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    no_config = {k: v for k, v in rows[1].items() if k != "config"} | {"key": "default/seed_7"}
    with open(out / "episodes.jsonl", "a") as f:
        f.write('["valid JSON", "not an object"]\n' + json.dumps(no_config) + "\n")
    assert sorted(r["seed"] for r in load_rows(out).values()) == [0, 1]
    load_rows(out)
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and "line 3 (a JSON list, not an object) and 1 more" in err
    paths = write(out)  # the report, despite both lines
    assert Path(paths["markdown"]).is_file()
    counts = run_sweep(SweepSpec(seeds=[0, 1, 2], record=False), out, workers=1, task=FAKE)  # and the resume
    assert counts == {"skipped": 2, "ok": 1, "error": 0}


# ---- 9. values from outside ------------------------------------------------------------------------
def _serve(policy) -> str:
    port = _free_port()
    ready = threading.Event()
    from binpick.remote.proposer_server import decode

    kw = {"ready": lambda url: ready.set(), "name": "wide", "decode": decode}
    threading.Thread(target=server.serve, args=(policy, port), kwargs=kw, daemon=True).start()
    assert ready.wait(30)
    return f"tcp://127.0.0.1:{port}"


def test_a_served_grasp_wider_than_the_hand_is_fitted_to_it(tmp_path):
    from binpick.experiments.runner import run_episode
    from binpick.perception import make_proposer

    analytic = make_proposer("analytic")

    def ten_metres(request):
        return [dict(position=g.position, rotation=g.rotation, width_m=10.0, score=g.score) for g in analytic(request)]

    url = _serve(ten_metres)
    cfg = load_config(overrides=["scene.objects=2", "seed=2", "perception.proposer=remote", f"perception.url={url}"])
    report = run_episode(cfg, tmp_path / "run", record=False)
    grasps = [p["grasp"] for p in report["picks"] if p.get("grasp")]
    assert grasps and all(g["width_m"] <= cfg.robot.gripper.max_width_m for g in grasps)


def test_a_nan_action_in_the_gym_environment_raises():
    import gymnasium

    import binpick  # noqa: F401  (registers the environment)

    env = gymnasium.make("binpick/BinPick-v0", objects=2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.full(7, np.nan, dtype=np.float32))
    far = env.action_space.sample()
    far[0] = env.action_space.high[0] + 1.0
    with pytest.raises(ValueError, match=r"action\[0\].*outside the action space"):
        env.step(far)
    env.close()


@pytest.mark.parametrize(
    "reply, message",
    [
        (b"", "an empty message"),
        (b"\xc1 not msgpack", "13 bytes that are not a binpick message (FormatError"),
        (wire.pack({"v": wire.PROTOCOL, "ok": False, "error": ""}), "answered not ok, without saying why"),
    ],
)
def test_a_server_error_says_what_was_wrong(reply, message):
    with pytest.raises(BinpickError) as caught:
        client.RemoteProposer(_fake_server(reply), timeout_s=5)
    assert message in str(caught.value) and "()" not in str(caught.value)


def test_a_policy_error_without_a_message_is_named():
    def silent(request):
        raise ValueError

    reply = server._answer(wire.pack({"v": wire.PROTOCOL, "op": "propose", "request": {}}), silent, "x", 0.1,
                           lambda fields: fields)  # fmt: skip
    assert reply["error"] == "the policy raised ValueError (with no message)"

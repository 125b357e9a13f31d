"""The third reliability probe (issue 36): each case as the probe ran it, and what a user gets now."""

import json
import math

import msgpack
import pytest
from _helpers import cli, fake_server, one_line

from binpick.core.errors import BinpickError
from binpick.core.wire import PROTOCOL


def here(*args, timeout=None, **_):
    """`binpick ARGS` in this process (no interpreter start-up per case): its exit status and what it printed to
    stderr, as `cli` returns them. The cases that need a process of their own (signals, environment, warnings)
    use `cli`."""
    import contextlib
    import io
    from types import SimpleNamespace

    from binpick.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's own exit, after its one line
            code = exc.code
    return SimpleNamespace(returncode=code, stderr=err.getvalue())


def test_a_seed_range_without_bound_is_refused_before_anything_is_built(tmp_path):
    run = here("sweep", "--seeds", "0:1000000000", "--objects", "2", "--workers", "1", "--no-record",
              "--out", str(tmp_path / "x"), timeout=60)  # fmt: skip
    assert run.returncode == 2 and "names 1,000,000,000 seeds; at most 100,000" in one_line(run)
    assert not (tmp_path / "x" / "episodes.jsonl").exists()


@pytest.mark.parametrize("slot", [1e300, math.nan, -100.0, "0.1", True])
def test_a_policy_servers_hello_with_an_impossible_slot_is_refused(slot):
    from binpick.perception.remote import RemoteProposer

    hello = msgpack.packb({"v": PROTOCOL, "ok": True, "name": "x", "slot_s": slot})
    with pytest.raises(BinpickError, match="malformed hello"):
        RemoteProposer(fake_server(hello), timeout_s=5)


def test_a_port_outside_1_to_65535_is_refused_on_both_sides(tmp_path):
    serve = here("serve", "--proposer", "analytic", "--port", "99999", timeout=60)
    assert serve.returncode == 2 and "a TCP port is 1 to 65535, got 99999" in one_line(serve)
    run = here("run", "--policy-url", "tcp://127.0.0.1:99999", "--objects", "2", "--no-record",
              "--out", str(tmp_path / "o"), timeout=60)  # fmt: skip
    assert run.returncode == 2 and "a TCP port is 1 to 65535" in one_line(run)


def test_a_config_from_a_pipe_or_dev_null_is_read(tmp_path):
    import os

    from binpick.config import load_config

    assert load_config("/dev/null").scene.objects == 30  # empty: the defaults
    r, w = os.pipe()
    os.write(w, b"scene:\n  objects: 4\n")
    os.close(w)
    assert load_config(f"/dev/fd/{r}").scene.objects == 4  # what `--config <(...)` passes


@pytest.mark.parametrize(
    "content, message",
    [(b"scene: \xff\xfe\n", "not UTF-8 text"), (b"a: " + b"[" * 5000 + b"]" * 5000, "nested too deep")],
)
def test_a_config_that_is_not_text_or_nests_without_end_is_one_line(tmp_path, content, message):
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(content)
    run = here("run", "--config", str(bad), "--objects", "2", "--no-record", "--out", str(tmp_path / "o"), timeout=60)
    assert run.returncode == 2 and message in one_line(run)


@pytest.mark.parametrize("flag", ["--set", "--option"])
def test_a_value_nested_5000_deep_is_one_line(tmp_path, flag):
    deep = "x=" + "[" * 5000 + "]" * 5000
    if flag == "--set":
        run = here("run", "--set", "scene." + deep, "--no-record", "--out", str(tmp_path / "o"), timeout=60)
    else:
        run = here("serve", "--proposer", "analytic", "--port", "5999", "--option", deep, timeout=60)
    assert run.returncode == 2 and "nested too deep" in one_line(run)


def test_a_flag_out_of_range_is_blamed_on_the_flag_not_the_config_file(tmp_path):
    run = here("run", "--objects", "10000", "--no-record", "--out", str(tmp_path / "o"), timeout=60)
    line = one_line(run)
    assert run.returncode == 2 and "the command line (scene.objects = 10000)" in line and "cell_default" not in line


def test_help_texts_say_percent_once_and_errors_name_the_command_once():
    from binpick.cli import build_parser

    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices  # noqa: SLF001  (argparse keeps them only here)
    for name, sub in commands.items():
        assert "%%" not in sub.format_help(), name
    top = here("--no-such-flag", timeout=60)
    assert top.returncode == 2 and "(see binpick --help)" in one_line(top)
    run = here("run", "--objects", "zero", timeout=60)
    assert run.returncode == 2 and "(see binpick run --help)" in one_line(run)


@pytest.mark.parametrize(
    "urdf, message", [("/etc/passwd", "is not a URDF"), ("/no/such.urdf", "not found (robot.urdf)")]
)
def test_a_robot_description_that_is_not_one_is_one_line(tmp_path, urdf, message):
    run = here("run", "--set", f"robot.urdf={urdf}", "--objects", "2", "--no-record", "--out", str(tmp_path / "o"))
    assert run.returncode == 2 and message in one_line(run)


def test_out_paths_the_filesystem_refuses_are_one_short_line(tmp_path):
    name = here("run", "--objects", "2", "--no-record", "--out", str(tmp_path / ("a" * 300)), timeout=60)
    assert name.returncode == 2 and "a folder name of 300 bytes; at most 255" in one_line(name)
    deep = here("run", "--objects", "2", "--no-record", "--out", str(tmp_path / ("b/" * 2500)), timeout=60)
    line = one_line(deep)
    assert deep.returncode == 2 and "at most 4000" in line and len(line) < 300
    for command in (["train", "--data", str(tmp_path), "--val", str(tmp_path)], ["dataset", "--scenes", "1"]):
        a_file = tmp_path / "a_file"
        a_file.write_text("x")
        run = here(*command, "--out", str(a_file), timeout=60)
        assert run.returncode == 2 and "is a file, not a directory" in one_line(run), command


@pytest.mark.parametrize("where", ["BINPICK_CACHE", "HOME"])
def test_a_cache_or_home_that_cannot_be_written_costs_time_not_the_run(tmp_path, where):
    import os

    blocked = tmp_path / "a_file"
    blocked.write_text("x")  # nothing can be created under a file, not even by root
    env = {k: v for k, v in os.environ.items() if k != "BINPICK_CACHE"} | {where: str(blocked / "cache")}
    out = tmp_path / "o"
    run = cli("run", "--objects", "2", "--seed", "5", "--no-record", "--quiet", "--out", str(out), env=env)
    assert run.returncode == 0, run.stderr
    assert (out / "report.json").is_file()


def test_a_mesh_too_large_for_bullet_is_refused_with_the_limit(tmp_path):
    import trimesh

    sets = tmp_path / "set"
    sets.mkdir()
    trimesh.creation.icosphere(subdivisions=7, radius=0.03).export(sets / "ball.obj")  # 327,680 faces
    run = here("run", "--object-set", str(sets), "--objects", "1", "--no-record", "--out", str(tmp_path / "o"))
    assert run.returncode == 2 and "327,680 faces; binpick takes at most 100,000" in one_line(run)


def test_a_depth_noise_of_a_megametre_is_refused(tmp_path):
    run = here("run", "--set", "camera.depth_noise_m=1e6", "--no-record", "--out", str(tmp_path / "o"))
    assert run.returncode == 2 and "camera.depth_noise_m" in one_line(run)


def test_a_bin_that_only_looked_empty_is_named_so(tmp_path, monkeypatch):
    from binpick.config import load_config
    from binpick.experiments.runner import run_episode
    from binpick.perception import pile

    monkeypatch.setattr(pile, "empty", lambda *args: True)  # a camera that sees no parts
    report = run_episode(load_config(overrides=["scene.objects=3", "seed=1"]), tmp_path / "o", record=False)
    assert report["stop_reason"] == "looked_empty" and report["remaining"] >= 1


def test_report_on_a_missing_directory_or_a_file_says_so(tmp_path):
    missing = here("report", str(tmp_path / "nope"), timeout=60)
    assert missing.returncode == 2 and "no such directory" in one_line(missing)
    a_file = tmp_path / "notes.txt"
    a_file.write_text("x")
    file = here("report", str(a_file), timeout=60)
    assert file.returncode == 2 and "is a file" in one_line(file)


@pytest.fixture(scope="module")
def two_episodes(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "s"
    run = cli("sweep", "--seeds", "0:2", "--objects", "2", "--set", "perception.proposer=analytic", "--workers", "2",
              "--no-record", "--out", str(out), timeout=600)  # fmt: skip
    assert run.returncode == 0, run.stderr
    return out


def _episodes_in(out) -> str:
    return (out / "report.md").read_text().splitlines()[2]


def test_a_torn_first_line_does_not_hide_its_finished_episode(two_episodes, tmp_path):
    import shutil

    out = tmp_path / "s"
    shutil.copytree(two_episodes, out)
    table = out / "episodes.jsonl"
    first, second = table.read_text().splitlines()
    table.write_text(first[: len(first) // 2] + "\n" + second + "\n")  # a torn first line
    run = here("report", str(out), timeout=120)
    assert run.returncode == 0, run.stderr
    assert _episodes_in(out).startswith("2 episodes")


def test_a_row_with_a_wrongly_typed_value_is_skipped_with_a_warning(two_episodes, tmp_path):
    import json
    import shutil

    out = tmp_path / "s"
    shutil.copytree(two_episodes, out)
    table = out / "episodes.jsonl"
    rows = [json.loads(line) for line in table.read_text().splitlines()]
    rows[1]["successes"] = "three"
    table.write_text("".join(json.dumps(r) + "\n" for r in rows))
    run = here("report", str(out), timeout=120)
    assert run.returncode == 0, run.stderr
    assert "successes of the wrong type" in run.stderr and "internal error" not in run.stderr


def test_a_malformed_request_is_not_blamed_on_the_policy():
    from binpick.core.wire import pack
    from binpick.remote import proposer_server, server

    seen = []
    reply = server._answer(pack({"v": PROTOCOL, "op": "propose", "request": {"rgb": 1}}), seen.append, "x", 0.1,
                           proposer_server.decode)  # fmt: skip
    assert reply["ok"] is False and reply["error"].startswith("malformed request (KeyError") and seen == []


def test_sigterm_during_start_up_always_ends_the_run_with_143(tmp_path):
    """At any moment of the start-up, the imports included (trimesh's import guard swallowed it, a half-imported
    scipy broke): the probe's delays, and around them, since machines differ in speed."""
    import signal
    import subprocess
    import sys
    import time

    ended = []
    for k, delay in enumerate((0.4, 0.8, 1.0, 1.1, 1.5, 2.0)):
        run = subprocess.Popen([sys.executable, "-m", "binpick.cli", "run", "--objects", "2", "--no-record", "--quiet",
                                "--out", str(tmp_path / f"o{k}")], stderr=subprocess.PIPE, text=True)  # fmt: skip
        time.sleep(delay)
        run.send_signal(signal.SIGTERM)
        _, err = run.communicate(timeout=120)
        report = tmp_path / f"o{k}" / "report.json"
        # A fast machine is past the set-up by 2 s: then the run is terminated and reports, quietly (--quiet).
        ran = report.is_file() and json.loads(report.read_text())["stop_reason"] == "terminated"
        last = err.strip().splitlines()[-1][:60] if err.strip() else ""
        # A loaded machine may still be starting the interpreter at the first delay, before any of binpick runs:
        # the default action ends it, silently, and nothing was begun (no output directory) that could be lost.
        if run.returncode == -signal.SIGTERM and not err.strip() and not (tmp_path / f"o{k}").exists():
            run.returncode, last = 143, "binpick: terminated (before the interpreter ran binpick)"
        ended.append((delay, run.returncode, last, ran, "Traceback" in err or "Exception ignored" in err))
    assert all(code == 143 and (line.startswith("binpick: terminated") or ran) and not noise
               for _, code, line, ran, noise in ended), ended  # fmt: skip


def test_ctrl_c_while_the_report_is_made_is_held_until_it_is_saved(tmp_path, monkeypatch):
    import os
    import signal

    from binpick.cell.episode import Cell
    from binpick.config import load_config
    from binpick.experiments.runner import run_episode

    settle = Cell.wrap_up

    def impatient(self):  # three Ctrl-C while the last parts settle, as the probe pressed them
        for _ in range(3):
            os.kill(os.getpid(), signal.SIGINT)
        settle(self)

    monkeypatch.setattr(Cell, "wrap_up", impatient)
    out = tmp_path / "o"
    report = run_episode(load_config(overrides=["scene.objects=2", "seed=1", "perception.proposer=analytic"]), out,
                         record=False)  # fmt: skip
    assert (out / "report.json").is_file() and report["picks"]


def test_a_second_run_into_a_finished_out_is_refused_and_keeps_its_results(tmp_path):
    out = tmp_path / "d"
    first = cli("run", "--objects", "2", "--seed", "1", "--proposer", "analytic", "--quiet", "--out", str(out))
    assert first.returncode == 0, first.stderr
    before = {p.name: p.read_bytes() for p in (out / "report.json", out / "run.rrd")}
    again = cli("run", "--objects", "2", "--quiet", "--out", str(out), timeout=60)
    assert again.returncode == 2 and "holds a finished run" in one_line(again)
    assert {p.name: p.read_bytes() for p in (out / "report.json", out / "run.rrd")} == before


def test_a_run_that_fails_while_setting_up_leaves_an_earlier_recording_alone(tmp_path):
    out = tmp_path / "d"
    out.mkdir()
    (out / "run.rrd").write_bytes(b"an earlier run's recording")
    broken = tmp_path / "set"
    broken.mkdir()
    (broken / "empty.obj").write_text("")
    run = cli("run", "--object-set", str(broken), "--objects", "1", "--quiet", "--out", str(out), timeout=120)
    assert run.returncode == 2
    assert (out / "run.rrd").read_bytes() == b"an earlier run's recording"
    assert not (out / "run.partial.rrd").exists()


def test_an_error_of_the_environment_is_one_line_not_an_internal_error(two_episodes, tmp_path):
    """The search for paths where an OSError escapes on user input: report's plots folder, for one. The CLI
    names any OSError in one line with exit 2."""
    import shutil

    out = tmp_path / "s"
    shutil.copytree(two_episodes, out)
    (out / "plots").write_text("a file where the report puts its plots folder")
    run = here("report", str(out), timeout=120)
    line = one_line(run)
    assert run.returncode == 2 and "internal error" not in line and "plots" in line


def test_a_bad_set_value_is_blamed_on_the_set_when_no_flag_gave_the_key(tmp_path):
    run = here("run", "--set", "scene.objects=abc", "--no-record", "--out", str(tmp_path / "o"), timeout=60)
    line = one_line(run)
    assert run.returncode == 2 and "with --set overrides: scene.objects" in line and "command line" not in line


def test_a_torchscript_file_as_checkpoint_is_one_line_without_torchs_warning(tmp_path):
    import torch

    scripted = tmp_path / "scripted.pt"
    torch.jit.save(torch.jit.script(torch.nn.Linear(2, 2)), str(scripted))  # torch.load warns on these
    run = cli("run", "--checkpoint", str(scripted), "--objects", "2", "--no-record", "--out", str(tmp_path / "o"))
    assert run.returncode == 2 and "is not a readable torch file" in one_line(run)  # one line: no UserWarning

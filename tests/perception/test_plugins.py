"""Your own policy: MODULE:FACTORY and entry-point proposers, and the example policy, end to end."""

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import binpick
from binpick.core.errors import BinpickError

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args, cwd, env=None, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "binpick.cli", *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env
    )


def test_public_api_is_importable_from_the_top_level():
    assert binpick.Grasp.__name__ == "Grasp"
    assert "hand" in binpick.PerceptionRequest.__dataclass_fields__
    propose = binpick.make_proposer("analytic")
    assert callable(propose)


def test_a_module_beside_the_user_runs_as_a_proposer_and_the_report_names_it(tmp_path):
    (tmp_path / "myprop.py").write_text(
        textwrap.dedent(
            """
            import binpick

            def make(**options):
                inner = binpick.make_proposer("analytic")
                return lambda request: inner(request)
            """
        )
    )
    out = tmp_path / "out"
    r = _cli("run", "--proposer", "myprop:make", "--objects", "2", "--seed", "3", "--no-record", "--quiet",
             "--out", str(out), cwd=tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["proposer"] == "myprop:make"
    assert report["attempts"] >= 1 and report["successes"] >= 1


def test_the_example_policy_clears_a_small_pile(tmp_path):
    out = tmp_path / "out"
    r = _cli("run", "--proposer", "highest_first:make", "--objects", "5", "--seed", "1", "--no-record", "--quiet",
             "--out", str(out), cwd=ROOT / "examples")  # fmt: skip
    assert r.returncode == 0, r.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["proposer"] == "highest_first:make"
    assert report["clearance"] >= 0.6


@pytest.mark.parametrize(
    "source, spec, message",
    [
        ("", "nosuch:make", "no module 'nosuch'"),
        ("make = 3\n", "badprop:make", "has no callable 'make'"),
        ("def make():\n    return 5\n", "badprop:make", "returned int, not a callable"),
        ("def make():\n    return lambda r: r\n", "badprop:make:x", "expected MODULE:FACTORY"),
        ("raise RuntimeError('boom')\n", "badprop:make", "importing badprop failed: RuntimeError: boom"),
    ],
)
def test_a_broken_plugin_is_one_clear_line(tmp_path, monkeypatch, source, spec, message):
    (tmp_path / "badprop.py").write_text(source)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(sys.modules, "badprop", raising=False)
    with pytest.raises(BinpickError, match=message):
        binpick.make_proposer(spec)


def test_malformed_grasps_from_a_plugin_are_a_clear_error():
    from binpick.perception.grasp import as_proposal

    good = dict(position=[0.5, 0, 0.05], rotation=np.eye(3)[:, [1, 0, 2]] * [1, 1, -1], width_m=0.05, score=1.0)
    assert len(as_proposal([good], 0.08).grasps) == 1
    with pytest.raises(BinpickError, match="no 'rotation'"):
        as_proposal([dict(position=[0, 0, 0], width_m=0.05, score=1.0)], 0.08)
    with pytest.raises(BinpickError, match="not a rotation matrix"):
        as_proposal([{**good, "rotation": np.ones((3, 3))}], 0.08)
    with pytest.raises(BinpickError, match="returned None"):
        as_proposal(None, 0.08)


def test_an_installed_package_registers_a_name_through_the_entry_point_group(tmp_path):
    dist = tmp_path / "fakeprop-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fakeprop\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[binpick.proposers]\nfancy = fakeprop_mod:make\n")
    (tmp_path / "fakeprop_mod.py").write_text("def make(**o):\n    return lambda request: []\n")
    code = (
        "import binpick; from binpick.config import load_config; "
        "p = binpick.make_proposer('fancy'); "
        "c = load_config(overrides=['perception.proposer=fancy']); "
        "print(callable(p), p(None), type(c.perception).__name__)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                       env={**__import__("os").environ, "PYTHONPATH": str(tmp_path)}, timeout=120)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "[]", "PluginConfig"]


def test_an_unknown_name_is_refused_at_config_time():
    from binpick.config import load_config

    with pytest.raises(BinpickError, match="unknown proposer 'graspvd'.*MODULE:FACTORY"):
        load_config(overrides=["perception.proposer=graspvd"])


def test_a_plugin_slot_and_options_come_from_the_config():
    from binpick.config import load_config, perception_budget_s

    cfg = load_config(overrides=["perception.proposer=m:f", "perception.options.k=3", "perception.compute_s=0.2"])
    assert cfg.perception.factory_options() == {"k": 3}
    assert perception_budget_s(cfg) == 0.2
    assert cfg.perception.charges_overrun
    assert not load_config(overrides=["perception.proposer=analytic"]).perception.charges_overrun


# ---- issue 46: a plugin is the user's code, and only theirs --------------------------------------------------------
def _plugin(tmp_path, monkeypatch, source: str, name: str = "probe4prop") -> None:
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(source))
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(sys.modules, name, raising=False)


def test_a_config_cannot_name_a_standard_library_function_as_a_plugin(tmp_path, monkeypatch):
    from binpick.config import load_config
    from binpick.perception.factory import build_proposer

    marker = tmp_path / "OS_SYSTEM_RAN"
    monkeypatch.chdir(tmp_path)
    cfg = load_config(None, ["perception.proposer=os:system", f"perception.options.command=touch {marker}"])
    with pytest.raises(BinpickError, match="standard-library module"):
        build_proposer(cfg.perception)
    assert not marker.exists()
    for spec in ("subprocess:call", "builtins:exec", "os.path:join"):
        with pytest.raises(BinpickError, match="standard-library module"):
            binpick.make_proposer(spec)


def test_a_factory_imported_from_elsewhere_is_refused_before_it_runs(tmp_path, monkeypatch):
    _plugin(tmp_path, monkeypatch, "from subprocess import call as make\n")
    with pytest.raises(BinpickError, match="'make' is not defined in probe4prop; name it where it is defined: "
                                           "subprocess:make"):  # fmt: skip
        binpick.make_proposer("probe4prop:make", args="true")


def test_a_factory_that_never_returns_is_stopped_by_the_timeout(tmp_path, monkeypatch):
    import time

    from binpick.config import load_config
    from binpick.perception.factory import build_proposer

    _plugin(tmp_path, monkeypatch, "import time\ndef make(**o):\n    time.sleep(600)\n")
    cfg = load_config(None, ["perception.proposer=probe4prop:make", "perception.timeout_s=0.5"])
    t0 = time.perf_counter()
    with pytest.raises(BinpickError, match="its factory took over 0.5 s; raise perception.timeout_s"):
        build_proposer(cfg.perception)
    assert time.perf_counter() - t0 < 5


GOOD_R = np.eye(3)[:, [1, 0, 2]] * [1, 1, -1]  # straight down, determinant +1


@pytest.mark.parametrize(
    "position, rotation, message",
    [
        (np.zeros(2), np.eye(2), "grasp 0 is malformed"),  # a 2-vector and a 2x2 (the probe's badshape)
        (np.array([0.5, 0, 0.05]), np.zeros((3, 3)), "not a rotation matrix"),  # the probe's badrot
        (np.array([0.5, 0, 0.05]), -GOOD_R, "not a rotation matrix"),  # a reflection: determinant -1
        (np.array([0.5, 0, 0.05]), 2 * GOOD_R, "not a rotation matrix"),
    ],
)
def test_a_plugins_grasp_objects_are_checked_as_served_ones_are(position, rotation, message):
    from binpick.perception.grasp import Grasp, as_proposal

    assert len(as_proposal([Grasp(np.array([0.5, 0, 0.05]), GOOD_R, 0.05, 1.0)], 0.08).grasps) == 1
    with pytest.raises(BinpickError, match=f"the proposer returned a malformed grasp: .*{message}"):
        as_proposal([Grasp(position, rotation, 0.05, 1.0)], 0.08)


def test_a_plugins_list_is_capped_at_the_requests_max_grasps():
    import time

    from binpick.perception.grasp import Grasp, Proposal, as_proposal

    many = (Grasp(np.array([0.5, 0, 0.05]), GOOD_R, 0.05, 1.0 - k * 1e-6) for k in range(200_000))
    t0 = time.perf_counter()
    kept = as_proposal(many, 0.08, max_grasps=20).grasps
    assert len(kept) == 20 and kept[0].score == 1.0 and time.perf_counter() - t0 < 1.0
    wrapped = Proposal([Grasp(np.array([0.5, 0, 0.05]), GOOD_R, 0.05, 1.0)] * 30, {"heat": np.zeros(2)})
    assert len(as_proposal(wrapped, 0.08, max_grasps=20).grasps) == 20


def test_a_sweep_or_bench_with_a_plugin_that_cannot_load_refuses_before_any_episode(tmp_path):
    from _helpers import cli, one_line

    from binpick.experiments.sweep import SweepSpec, run_sweep

    spec = SweepSpec(objects=2, seeds=[0, 1], base=["perception.proposer=nosuch:thing"], record=False)
    with pytest.raises(BinpickError, match="no module 'nosuch'"):
        run_sweep(spec, tmp_path / "sweep", 1)
    assert not (tmp_path / "sweep" / "episodes.jsonl").exists()
    r = cli("bench", "--quick", "--proposer", "nosuch:thing", "--out", str(tmp_path / "bench"), cwd=tmp_path)
    assert r.returncode == 2 and "no module 'nosuch'" in one_line(r)
    assert not (tmp_path / "bench" / "bench.json").exists()

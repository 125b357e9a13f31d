"""Bad input: one clear line on stderr, a non-zero exit, never a traceback."""

import subprocess
import sys

import pytest


def _run(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "binpick.cli", *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "--objects", "0"], "must be at least 1"),
        (["run", "--objects", "-3"], "must be at least 1"),
        (["run", "--objects", "abc"], "expected a whole number"),
        (["run", "--objects", "150", "--no-record"], "use fewer objects"),
        (["run", "--objects", "500"], "scene.objects"),
        (["run", "--object-set", "/no/such/dir"], "neither a built-in set"),
        (["run", "--config", "/no/such.yaml"], "config file not found"),
        (["run", "--set", "scene.bogus=1"], "unknown config key 'scene.bogus'"),
        (["run", "--set", "source.center_m=[1.6,0,0]", "--no-record"], "cannot reach"),
        (["run", "--proposer", "magic", "--objects", "2", "--no-record"], "unknown proposer 'magic'"),
        (["run", "--checkpoint", "/no/such.pt", "--objects", "2", "--no-record"], "does not exist"),
        (
            ["run", "--proposer", "analytic", "--checkpoint", "x.pt", "--no-record"],
            "the analytic proposer has no option 'perception.checkpoint'",
        ),
        (["run", "--modality", "thermal"], "invalid choice"),
        (["run", "--reperceive", "--looks", "9"], "perception.reperceive.looks"),
        (["run", "--reperceive", "--look-height", "0.1"], "below the camera at the pre-grasp (0.223 m)"),
        (["run", "--look-height", "-1"], "must be above 0"),
        (["fly"], "invalid choice"),
        (["run", "--policy-url", "localhost:5555"], "perception.url: expected tcp://HOST:PORT"),
        (["run", "--policy-url", "tcp://127.0.0.1:5", "--proposer", "analytic"], "not both"),
        (["run", "--proposer", "nosuchmod:make", "--objects", "2", "--no-record"], "no module 'nosuchmod'"),
        (["serve", "--proposer", "analytic"], "--port"),
        (["bench", "--quick"], "--out"),
        (["report"], "give a sweep or bench directory, or --compare A B"),
        (["report", "--compare", "/no/a", "/no/b"], "no bench.json at /no/a"),
        (["dataset", "--scenes", "0", "--out", "OUT"], "must be at least 1"),
        (["dataset", "--scenes", "1", "--out", "OUT", "--object-set", "/no/such/dir"], "neither a built-in set"),
        (["dataset", "--scenes", "1", "--out", "OUT", "--min-objects", "9", "--max-objects", "3"], "must not exceed"),
        (["train", "--data", "/no/such/dir", "--val", "/no/such/dir", "--out", "OUT"], "no scenes in"),
        (["train", "--data", "OUT", "--val", "OUT", "--out", "OUT", "--set", "bogus=1"], "unknown config key"),
        (["evaluate", "--data", "/no/such/dir"], "no scenes in"),
        (["sweep", "--seeds", "x", "--out", "OUT"], "expected A:B"),
        (["sweep", "--seeds", "0:2", "--set", "motion.speed_frac=0.5,9", "--out", "OUT"], "motion.speed_frac"),
        (["sweep", "--seeds", "0:2", "--set", "nokey", "--out", "OUT"], "expected KEY=VALUE"),
        (["report", "/no/such/dir"], "no such directory"),
        (["evaluate", "--data", "OUT", "--checkpoint", "JUNK"], "not a readable torch file"),
        (["trials", "--trials", "0", "--out", "OUT"], "must be at least 1"),
        (["trials", "--trials", "5", "--out", "OUT", "--object-set", "/no/such/dir"], "neither a built-in set"),
        (["trials", "--trials", "5", "--out", "OUT", "--set", "perception.proposer=analytic"], "draws from GraspVDN"),
        (["train-quality", "--trials", "/no/such/dir", "--out", "OUT"], "no trials in"),
        (
            [
                "run",
                "--set",
                "perception.rerank=quality",
                "--set",
                "perception.quality_weights=/no/q.pt",
                "--objects",
                "2",
                "--no-record",
            ],
            "train them with binpick train-quality",
        ),
    ],
)
def test_bad_input_is_one_line(args, message, tmp_path):
    (tmp_path / "junk.pt").write_bytes(b"junk")
    (tmp_path / "scene_00000.npz").write_bytes(b"junk")
    args = [str(tmp_path) if a == "OUT" else str(tmp_path / "junk.pt") if a == "JUNK" else a for a in args]
    result = _run(*args, "--out", str(tmp_path)) if args[0] == "run" else _run(*args)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert message in lines[0]


def test_corrupt_mesh_is_one_line(tmp_path):
    objects = tmp_path / "objs"
    objects.mkdir()
    (objects / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 3\n")
    result = _run("run", "--object-set", str(objects), "--objects", "2", "--no-record", "--out", str(tmp_path))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "broken.obj" in result.stderr


def test_help_lists_the_flags():
    result = _run("run", "--help")
    assert result.returncode == 0
    flags = ("--objects", "--seed", "--proposer", "--object-set", "--config", "--set", "--out", "--no-record")
    for flag in (*flags, "--reperceive", "--no-reperceive", "--look-height", "--looks"):
        assert flag in result.stdout

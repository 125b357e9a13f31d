"""The same seed gives the same picks and cell time whichever SIMD code paths numpy, OpenBLAS and torch take.

Each episode runs in its own process, once as this CPU chooses and once forced onto the AVX2 paths,
and every pick must match. On a CPU without AVX-512 both runs take the same paths, so there this test
proves only that runs repeat (it is a no-op for the cross-path claim); `benchmarks/cpu_paths.py` runs the
full comparison over many seeds.
"""

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

AVX2 = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Haswell",
    "ATEN_CPU_CAPABILITY": "avx2",
    # What a real AVX2 machine changes as well: torch's convolutions (oneDNN) and BLAS (MKL).
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
}


def _has_avx512() -> bool:
    try:
        return "avx512f" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


def _episode(out: Path, proposer: str, env: dict, objects: int = 5, seed: int = 3) -> dict:
    cmd = [sys.executable, "-m", "binpick.cli", "run", "--objects", str(objects), "--seed", str(seed)]
    cmd += ["--proposer", proposer]
    cmd += ["--no-record", "--quiet", "--out", str(out)]
    result = subprocess.run(cmd, env=os.environ | env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    report = json.loads((out / "report.json").read_text())
    picks = [(p["object"], p["outcome"], p["reason"], p["end_s"], p["grasp"]) for p in report["picks"]]
    return {"picks": picks, "sim_time_s": report["sim_time_s"], "mpph": report["mpph"]}


def _both_paths(tmp_path: Path, proposer: str, **episode) -> tuple[dict, dict]:
    with ThreadPoolExecutor(2) as pool:
        native = pool.submit(_episode, tmp_path / "native", proposer, {}, **episode)
        forced = pool.submit(_episode, tmp_path / "avx2", proposer, AVX2, **episode)
        return native.result(), forced.result()


@pytest.mark.parametrize("proposer", ["analytic", "graspvdn"])
def test_default_and_avx2_code_paths_give_the_same_picks(tmp_path, proposer):
    a, b = _both_paths(tmp_path, proposer)
    assert a["picks"], "the episode made no attempt"
    assert a == b, f"AVX-512 on this CPU: {_has_avx512()}"


@pytest.mark.slow
@pytest.mark.parametrize("proposer", ["analytic", "graspvdn"])
def test_a_full_30_object_bin_gives_the_same_picks_on_both_code_paths(tmp_path, proposer):
    """The default episode, 30 objects: a long pile history in which one differing bit would show."""
    a, b = _both_paths(tmp_path, proposer, objects=30, seed=0)
    assert len(a["picks"]) >= 10
    assert a == b, f"AVX-512 on this CPU: {_has_avx512()}"


@pytest.mark.parametrize(
    "args, said",
    [
        (["--seeds", "0", "--proposers", "nosuch:thing"], "no module 'nosuch'"),  # nothing ran: not "0/0 identical"
        (["--seeds", "a"], "seeds"),  # the sweep's own one-line error, shown
    ],
)
def test_the_cpu_paths_benchmark_fails_when_a_sweep_fails(tmp_path, args, said):
    root = Path(__file__).resolve().parents[2]
    cmd = [sys.executable, "-m", "benchmarks.cpu_paths", "--objects", "2", *args, "--out", str(tmp_path / "cpu")]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=root)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "Traceback" not in result.stderr and "identical picks" not in result.stdout
    line = result.stderr.strip().splitlines()[-1]
    assert line.startswith("cpu_paths.py: error: the default sweep failed (exit 2)") and said in line, line

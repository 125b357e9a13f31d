"""The same sweep under the default SIMD code paths and forced onto AVX2, side by side, with the picks diffed.

    .venv/bin/python -m benchmarks.cpu_paths --seeds 0:10 --objects 30

numpy, OpenBLAS and torch pick their kernels by CPU, and kernels round differently in the last bit.
The AVX2 run sets the variables that force numpy, OpenBLAS and ATen onto their AVX2 paths; with `--full`
it also caps oneDNN and MKL (torch's convolutions and BLAS) at AVX2, as a real AVX2 machine would. Both
sweeps run at once, one worker each, and every episode's picks (object, outcome, reason, end time) and
cell time are compared. On a CPU without AVX-512 both runs take the same paths and prove nothing: the
machine's AVX-512 flags are printed first.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from binpick.core.errors import script_main

AVX2 = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Haswell",
    "ATEN_CPU_CAPABILITY": "avx2",
}
AVX2_FULL = AVX2 | {"ONEDNN_MAX_CPU_ISA": "AVX2", "MKL_ENABLE_INSTRUCTIONS": "AVX2"}


def avx512_flags() -> list[str]:
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return []
    flags = next((line.split(":", 1)[1].split() for line in text.splitlines() if line.startswith("flags")), [])
    return sorted(f for f in flags if f.startswith("avx512"))


def signature(report: dict) -> dict:
    """What must match: every pick's object, outcome, reason and end time, and the cell time."""
    picks = [(p["object"], p["outcome"], p["reason"], p["end_s"]) for p in report["picks"]]
    return {"picks": picks, "sim_time_s": report["sim_time_s"], "successes": report["successes"]}


def sweep(out: Path, args, env: dict) -> subprocess.Popen:
    """One sweep in its own process; its stderr kept beside its directory, to show if it fails."""
    cmd = [sys.executable, "-m", "binpick.cli", "sweep", "--objects", str(args.objects), "--seeds", args.seeds]
    cmd += ["--set", f"perception.proposer={args.proposers}", "--workers", "1", "--no-record", "--out", str(out)]
    for setting in args.set:  # one value each: a grid axis here would be compared against itself
        cmd += ["--set", setting]
    out.parent.mkdir(parents=True, exist_ok=True)
    cache = out.with_name(f"{out.name}.cache")  # each path forms its own piles: a shared cache would hand one
    shutil.rmtree(cache, ignore_errors=True)  # path's piles to the other and compare nothing of their forming
    env = {**env, "BINPICK_CACHE": str(cache)}
    with open(out.with_suffix(".stderr"), "w") as err:
        return subprocess.Popen(cmd, env=os.environ | env, stdout=subprocess.DEVNULL, stderr=err)


def reports(out: Path) -> dict[str, dict]:
    found = {}
    for line in (out / "episodes.jsonl").read_text().splitlines():
        row = json.loads(line)
        if row.get("status") == "ok":
            found[row["dir"]] = json.loads((out / row["dir"] / "report.json").read_text())
    return found


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0:10")
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--proposers", default="graspvdn,analytic")
    ap.add_argument("--full", action="store_true", help="also cap oneDNN and MKL at AVX2")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a config key for both runs")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "logs" / "cpu_paths")
    args = ap.parse_args()
    flags = avx512_flags()
    print(f"CPU AVX-512 flags: {' '.join(flags) or 'none (both runs take the same paths)'}")
    forced = AVX2_FULL if args.full else AVX2
    print("AVX2 run: " + " ".join(f"{k}={v!r}" for k, v in forced.items()), flush=True)
    t0 = time.perf_counter()
    runs = {"default": sweep(args.out / "default", args, {}), "avx2": sweep(args.out / "avx2", args, forced)}
    codes = {name: p.wait() for name, p in runs.items()}
    print(f"both sweeps took {time.perf_counter() - t0:.0f} s")
    for name, code in codes.items():
        if code != 0:  # a sweep that failed, or lost an episode, proves nothing about code paths
            said = [line for line in (args.out / f"{name}.stderr").read_text().splitlines() if line.strip()]
            print(f"cpu_paths.py: error: the {name} sweep failed (exit {code}): {said[-1] if said else 'no message'}",
                  file=sys.stderr)  # fmt: skip
            return 2 if code == 2 else 1
    a, b = reports(args.out / "default"), reports(args.out / "avx2")
    same = 0
    print(f"{'episode':<32} {'default':>16} {'avx2':>16}  same")
    for key in sorted(set(a) | set(b)):
        sa, sb = (signature(r[key]) if key in r else None for r in (a, b))
        ok = sa is not None and sa == sb
        same += ok
        cell = [f"{s['successes']}/{len(s['picks'])} {s['sim_time_s']:.2f}s" if s else "missing" for s in (sa, sb)]
        print(f"{key:<32} {cell[0]:>16} {cell[1]:>16}  {'yes' if ok else 'NO'}")
    total = len(set(a) | set(b))
    print(f"identical picks and cell time: {same}/{total} episodes")
    if total == 0:
        print("cpu_paths.py: error: no episode ran, so nothing was compared", file=sys.stderr)
        return 1
    return 0 if same == total else 1


if __name__ == "__main__":
    sys.exit(script_main("cpu_paths.py", main))

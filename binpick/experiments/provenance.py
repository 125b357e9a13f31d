"""Where a figure came from, in one place: the machine, the commit, and the simulator's code id."""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
from pathlib import Path

CODE = ("binpick",)  # the simulator's code: the package, its configs, robots and objects inside it


def machine() -> dict:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "system": platform.system()}


def _git(root: Path, *args: str) -> str:
    return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True).stdout.strip()


def commit(root: Path, paths: tuple[str, ...] = (*CODE, "benchmarks")) -> str:
    """The short commit, marked +uncommitted where `paths` differ from it."""
    dirty = _git(root, "status", "--porcelain", "--", *paths)
    return _git(root, "rev-parse", "--short", "HEAD") + ("+uncommitted" if dirty else "")


def code_id(root: Path) -> str:
    """The simulator's code as git holds it: runs of the same code are reused when only scripts or docs changed."""
    trees = _git(root, "rev-parse", *(f"HEAD:{p}" for p in CODE)).split()
    dirty = _git(root, "status", "--porcelain", "--", *CODE)
    return hashlib.sha1(" ".join(trees).encode()).hexdigest()[:10] + ("+uncommitted" if dirty else "")

"""Output files that survive: an output directory claimed by one live run, and writes that fall back
rather than lose a finished episode."""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
from pathlib import Path

from binpick.errors import BinpickError

LOCK = ".binpick.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's live process
    return True


@contextlib.contextmanager
def claim(out_dir: Path, what: str = "--out"):
    """Create `out_dir`, check it is writable, and hold it for this process with a lock file naming our PID.

    A second live run into the same directory is refused; a lock left by a dead process is taken over.
    """
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out_dir, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise BinpickError(f"cannot write to {what} {out_dir}: {exc.strerror or exc}") from None
    lock = out_dir / LOCK
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and pid != os.getpid() and _alive(pid):
                raise BinpickError(
                    f"another binpick process (PID {pid}) is writing to {out_dir}; wait for it or choose another {what}"
                ) from None
            lock.unlink(missing_ok=True)  # stale: its process is gone
            continue
        with os.fdopen(fd, "w") as f:
            f.write(f"{os.getpid()}\n")
        break
    else:
        raise BinpickError(f"cannot lock {out_dir}: {lock} keeps reappearing")
    try:
        yield out_dir
    finally:
        with contextlib.suppress(OSError):
            if lock.read_text().strip() == str(os.getpid()):
                lock.unlink()


def write_json(path: Path, data) -> None:
    """Atomically: a reader sees the old file or the new one, never half of one."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(json.dumps(data, indent=2) + "\n")
        tmp.replace(path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def save_report(path: Path, report: dict) -> tuple[Path | None, str | None]:
    """Write the report where asked; if that fails (disk full, read-only), to a fallback file in the
    temporary directory, and failing that to stdout. Returns where it went (None: stdout) and why it is
    not where asked (None when it is)."""
    try:
        write_json(path, report)
        return Path(path), None
    except OSError as exc:
        problem = f"could not write {path}: {exc.strerror or exc}"
    fallback = Path(tempfile.gettempdir()) / f"binpick-report-{os.getpid()}.json"
    try:
        write_json(fallback, report)
        return fallback, problem
    except OSError:
        sys.stdout.write(json.dumps(report) + "\n")
        sys.stdout.flush()
        return None, problem


def terminate_torn_line(path: Path) -> None:
    """End a last line that a killed writer left without its newline, so the next append starts afresh."""
    path = Path(path)
    if not path.is_file() or path.stat().st_size == 0:
        return
    with open(path, "rb+") as f:
        f.seek(-1, os.SEEK_END)
        if f.read(1) != b"\n":
            f.write(b"\n")

"""Output files that survive: an output directory claimed by one live run, and writes that fall back
rather than lose a finished episode."""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import sys
import tempfile
from pathlib import Path

from binpick.core.errors import BinpickError

LOCK = ".binpick.lock"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's live process
    return True


NAME_MAX, PATH_MAX = 255, 4000  # Linux's limits on one name and (less some room for our files) a path


def shorten(text: str, keep: int = 80) -> str:
    """A path fit for one line of an error: its start and its end."""
    return text if len(text) <= keep else f"{text[: keep // 2]}...{text[-keep // 2 :]}"


def check_out_dir(text: str | Path, what: str = "--out") -> Path:
    """An output directory the user named: not empty, and not the filesystem's root."""
    if not str(text).strip():
        raise BinpickError(f"{what} is empty; give the directory to write into, e.g. {what} logs/run1")
    path = Path(text).expanduser()
    shown = shorten(str(text))
    long = next((part for part in path.parts if len(part.encode()) > NAME_MAX), None)
    if long is not None:
        raise BinpickError(f"{what} {shown}: a folder name of {len(long.encode())} bytes; at most {NAME_MAX} each")
    if len(str(path).encode()) > PATH_MAX:
        raise BinpickError(f"{what} {shown}: {len(str(path).encode())} bytes long; at most {PATH_MAX}")
    if path.exists() and not path.is_dir():
        raise BinpickError(f"{what} {shown} is a file, not a directory; give a directory to write into")
    if path.resolve() == Path(path.resolve().anchor):
        raise BinpickError(f"{what} {text} is the filesystem's root; give a directory of its own, e.g. logs/run1")
    return path


@contextlib.contextmanager
def claim(out_dir: Path, what: str = "--out"):
    """Create `out_dir`, check it is writable, and hold it for this process with a lock file naming our PID.

    A second live run into the same directory is refused; a lock left by a dead process is taken over.
    Directories this call created are removed again if nothing was written into them.
    """
    out_dir = check_out_dir(out_dir, what)
    created = [p for p in (out_dir, *out_dir.parents) if not p.exists()]
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out_dir, prefix=".write-test-"):
            pass
    except OSError as exc:
        raise BinpickError(f"cannot write to {what} {shorten(str(out_dir))}: {exc.strerror or exc}") from None
    lock = out_dir / LOCK
    fd = None
    try:
        fd = _take(lock, out_dir, what)
        yield out_dir
    finally:
        if fd is not None:
            with contextlib.suppress(OSError):
                lock.unlink()  # while still holding it: a waiting taker then sees another file and retries
            os.close(fd)
        for p in created:  # deepest first
            with contextlib.suppress(OSError):
                p.rmdir()  # only when empty


def _take(lock: Path, out_dir: Path, what: str) -> int:
    """The lock's descriptor, held with flock for as long as this run lasts.

    Taking over a stale lock (its PID dead) must have one winner among processes that try together: the
    flock decides who may look at the PID at all, and a file swapped or removed meanwhile is tried again.
    """
    for _ in range(20):
        fd = os.open(lock, os.O_CREAT | os.O_RDWR, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise BinpickError(_busy(lock, out_dir, what)) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # its holder removed it as we opened it
            os.close(fd)
            continue
        pid = _pid_in(fd)
        if pid and pid != os.getpid() and _alive(pid):  # a holder that does not flock (an older binpick)
            os.close(fd)
            raise BinpickError(_busy(lock, out_dir, what, pid))
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        return fd
    raise BinpickError(f"cannot lock {out_dir}: {lock} keeps reappearing")


def _pid_in(fd: int) -> int:
    try:
        return int(os.pread(fd, 32, 0).decode().strip() or 0)
    except (OSError, ValueError, UnicodeDecodeError):
        return 0


def _busy(lock: Path, out_dir: Path, what: str, pid: int = 0) -> str:
    if not pid:
        with contextlib.suppress(OSError, ValueError):
            pid = int(lock.read_text().strip() or 0)
    who = f" (PID {pid})" if pid else ""
    return f"another binpick process{who} is writing to {out_dir}; wait for it or choose another {what}"


def write_text(path: Path, text: str) -> None:
    """Atomically: a reader sees the old file or the new one, never half of one (a full disk leaves the old)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(text)
        tmp.replace(path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def write_json(path: Path, data) -> None:
    """Atomically, as write_text."""
    write_text(path, json.dumps(data, indent=2) + "\n")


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

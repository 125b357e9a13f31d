"""Silence what pybullet's C code prints (its build banner, importer warnings) on stdout and stderr."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys

_libc = ctypes.CDLL(None)


@contextlib.contextmanager
def quiet_stdout():
    streams = []
    for stream in (sys.stdout, sys.stderr):
        try:
            streams.append((stream, stream.fileno()))
        except (AttributeError, OSError, ValueError):  # no real file descriptor (e.g. captured): leave it
            pass
    saved = []
    null = open(os.devnull, "w")  # noqa: SIM115 (closed below, once the descriptors are back)
    try:  # entered before any redirect: a signal between two of them still restores what was redirected
        for stream, fd in streams:
            stream.flush()
            copy = os.dup(fd)
            saved.append((fd, copy))
            os.dup2(null.fileno(), fd)
        yield
    finally:
        _libc.fflush(None)  # C stdio may still hold what it printed: send it to /dev/null too
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        null.close()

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
    with open(os.devnull, "w") as null:
        for stream, fd in streams:
            stream.flush()
            saved.append((fd, os.dup(fd)))
            os.dup2(null.fileno(), fd)
        try:
            yield
        finally:
            _libc.fflush(None)  # C stdio may still hold what it printed: send it to /dev/null too
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)

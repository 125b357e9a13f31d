"""Every vertex and face of a mesh file, checked before any loader sees it.

trimesh quietly drops vertices it cannot use (`v nan 0 nan`), and Bullet simulates what is left; a corrupt file
must instead be one error that names the file and the line.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from binpick.core.errors import BinpickError


def check_mesh_file(path: Path) -> None:
    path = Path(path)
    suffix = path.suffix.lower()
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BinpickError(f"cannot read mesh {path}: {exc.strerror or exc}") from None
    if suffix == ".obj":
        _check_obj(path, data)
    elif suffix == ".stl":
        if data[:5].lower() == b"solid" and b"facet" in data[:1000]:
            _check_ascii_stl(path, data)
        else:
            _check_binary_stl(path, data)


def _text_lines(path: Path, data: bytes):
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise BinpickError(f"mesh {path}, line {line}: not text (a corrupt or binary file?)") from None
    return enumerate(text.splitlines(), 1)


def _floats(path: Path, n: int, tokens: list[str], what: str, line: str) -> list[float]:
    try:
        values = [float(t) for t in tokens]
    except ValueError:
        values = []
    if len(values) < 3:
        raise BinpickError(f"mesh {path}, line {n}: {what} needs three numbers, got '{line.strip()[:60]}'")
    if not all(math.isfinite(v) for v in values):
        raise BinpickError(f"mesh {path}, line {n}: {what} is not finite: '{line.strip()[:60]}'")
    return values


def _check_obj(path: Path, data: bytes) -> None:
    vertices, faces, last_face = 0, 0, (0, 0)
    for n, line in _text_lines(path, data):
        tokens = line.split()
        if not tokens:
            continue
        if tokens[0] == "v":
            _floats(path, n, tokens[1:4], f"vertex {vertices + 1}", line)
            vertices += 1
        elif tokens[0] == "f":
            if len(tokens) < 4:
                raise BinpickError(f"mesh {path}, line {n}: a face needs at least three vertices")
            for token in tokens[1:]:
                try:
                    index = int(token.split("/")[0])
                except ValueError:
                    raise BinpickError(f"mesh {path}, line {n}: face vertex '{token}' is not a number") from None
                if index < 0:
                    index = vertices + 1 + index  # relative to the vertices so far
                if index < 1:
                    raise BinpickError(f"mesh {path}, line {n}: face refers to vertex {token}, which does not exist")
                last_face = max(last_face, (index, n))
            faces += 1
    if last_face[0] > vertices:
        raise BinpickError(
            f"mesh {path}, line {last_face[1]}: face refers to vertex {last_face[0]}, but the file has {vertices}"
        )
    if faces < 4:
        raise BinpickError(f"mesh {path} has {faces} faces; a solid needs at least 4")


def _check_ascii_stl(path: Path, data: bytes) -> None:
    vertices = 0
    for n, line in _text_lines(path, data):
        tokens = line.split()
        if tokens[:1] == ["vertex"]:
            _floats(path, n, tokens[1:4], f"vertex {vertices + 1}", line)
            vertices += 1
    if vertices < 12:
        raise BinpickError(f"mesh {path} has {vertices // 3} triangles; a solid needs at least 4")


def _check_binary_stl(path: Path, data: bytes) -> None:
    if len(data) < 84:
        raise BinpickError(f"mesh {path} is {len(data)} bytes, too short for a binary STL")
    count = int(np.frombuffer(data, "<u4", 1, 80)[0])
    if len(data) < 84 + 50 * count:
        raise BinpickError(f"mesh {path} says it holds {count} triangles but is cut off after {(len(data) - 84) // 50}")
    if count < 4:
        raise BinpickError(f"mesh {path} has {count} triangles; a solid needs at least 4")
    records = np.frombuffer(data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count, 84)
    bad = np.flatnonzero(~np.isfinite(records["v"]).all(axis=(1, 2)))
    if bad.size:
        raise BinpickError(f"mesh {path}: triangle {bad[0] + 1} has a vertex that is not finite")

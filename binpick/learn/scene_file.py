"""A scene file's layout, owned here: what one scene of `binpick dataset` or `binpick trials` holds, how it is
written (whole or not at all), read (one line naming the file when it cannot be) and hashed (the round's
manifests). Every reader of a scene file goes through `read`."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from binpick.core.errors import BinpickError

ARRAYS = {
    "rgb": "(V, H, W, 3) uint8: each view's colour image",
    "depth": "(V, H, W) float32: each view's depth image, metres along the optical axis",
    "labels": "(N, ...) float32: GraspVDN's vector labels, one row per labelled grasp (perception/graspvdn/labels)",
    "cam_to_world": "(V, 4, 4): each view's camera pose",
    "K": "(3, 3): the camera's intrinsics",
    "masks": "(V, H, W) int32: which object each pixel sees (-1: none)",
    "context": "(M, len(CONTEXT_COLUMNS)) float32: each object's place (learn/scenes.py)",
    "trials": "(T, len(TRIAL_COLUMNS)) float32: one row per grasp trial (perception/trial_rows.py)",
    "visible": "(P, 4) float32: the parts seen in each view (learn/trials.py VISIBLE_COLUMNS)",
    "objects": "int32: the parts dropped",
}
HASHED = ("rgb", "depth", "labels", "cam_to_world", "trials", "visible")  # what a scene's hash covers


def save(data: dict, path: Path) -> None:
    """Written whole or not at all: a stopped run leaves a .tmp_ file, which the next run deletes."""
    unknown = sorted(set(data) - set(ARRAYS))
    if unknown:
        raise ValueError(f"a scene file holds no {unknown}: add them to learn/scene_file.py ARRAYS first")
    tmp = path.parent / f".tmp_{path.stem}_{os.getpid()}.npz"
    np.savez_compressed(tmp, **data)
    tmp.replace(path)


def read(path: Path, keys: tuple[str, ...], optional: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """The arrays named in `keys`, and those of `optional` that the file holds (older files lack some); one line
    naming the file and what to do where it cannot be read or lacks one of `keys`."""
    fix = "delete it and rerun to regenerate it"
    try:
        with np.load(path, allow_pickle=False) as d:
            missing = [k for k in keys if k not in d.files]
            if not missing:
                return {k: d[k] for k in (*keys, *optional) if k in d.files}
    except Exception as exc:  # noqa: BLE001  (BadZipFile, a truncated member: all the same to a user)
        raise BinpickError(f"cannot read {path} ({type(exc).__name__}); {fix}") from None
    raise BinpickError(f"{path} holds no {', '.join(missing)}: not a scene file of this layout; {fix}")


def array_hash(data: dict[str, np.ndarray], keys=HASHED) -> str:
    """sha256 over the arrays named in `keys` that `data` has (a scene's HASHED ones unless told), in that order,
    with their names, dtypes and shapes: the same arrays, bit for bit."""
    h = hashlib.sha256()
    for key in keys:
        if key in data:
            a = np.ascontiguousarray(data[key])
            h.update(f"{key}:{a.dtype.str}:{a.shape}".encode())
            h.update(a.tobytes())
    return h.hexdigest()


def file_hash(path: Path) -> str:
    return array_hash(read(path, (), optional=HASHED))

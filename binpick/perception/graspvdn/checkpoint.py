"""Reading GraspVDN checkpoints safely: tensors and plain data only, never code.

A .pt file is a pickle, and a pickle can call any function while it loads. Checkpoints are shared
between users, so every load goes through `read`, which lets torch rebuild only tensors and plain
containers (weights_only=True) and checks the shape of what came back.
"""

from __future__ import annotations

import pickle
import warnings
from pathlib import Path

import torch

from binpick.core.errors import BinpickError


def load_tensors(path: Path):
    """torch.load of tensors and plain data only (a pickle naming anything else could run code). torch warns about
    a file it then refuses; the caller's one-line error says it all, so the warnings stay quiet."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return torch.load(path, map_location="cpu", weights_only=True)


def read(path: str | Path) -> dict:
    """The checkpoint's dict, with a model_config mapping and a state_dict of named tensors."""
    path = Path(path)
    if not path.is_file():
        raise BinpickError(f"checkpoint {path} does not exist")
    try:
        ck = load_tensors(path)
    except pickle.UnpicklingError as exc:
        if "GLOBAL" not in str(exc):  # torn or foreign bytes, not a pickle that names a callable
            raise BinpickError(f"checkpoint {path} is not a readable torch file (UnpicklingError)") from None
        raise BinpickError(
            f"checkpoint {path} holds objects other than tensors and plain data; refusing to load it, "
            "since such a file can run code"
        ) from None
    except Exception as exc:  # torch raises many types for a torn or foreign file
        raise BinpickError(f"checkpoint {path} is not a readable torch file ({type(exc).__name__})") from None
    if not isinstance(ck, dict) or not isinstance(ck.get("model_config"), dict):
        raise BinpickError(f"checkpoint {path} is not a GraspVDN checkpoint (no model_config mapping)")
    state = ck.get("state_dict")
    if not isinstance(state, dict) or not state:
        raise BinpickError(f"checkpoint {path} is not a GraspVDN checkpoint (its state_dict is not a mapping)")
    for name, value in state.items():
        if not isinstance(name, str) or not isinstance(value, torch.Tensor):
            raise BinpickError(f"checkpoint {path}: state_dict entry {name!r} is not a tensor")
    return ck


def modality_of(path: str | Path) -> str:
    """The input a checkpoint's network takes."""
    modality = read(path)["model_config"].get("modality", "rgbd")
    if not isinstance(modality, str):
        raise BinpickError(f"checkpoint {path} has an invalid model config: modality {modality!r}")
    return modality


def section(ck: dict, key: str, path: Path, kind: type = dict):
    """One more part of a checkpoint (an optimizer state, say), with an error that names it."""
    value = ck.get(key)
    if not isinstance(value, kind):
        raise BinpickError(f"checkpoint {path} has no valid '{key}'; it cannot be resumed from")
    return value

"""`binpick serve`: any built-in or plugin proposer behind a policy server (see binpick.remote)."""

from __future__ import annotations

import numpy as np

from binpick.core.geometry import Frame, Intrinsics
from binpick.perception.factory import make_proposer, slot_of
from binpick.perception.grasp import PerceptionRequest
from binpick.remote.server import serve
from binpick.spec.hand import HandGeometry
from binpick.spec.tote import ToteShape


def decode(fields: dict) -> PerceptionRequest:
    """The wire's fields as the PerceptionRequest the proposer would get in-process, byte for byte."""
    frame = Frame(
        np.array(fields["rgb"]),
        np.array(fields["depth_m"]),
        Intrinsics(**fields["intrinsics"]),
        np.array(fields["cam_to_world"]),
        fields["time_s"],
    )
    hand = _record(HandGeometry, fields["hand"])
    tote = None if fields.get("tote") is None else _record(ToteShape, fields["tote"])
    return PerceptionRequest(
        frame,
        np.array(fields["roi_min"]),
        np.array(fields["roi_max"]),
        fields["max_width_m"],
        fields["max_grasps"],
        hand,
        tote,
    )


def _record(cls, fields: dict):
    """A dataclass from the wire's fields (plain), lists as tuples."""
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()})


def serve_proposer(
    name: str, port: int, host: str = "127.0.0.1", options: dict | None = None, ready=None, max_requests=None
) -> None:
    proposer = make_proposer(name, **(options or {}))
    serve(proposer, port, host, name, slot_of(name), decode, ready, max_requests)

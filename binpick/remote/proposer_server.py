"""`binpick serve`: any built-in or plugin proposer behind a policy server (see binpick.remote)."""

from __future__ import annotations

from binpick.core.geometry import Frame, Intrinsics
from binpick.core.wire import decode_request
from binpick.description.hand import HandGeometry
from binpick.description.tote import ToteShape
from binpick.perception.factory import make_proposer, slot_of
from binpick.perception.grasp import PerceptionRequest
from binpick.remote.server import serve


def decode(fields: dict) -> PerceptionRequest:
    """The wire's fields as the PerceptionRequest the proposer would get in-process, byte for byte."""
    return decode_request(fields, (Frame, Intrinsics, HandGeometry, ToteShape, PerceptionRequest))


def serve_proposer(
    name: str, port: int, host: str = "127.0.0.1", options: dict | None = None, ready=None, max_requests=None
) -> None:
    proposer = make_proposer(name, **(options or {}))
    serve(proposer, port, host, name, slot_of(name), decode, ready, max_requests)

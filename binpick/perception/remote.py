"""A proposer whose grasps come from a policy server (`binpick serve`, or `binpick.remote.serve`): its config, the
REQ socket to the server, and the proposer that uses it. The round trip is the proposer's compute."""

from __future__ import annotations

import re
import time
from typing import ClassVar, Literal

import zmq
from pydantic import Field, field_validator

from binpick.core.errors import BinpickError
from binpick.core.wire import DEFAULT_SLOT_S, PROTOCOL, RemoteError, decode_grasps, encode_request, pack, unpack
from binpick.perception.grasp import Grasp
from binpick.perception.proposers import UNKNOWN_COST_S, ProposerConfig, register_proposer


@register_proposer("remote", factory="binpick.perception.remote:make_remote", slot_known=False)
class RemoteConfig(ProposerConfig):
    """A policy served by another process or machine (`binpick serve`, or `binpick.remote.serve`). The round
    trip is measured and charged to perception; the slot is the server's own unless `compute_s` is set."""

    charges_overrun: ClassVar[bool] = True

    proposer: Literal["remote"] = "remote"
    url: str = Field(description="Where the policy server listens: tcp://HOST:PORT.")
    timeout_s: float = Field(30.0, gt=0, le=3600, description="How long to wait for one answer before giving up.")
    compute_s: float | None = Field(None, ge=0, le=60.0, description="Compute slot per call; unset: the server's.")

    @field_validator("url")
    @classmethod
    def _tcp(cls, url: str) -> str:
        if not re.fullmatch(r"tcp://[^:/\s]+:\d{1,5}", url):
            raise ValueError(f"expected tcp://HOST:PORT, e.g. tcp://127.0.0.1:5555, got '{url[:80]}'")
        if not 1 <= int(url.rsplit(":", 1)[1]) <= 65535:
            raise ValueError(f"a TCP port is 1 to 65535, got {url.rsplit(':', 1)[1]}")
        return url

    def slot_s(self, proposer=None) -> float:
        if self.compute_s is not None:
            return self.compute_s
        return float(getattr(proposer, "slot_s", UNKNOWN_COST_S))  # the server's, from its hello


MAX_SLOT_S = 60.0  # as perception.compute_s: the longest compute slot a cell charges per call


class Client:
    """One REQ socket to a policy server; every failure is a RemoteError with one line saying what happened."""

    def __init__(self, url: str, timeout_s: float = 30.0):
        self.url = url
        self.timeout_s = timeout_s
        self._context = zmq.Context.instance()
        self._sock = None
        self.hello = self._request({"op": "hello"}, "hello")
        slot = self.hello.get("slot_s", DEFAULT_SLOT_S)
        # A slot the clock cannot step through (inf, nan, negative, or hours a call) is not a compute slot.
        if isinstance(slot, bool) or not isinstance(slot, (int, float)) or not 0.0 <= slot <= MAX_SLOT_S:
            raise RemoteError(
                f"policy server at {url} sent a malformed hello (slot_s {slot!r}; expected 0 to {MAX_SLOT_S:g} s)"
            )
        self.slot_s = float(slot)

    def _connect(self):
        sock = self._context.socket(zmq.REQ)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.RCVTIMEO, int(self.timeout_s * 1000))
        sock.setsockopt(zmq.SNDTIMEO, int(self.timeout_s * 1000))
        sock.connect(self.url)
        return sock

    def _request(self, message: dict, what: str) -> dict:
        if self._sock is None:
            self._sock = self._connect()
        try:
            self._sock.send(pack({"v": PROTOCOL, **message}))
            data = self._sock.recv()
        except zmq.Again:
            self.close()  # a REQ socket that missed its reply cannot be used again
            raise RemoteError(
                f"policy server at {self.url} did not answer the {what} within {self.timeout_s:g} s "
                "(is it running? start it with binpick serve, or raise perception.timeout_s)"
            ) from None
        try:
            reply = unpack(data)
        except Exception as exc:  # noqa: BLE001
            why = exc or type(exc).__name__
            raise RemoteError(f"policy server at {self.url} sent an unreadable reply: {why}") from None
        if reply.get("v") != PROTOCOL:
            raise RemoteError(
                f"policy server at {self.url} speaks protocol {reply.get('v')}, this client {PROTOCOL}; "
                "install the same binpick version on both sides"
            )
        if not reply.get("ok"):
            said = reply.get("error")
            why = str(said) if said else f"it answered not ok, without saying why (reply {reply!r:.80})"
            raise RemoteError(f"policy server at {self.url}: {why}")
        return reply

    def propose(self, fields: dict) -> list[dict]:
        reply = self._request({"op": "propose", "request": fields}, "grasp request")
        if "grasps" not in reply:
            raise RemoteError(f"policy server at {self.url} replied without grasps")
        try:
            return decode_grasps(reply["grasps"])
        except RemoteError as exc:
            raise RemoteError(f"policy server at {self.url}: {exc}") from None

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class RemoteProposer:
    """The simulator's side: a proposer whose grasps come from a server; the round trip is its compute."""

    def __init__(self, url: str, timeout_s: float = 30.0):
        try:
            self.client = Client(url, timeout_s)
        except RemoteError as exc:
            raise BinpickError(str(exc)) from None
        self.name = str(self.client.hello.get("name", "remote"))
        self.slot_s = self.client.slot_s

    def __call__(self, request):
        t0 = time.perf_counter()
        try:
            grasps = self.client.propose(encode_request(request))
        except RemoteError as exc:
            raise BinpickError(f"{exc} (after {time.perf_counter() - t0:.1f} s)") from None
        return [Grasp(g["position"], g["rotation"], g["width_m"], g["score"], g["pixel"]) for g in grasps]


def make_remote(url: str, timeout_s: float = 30.0, **_) -> RemoteProposer:
    return RemoteProposer(url, timeout_s)

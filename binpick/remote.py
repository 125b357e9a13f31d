"""A grasp policy in another process or on another machine, over ZeroMQ with msgpack and raw array buffers.

Wrap your own model without the simulator stack (this module imports only numpy, pyzmq and msgpack):

    from binpick.remote import serve

    def policy(request):  # request.frame.rgb, .frame.depth_m, .frame.intrinsics, .frame.cam_to_world, .roi_min ...
        return [dict(position=[x, y, z], rotation=R, width_m=0.05, score=0.9)]  # world frame, as binpick.Grasp

    serve(policy, port=5555)

then `binpick run --policy-url tcp://HOST:5555`. `binpick serve --proposer NAME --port P` does the same for any
built-in or plugin proposer. One request, one reply (REQ/REP); each message is a msgpack map with the protocol
version. The client says hello first and learns the server's name and compute slot.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import msgpack
import numpy as np
import zmq

PROTOCOL = 1
DEFAULT_SLOT_S = 0.5  # a served policy's compute slot when its server does not say


class RemoteError(Exception):
    """The policy server or its answer is not usable; one line that says what to fix."""


# ---- wire format -------------------------------------------------------------------------------------------
def _pack_array(a) -> dict:
    a = np.ascontiguousarray(a)
    return {"__nd__": True, "dtype": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}


def _default(obj):
    if isinstance(obj, np.ndarray):
        return _pack_array(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot send {type(obj).__name__}")


def _hook(d: dict):
    if d.get("__nd__"):
        return np.frombuffer(d["data"], dtype=np.dtype(d["dtype"])).reshape(d["shape"])
    return d


def pack(message: dict) -> bytes:
    return msgpack.packb(message, default=_default, use_bin_type=True)


def unpack(data: bytes) -> dict:
    """A message; RemoteError, saying what is wrong with the bytes, for anything else."""
    if not data:
        raise RemoteError("an empty message (0 bytes)")
    try:
        message = msgpack.unpackb(data, object_hook=_hook, raw=False)
    except Exception as exc:  # noqa: BLE001  (msgpack and numpy raise many types, some with no text)
        text = str(exc).splitlines()
        why = f"{type(exc).__name__}: {text[0]}" if text and text[0] else type(exc).__name__
        raise RemoteError(f"{len(data)} bytes that are not a binpick message ({why}; starts {data[:16]!r})") from None
    if not isinstance(message, dict):
        raise RemoteError(f"a msgpack {type(message).__name__}, not a map")
    return message


def encode_request(request) -> dict:
    """A PerceptionRequest as plain fields, arrays raw."""
    f = request.frame
    i = f.intrinsics
    hand = request.hand
    return {
        "rgb": f.rgb,
        "depth_m": f.depth_m,
        "intrinsics": {"width": i.width, "height": i.height, "fx": i.fx, "fy": i.fy, "cx": i.cx, "cy": i.cy},
        "cam_to_world": f.cam_to_world,
        "time_s": float(f.time_s),
        "roi_min": np.asarray(request.roi_min, dtype=float),
        "roi_max": np.asarray(request.roi_max, dtype=float),
        "max_width_m": float(request.max_width_m),
        "max_grasps": int(request.max_grasps),
        "hand": plain(hand),
        "tote": None if request.tote is None else plain(request.tote),
    }


def plain(record) -> dict:
    """A dataclass's fields for the wire, tuples as lists."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(record).items()}


def decode_request(fields: dict) -> SimpleNamespace:
    """The request as the same attribute names a PerceptionRequest has (frame.rgb, roi_min, hand, ...)."""
    frame = SimpleNamespace(
        rgb=fields["rgb"],
        depth_m=fields["depth_m"],
        intrinsics=SimpleNamespace(**fields["intrinsics"]),
        cam_to_world=fields["cam_to_world"],
        time_s=fields["time_s"],
    )
    rest = {k: v for k, v in fields.items() if k not in ("rgb", "depth_m", "intrinsics", "cam_to_world", "time_s")}
    rest["hand"] = SimpleNamespace(**rest["hand"])
    if rest.get("tote") is not None:
        rest["tote"] = SimpleNamespace(**rest["tote"])
    return SimpleNamespace(frame=frame, rgb=frame.rgb, depth_m=frame.depth_m, **rest)


def _field(g, name: str, default=None):
    value = g.get(name, default) if isinstance(g, dict) else getattr(g, name, default)
    if value is None:
        raise RemoteError(f"a grasp ({type(g).__name__}) has no '{name}'")
    return value


def encode_grasps(grasps) -> list[dict]:
    """Grasps (binpick.Grasp, or maps with position, rotation, width_m, score and optional pixel) to the wire."""
    grasps = getattr(grasps, "grasps", grasps)  # a Proposal's grasps; its display maps stay home
    out = []
    for k, g in enumerate(grasps):
        try:
            out.append(
                {
                    "position": np.asarray(_field(g, "position"), dtype=float).reshape(3).tolist(),
                    "rotation": np.asarray(_field(g, "rotation"), dtype=float).reshape(3, 3).tolist(),
                    "width_m": float(_field(g, "width_m")),
                    "score": float(_field(g, "score")),
                    "pixel": [float(x) for x in _field(g, "pixel", (0.0, 0.0))][:2],
                }
            )
        except (TypeError, ValueError) as exc:
            raise RemoteError(f"grasp {k} is malformed ({exc})") from None
    return out


def decode_grasps(items) -> list[dict]:
    """Checked grasp fields from a reply; raises RemoteError on anything malformed."""
    if not isinstance(items, list):
        raise RemoteError("'grasps' is not a list")
    out = []
    for k, g in enumerate(items):
        try:
            position = np.asarray(g["position"], dtype=float).reshape(3)
            rotation = np.asarray(g["rotation"], dtype=float).reshape(3, 3)
            width, score = float(g["width_m"]), float(g["score"])
            pixel = tuple(float(x) for x in g.get("pixel", (0.0, 0.0)))[:2]
        except (KeyError, TypeError, ValueError) as exc:
            raise RemoteError(f"grasp {k} is malformed ({type(exc).__name__}: {exc})") from None
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(rotation)) and np.isfinite([width, score]).all()):
            raise RemoteError(f"grasp {k} has a value that is not finite")
        if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-3) or np.linalg.det(rotation) < 0:
            raise RemoteError(f"grasp {k}: rotation is not a rotation matrix (orthonormal, determinant +1)")
        out.append({"position": position, "rotation": rotation, "width_m": width, "score": score, "pixel": pixel})
    return out


# ---- the server ------------------------------------------------------------------------------------------------
def serve(
    policy,
    port: int,
    host: str = "127.0.0.1",
    name: str = "remote",
    slot_s: float = DEFAULT_SLOT_S,
    decode=decode_request,
    ready=None,
    max_requests: int | None = None,
) -> None:
    """Answer grasp requests with `policy(request)` until interrupted (or after `max_requests`).

    `name` and `slot_s` (the compute slot the cell charges per call) go to each client in its hello.
    An exception in the policy goes back to the client as an error, and the server keeps serving.
    """
    context = zmq.Context.instance()
    sock = context.socket(zmq.REP)
    sock.setsockopt(zmq.LINGER, 0)
    try:
        sock.bind(f"tcp://{host}:{port}")
    except zmq.ZMQError as exc:
        sock.close()
        raise RemoteError(f"cannot listen on tcp://{host}:{port}: {exc}") from None
    if ready is not None:
        ready(f"tcp://{host}:{port}")
    served = 0
    try:
        while max_requests is None or served < max_requests:
            reply = _answer(sock.recv(), policy, name, slot_s, decode)
            sock.send(pack(reply))
            served += 1
    finally:
        sock.close()


def _answer(data: bytes, policy, name: str, slot_s: float, decode) -> dict:
    try:
        message = unpack(data)
    except Exception as exc:  # noqa: BLE001  (a bad message from one client must not stop the server)
        return {"v": PROTOCOL, "ok": False, "error": f"unreadable request ({exc or type(exc).__name__})"}
    if message.get("v") != PROTOCOL:
        return {
            "v": PROTOCOL,
            "ok": False,
            "error": f"protocol {message.get('v')} asked, this server speaks {PROTOCOL}",
        }
    if message.get("op") == "hello":
        return {"v": PROTOCOL, "ok": True, "name": name, "slot_s": slot_s}
    if message.get("op") != "propose":
        return {"v": PROTOCOL, "ok": False, "error": f"unknown op {message.get('op')!r}"}
    try:
        grasps = encode_grasps(policy(decode(message["request"])))
    except Exception as exc:  # noqa: BLE001  (the policy's failure is the client's to report)
        text = str(exc).splitlines()
        said = f": {text[0]}" if text and text[0] else " (with no message)"
        return {"v": PROTOCOL, "ok": False, "error": f"the policy raised {type(exc).__name__}{said}"}
    return {"v": PROTOCOL, "ok": True, "grasps": grasps}


# ---- the client ------------------------------------------------------------------------------------------------
class Client:
    """One REQ socket to a policy server; every failure is a RemoteError with one line saying what happened."""

    def __init__(self, url: str, timeout_s: float = 30.0):
        self.url = url
        self.timeout_s = timeout_s
        self._context = zmq.Context.instance()
        self._sock = None
        self.hello = self._request({"op": "hello"}, "hello")
        if not isinstance(self.hello.get("slot_s", DEFAULT_SLOT_S), (int, float)):
            raise RemoteError(f"policy server at {url} sent a malformed hello")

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
        from binpick.errors import BinpickError

        try:
            self.client = Client(url, timeout_s)
        except RemoteError as exc:
            raise BinpickError(str(exc)) from None
        self.name = str(self.client.hello.get("name", "remote"))
        self.slot_s = float(self.client.hello.get("slot_s", DEFAULT_SLOT_S))

    def __call__(self, request):
        from binpick.errors import BinpickError
        from binpick.perception.grasp import Grasp

        t0 = time.perf_counter()
        try:
            grasps = self.client.propose(encode_request(request))
        except RemoteError as exc:
            raise BinpickError(f"{exc} (after {time.perf_counter() - t0:.1f} s)") from None
        return [Grasp(g["position"], g["rotation"], g["width_m"], g["score"], g["pixel"]) for g in grasps]

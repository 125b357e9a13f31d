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

import zmq

from binpick.core.wire import DEFAULT_SLOT_S, PROTOCOL, RemoteError, decode_request, encode_grasps, pack, unpack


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
            frames = sock.recv_multipart()  # every frame, or the REP socket cannot answer at all
            if len(frames) == 1:
                reply = _answer(frames[0], policy, name, slot_s, decode)
            else:
                reply = {"v": PROTOCOL, "ok": False, "error": f"a request is one frame; this one had {len(frames)}"}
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
        request = decode(message["request"])
    except Exception as exc:  # noqa: BLE001  (a malformed request: the client's fault, not the policy's)
        return {"v": PROTOCOL, "ok": False, "error": f"malformed request ({type(exc).__name__}: {str(exc)[:80]})"}
    try:
        grasps = encode_grasps(policy(request))
    except Exception as exc:  # noqa: BLE001  (the policy's failure is the client's to report)
        text = str(exc).splitlines()
        said = f": {text[0]}" if text and text[0] else " (with no message)"
        return {"v": PROTOCOL, "ok": False, "error": f"the policy raised {type(exc).__name__}{said}"}
    return {"v": PROTOCOL, "ok": True, "grasps": grasps}

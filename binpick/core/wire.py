"""How grasp requests and grasps travel between processes: msgpack maps with raw array buffers.

It imports only numpy and msgpack, so that a policy server needs nothing of the simulator stack.
"""

from __future__ import annotations

from types import SimpleNamespace

import msgpack
import numpy as np

PROTOCOL = 1
DEFAULT_SLOT_S = 0.5  # a served policy's compute slot when its server does not say


class RemoteError(Exception):
    """The policy server or its answer is not usable; one line that says what to fix."""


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


def decode_request(fields: dict, records: tuple | None = None):
    """The request from the wire. With `records` (Frame, Intrinsics, HandGeometry, ToteShape, PerceptionRequest),
    binpick's own: the PerceptionRequest the proposer would get in-process, byte for byte. Without, the same
    attribute names (frame.rgb, roi_min, hand, ...) on namespaces, for a server without binpick's stack."""
    if records is None:
        frame_t = intrinsics_t = hand_t = tote_t = SimpleNamespace
    else:
        frame_t, intrinsics_t, hand_t, tote_t, request_t = records
    frame = frame_t(
        rgb=np.array(fields["rgb"]),
        depth_m=np.array(fields["depth_m"]),
        intrinsics=intrinsics_t(**fields["intrinsics"]),
        cam_to_world=np.array(fields["cam_to_world"]),
        time_s=fields["time_s"],
    )
    hand = _record(hand_t, fields["hand"])
    tote = None if fields.get("tote") is None else _record(tote_t, fields["tote"])
    rest = dict(roi_min=np.array(fields["roi_min"]), roi_max=np.array(fields["roi_max"]),
                max_width_m=fields["max_width_m"], max_grasps=fields["max_grasps"], hand=hand, tote=tote)  # fmt: skip
    if records is None:
        return SimpleNamespace(frame=frame, rgb=frame.rgb, depth_m=frame.depth_m, **rest)
    return request_t(frame=frame, **rest)


def _record(cls, fields: dict):
    """A record from the wire's fields (plain), lists as tuples."""
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()})


def grasp_field(g, name: str, default=None):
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
                    "position": np.asarray(grasp_field(g, "position"), dtype=float).reshape(3).tolist(),
                    "rotation": np.asarray(grasp_field(g, "rotation"), dtype=float).reshape(3, 3).tolist(),
                    "width_m": float(grasp_field(g, "width_m")),
                    "score": float(grasp_field(g, "score")),
                    "pixel": [float(x) for x in grasp_field(g, "pixel", (0.0, 0.0))][:2],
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
            fields = (g["position"], g["rotation"], g["width_m"], g["score"], g.get("pixel", (0.0, 0.0)))
        except (KeyError, TypeError, AttributeError) as exc:
            raise RemoteError(f"grasp {k} is malformed ({type(exc).__name__}: {exc})") from None
        out.append(checked_grasp(k, *fields))
    return out


def checked_grasp(k: int, position, rotation, width_m, score, pixel=(0.0, 0.0)) -> dict:
    """One grasp's fields as arrays and floats, or a RemoteError that says which is wrong: a 3-vector, a rotation
    (orthonormal, determinant +1), finite values. Every proposer's grasps pass here, a plugin's Grasps too."""
    try:
        position = np.asarray(position, dtype=float).reshape(3)
        rotation = np.asarray(rotation, dtype=float).reshape(3, 3)
        width, score = float(width_m), float(score)
        pixel = tuple(float(x) for x in pixel)[:2]
    except (KeyError, TypeError, ValueError) as exc:
        raise RemoteError(f"grasp {k} is malformed ({type(exc).__name__}: {exc})") from None
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(rotation)) and np.isfinite([width, score]).all()):
        raise RemoteError(f"grasp {k} has a value that is not finite")
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-3) or np.linalg.det(rotation) < 0:
        raise RemoteError(f"grasp {k}: rotation is not a rotation matrix (orthonormal, determinant +1)")
    return {"position": position, "rotation": rotation, "width_m": width, "score": score, "pixel": pixel}

"""A policy served from another process: the same picks as in-process, and clear errors when it fails."""

import json
import subprocess
import sys
import threading

import msgpack
import pytest
from _helpers import fake_server as _fake_server
from _helpers import free_port as _free_port

from binpick.config import load_config
from binpick.core import wire
from binpick.core.errors import BinpickError
from binpick.experiments.runner import run_episode
from binpick.perception import remote as client


def _serve_in_thread(**kwargs) -> tuple[str, threading.Thread]:
    from binpick.remote.proposer_server import serve_proposer

    port = _free_port()
    ready = threading.Event()
    thread = threading.Thread(
        target=serve_proposer, args=("analytic", port), kwargs={"ready": lambda url: ready.set(), **kwargs}, daemon=True
    )
    thread.start()
    assert ready.wait(30)
    return f"tcp://127.0.0.1:{port}", thread


def _picks(report: dict) -> list:
    return [(p["object"], p["outcome"], p["reason"], p.get("grasp")) for p in report["picks"]]


def test_a_served_proposer_gives_the_same_picks_as_in_process(tmp_path):
    url, _ = _serve_in_thread()
    base = ["scene.objects=3", "seed=2"]
    served = run_episode(load_config(overrides=[*base, "perception.proposer=remote", f"perception.url={url}"]),
                         tmp_path / "remote", record=False)  # fmt: skip
    local_cfg = load_config(overrides=[*base, "perception.proposer=analytic"])
    local = run_episode(local_cfg, tmp_path / "local", record=False)
    assert served["proposer"] == f"analytic@{url}"
    assert served["attempts"] >= 1
    assert _picks(served) == _picks(local)
    # The same MPPH, unless the round trips ran past the slot (a loaded machine): a served policy's overrun is
    # charged, so its cell time is then longer with the very same picks.
    assert served["mpph"] == local["mpph"] or served["sim_time_s"] > local["sim_time_s"]
    assert served["perception_measured_s"] > 0  # the round trip was measured and charged to perception


def test_no_server_is_one_line_naming_the_url():
    port = _free_port()
    with pytest.raises(BinpickError, match=rf"tcp://127.0.0.1:{port} did not answer the hello within 0.5 s"):
        client.RemoteProposer(f"tcp://127.0.0.1:{port}", timeout_s=0.5)


def test_a_version_mismatch_says_to_install_the_same_version():
    url = _fake_server(msgpack.packb({"v": 99, "ok": True, "name": "x", "slot_s": 0.1}))
    with pytest.raises(BinpickError, match="speaks protocol 99.*same binpick version"):
        client.RemoteProposer(url, timeout_s=5)


def test_a_malformed_reply_is_one_line():
    url = _fake_server(b"\xc1 not msgpack")
    with pytest.raises(BinpickError, match="unreadable reply"):
        client.RemoteProposer(url, timeout_s=5)


def test_malformed_grasps_from_a_server_are_refused():
    hello = msgpack.packb({"v": wire.PROTOCOL, "ok": True, "name": "x", "slot_s": 0.1})
    url = _fake_server(hello, replies=1)
    c = client.Client(url, timeout_s=5)
    c._sock.close(linger=0)
    c._sock = None
    bad = msgpack.packb({"v": wire.PROTOCOL, "ok": True, "grasps": [{"position": [0, 0]}]})
    c.url = _fake_server(bad)
    with pytest.raises(wire.RemoteError, match="grasp 0 is malformed"):
        c.propose({})


def test_a_server_that_dies_mid_episode_ends_it_with_the_picks_so_far(tmp_path, capsys):
    from binpick.cli import main

    url, thread = _serve_in_thread(max_requests=4)  # the hello and three grasp requests, then it is gone
    out = tmp_path / "run"
    code = main(["run", "--policy-url", url, "--objects", "3", "--seed", "2", "--no-record", "--quiet",
                 "--out", str(out), "--set", "perception.timeout_s=1"])  # fmt: skip
    err = capsys.readouterr().err
    lines = [line for line in err.strip().splitlines() if line]
    assert code == 2
    assert len(lines) == 1 and "did not answer the grasp request within 1 s" in lines[0], err
    assert f"the picks so far are in {out / 'report.json'}" in lines[0]
    report = json.loads((out / "report.json").read_text())
    assert report["stop_reason"] == "error" and "did not answer" in report["error"]
    assert len(report["picks"]) >= 1


def test_the_client_module_needs_neither_the_simulator_nor_scipy():
    code = (
        "import sys, binpick.remote.server; "
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'scipy', 'pybullet', 'torch', 'pydantic', 'cv2'}))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_a_request_of_several_frames_gets_an_error_reply_and_the_server_serves_on():
    import zmq

    url, thread = _serve_in_thread(max_requests=2)
    sock = zmq.Context.instance().socket(zmq.REQ)
    sock.setsockopt(zmq.RCVTIMEO, 10_000)
    sock.setsockopt(zmq.LINGER, 0)
    sock.connect(url)
    hello = wire.pack({"v": wire.PROTOCOL, "op": "hello"})
    sock.send_multipart([hello, b"extra"])
    reply = wire.unpack(sock.recv())
    assert reply["ok"] is False and "one frame; this one had 2" in reply["error"]
    sock.send(hello)
    assert wire.unpack(sock.recv())["ok"] is True
    sock.close()
    thread.join(10)
    assert not thread.is_alive()

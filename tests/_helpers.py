"""What several test files share: the CLI in a subprocess, its one-line errors, fake policy servers, the
benchmark scripts as modules, a fake world to step, and a cell's first plan."""

import importlib.util
import socket
import subprocess
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def cli(*args, timeout=180, **kw):
    return subprocess.run(
        [sys.executable, "-m", "binpick.cli", *args], capture_output=True, text=True, timeout=timeout, **kw
    )


def one_line(result) -> str:
    """The one line a user error prints, and no traceback."""
    assert "Traceback" not in result.stderr, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    return lines[0]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fake_server(reply: bytes, replies: int = 1) -> str:
    """A REP socket that answers every request with the same bytes."""
    import zmq

    port = free_port()
    sock = zmq.Context.instance().socket(zmq.REP)
    sock.bind(f"tcp://127.0.0.1:{port}")

    def loop():
        for _ in range(replies):
            sock.recv()
            sock.send(reply)
        sock.close(linger=0)

    threading.Thread(target=loop, daemon=True).start()
    return f"tcp://127.0.0.1:{port}"


def benchmark(name: str):
    """benchmarks.<name> (the repository root is on the test path: pyproject's pythonpath)."""
    return importlib.import_module(f"benchmarks.{name}")


class FakeWorld:
    """A world that only counts its steps."""

    def __init__(self, dt: float = 0.01):
        self.dt, self.steps = dt, 0

    @property
    def sim_time_s(self):
        return self.steps * self.dt

    def step(self):
        self.steps += 1


def first_plan(cell, cfg, tries: int = 8):
    """The plan the cell would make from its first top view: look, propose, check, plan the first reachable."""
    from binpick.perception import pipeline

    frame = cell.look()
    request = cell.sense.request(frame, cfg.perception.max_grasps)
    grasps = pipeline.propose(request, cell.sense.proposer, cfg.perception, cfg.checks).grasps
    return cell.planner.plan(cell.planner.candidates(grasps)[:tries])

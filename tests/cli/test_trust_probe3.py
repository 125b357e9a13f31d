"""The third reliability probe (issue 36): each case as the probe ran it, and what a user gets now."""

import math

import msgpack
import pytest
from _helpers import cli, fake_server, one_line

from binpick.core.errors import BinpickError
from binpick.core.wire import PROTOCOL


def test_a_seed_range_without_bound_is_refused_before_anything_is_built(tmp_path):
    run = cli("sweep", "--seeds", "0:1000000000", "--objects", "2", "--workers", "1", "--no-record",
              "--out", str(tmp_path / "x"), timeout=60)  # fmt: skip
    assert run.returncode == 2 and "names 1,000,000,000 seeds; at most 100,000" in one_line(run)
    assert not (tmp_path / "x" / "episodes.jsonl").exists()


@pytest.mark.parametrize("slot", [1e300, math.nan, -100.0, "0.1", True])
def test_a_policy_servers_hello_with_an_impossible_slot_is_refused(slot):
    from binpick.perception.remote import RemoteProposer

    hello = msgpack.packb({"v": PROTOCOL, "ok": True, "name": "x", "slot_s": slot})
    with pytest.raises(BinpickError, match="malformed hello"):
        RemoteProposer(fake_server(hello), timeout_s=5)


def test_a_port_outside_1_to_65535_is_refused_on_both_sides(tmp_path):
    serve = cli("serve", "--proposer", "analytic", "--port", "99999", timeout=60)
    assert serve.returncode == 2 and "a TCP port is 1 to 65535, got 99999" in one_line(serve)
    run = cli("run", "--policy-url", "tcp://127.0.0.1:99999", "--objects", "2", "--no-record",
              "--out", str(tmp_path / "o"), timeout=60)  # fmt: skip
    assert run.returncode == 2 and "a TCP port is 1 to 65535" in one_line(run)

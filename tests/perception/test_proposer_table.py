"""One table feeds every place that names a proposer: the config's choice, the fallbacks, the factory, and the slot
that `binpick serve` sends. Parametrised over the table, so a new proposer is checked the day it registers."""

import pytest

from binpick.config import load_config
from binpick.perception import PROPOSERS
from binpick.perception.factory import make_proposer, slot_of
from binpick.perception.proposers import UNKNOWN_COST_S, tags

NEEDS = {"remote": ["perception.url=tcp://127.0.0.1:1"]}  # a relay needs its server's address


@pytest.mark.parametrize("name", sorted(PROPOSERS))
def test_the_config_chooses_each_registered_proposer(name):
    cfg = load_config(overrides=[f"perception.proposer={name}", *NEEDS.get(name, [])])
    assert type(cfg.perception) is PROPOSERS[name].config
    assert cfg.perception.proposer == name


@pytest.mark.parametrize("name", sorted(set(PROPOSERS) - {"remote"}))
def test_each_registered_proposer_builds_and_serves_its_own_slot(name):
    assert callable(make_proposer(name))
    assert slot_of(name) == PROPOSERS[name].config().slot_s()  # the measured median where latency.json has one
    others = [n for n in PROPOSERS if n not in (name, "remote")]
    cfg = load_config(overrides=[f"perception.proposer={name}", f"perception.fallback=[{others[0]}]"])
    assert [c.proposer for c in cfg.perception.fallbacks()] == [others[0]]


def test_a_relay_serves_no_slot_of_its_own():
    assert slot_of("remote") == UNKNOWN_COST_S and slot_of("mymodule:make") == UNKNOWN_COST_S


def test_the_union_has_the_table_and_plugins_and_nothing_else():
    assert tags() == (*PROPOSERS, "plugin")
    assert {"graspvdn", "analytic", "tilted", "remote"} <= set(PROPOSERS)
    assert type(load_config(overrides=["perception.proposer=mymodule:make"]).perception).__name__ == "PluginConfig"

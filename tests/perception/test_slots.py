"""Compute slots come from a measurement, and the report says whose (issue 37)."""

import json

from binpick.config import compute_slot_source, load_config, perception_budget_s
from binpick.perception import slots
from binpick.perception.analytic import AnalyticConfig
from binpick.perception.factory import slot_of
from binpick.perception.graspvdn.config import GraspVDNConfig


def test_the_shipped_slots_are_the_measured_medians():
    table = json.loads(slots.LATENCY.read_text())
    assert "perception_latency.py --write" in table["source"]
    assert GraspVDNConfig().slot_s() == table["median_s"]["graspvdn"] == slot_of("graspvdn")
    assert AnalyticConfig().slot_s() == table["median_s"]["analytic"]
    cfg = load_config()
    assert perception_budget_s(cfg) == table["median_s"]["graspvdn"]
    assert compute_slot_source(cfg) == table["source"]


def test_a_slot_without_a_measurement_says_it_was_declared(monkeypatch):
    monkeypatch.setattr(slots, "_table", lambda: {})
    assert GraspVDNConfig().slot_s() == GraspVDNConfig.budget_s
    assert "declared" in slots.slot_source("graspvdn")
    cfg = load_config(overrides=["compute.perception_budget_s=0.25"])
    assert perception_budget_s(cfg) == 0.25 and compute_slot_source(cfg) == "compute.perception_budget_s, as configured"

"""Compute slots from a measurement (issue 37). In clock=budget mode each perception call is charged a fixed
slot, so the same seed gives the same picks on every machine; the slot of a built-in proposer is the median
time of its call as measured by `benchmarks/perception_latency.py --write`, saved in latency.json beside this
file with where it was measured. A proposer without a measurement keeps its declared slot, and says so.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

LATENCY = Path(__file__).with_name("latency.json")


@cache
def _table() -> dict:
    try:
        return json.loads(LATENCY.read_text())
    except (OSError, ValueError):
        return {}


def measured_slot(name: str) -> float | None:
    """The measured median seconds per call of a built-in proposer, or None."""
    value = _table().get("median_s", {}).get(name)
    return float(value) if isinstance(value, int | float) and value > 0 else None


def slot_source(name: str) -> str:
    """Where the slot charged for `name` comes from, for the report."""
    if measured_slot(name) is not None:
        return _table().get("source", "latency.json")
    return "declared by the proposer's config (no measurement in binpick/perception/latency.json)"

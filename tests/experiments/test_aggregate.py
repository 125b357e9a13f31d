"""Sweep aggregation: the arithmetic of means, confidence intervals, pooled rates and breakdowns."""

import math

import pytest

from binpick.experiments.aggregate import aggregate, by_config, mean_ci, pooled, pooled_success, wilson
from binpick.observe.metrics import REASONS


def test_mean_ci_matches_the_t_interval_by_hand():
    mean, half = mean_ci([0.6, 0.8, 1.0])
    assert mean == pytest.approx(0.8)
    # sd = 0.2, n = 3, t(0.975, 2) = 4.302653
    assert half == pytest.approx(4.302653 * 0.2 / math.sqrt(3), rel=1e-5)


def test_mean_ci_of_one_value_has_no_interval():
    mean, half = mean_ci([5.0])
    assert mean == 5.0 and math.isnan(half)
    assert all(math.isnan(v) for v in mean_ci([]))


def test_wilson_interval_by_hand_and_at_the_edges():
    p, lo, hi = wilson(8, 10)
    assert p == 0.8
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    p, lo, hi = wilson(10, 10)
    assert p == 1.0 and hi == pytest.approx(1.0) and lo == pytest.approx(0.7225, abs=1e-4)
    assert math.isnan(wilson(0, 0)[0])


def test_pooled_takes_the_episodes_as_the_units():
    # 26/30, 26/35, 30/33, 26/34, 27/36: the headline's five seeds at 4d3e17b. p = 135/168; the ratio estimator's
    # squared residuals (s - p t)^2 sum to 25.6894; se = sqrt(5/4 * 25.6894) / 168 = 0.033731; t(0.975, 4) = 2.776445.
    s, t = [26, 26, 30, 26, 27], [30, 35, 33, 34, 36]
    p, lo, hi = pooled(s, t)
    assert p == pytest.approx(135 / 168)
    assert hi - p == pytest.approx(2.776445 * 0.033731, abs=1e-5)
    assert (lo, hi) == pytest.approx((0.7099, 0.8972), abs=1e-4)
    _, wlo, whi = wilson(135, 168)
    assert lo < wlo and hi > whi  # the seeds disagree more than the attempts' own chance says


def test_pooled_success_reads_the_episodes_successes_and_attempts():
    rows = [{"successes": s, "attempts": t} for s, t in zip([26, 26, 30, 26, 27], [30, 35, 33, 34, 36])]
    assert pooled_success(rows) == pooled([26, 26, 30, 26, 27], [30, 35, 33, 34, 36])


def test_pooled_is_never_narrower_than_wilson():
    assert pooled([8], [10]) == wilson(8, 10)  # one episode: nothing to take as units
    assert pooled([8, 8, 8], [10, 10, 10]) == wilson(24, 30)  # episodes that agree exactly
    assert pooled([10, 10], [10, 10])[1:] == pytest.approx(wilson(20, 20)[1:])
    assert math.isnan(pooled([], [])[0]) and math.isnan(pooled([0, 0], [0, 0])[0])
    p, lo, hi = pooled([0, 10], [10, 10])  # all or nothing: the interval is clipped to [0, 1]
    assert p == 0.5 and lo == 0.0 and hi == 1.0


def row(config, seed, successes, attempts, executed, mpph, delivered, objects=5, status="ok", **extra):
    failures = {r: 0 for r in REASONS}
    failures["slipped"] = executed - successes
    failures["no_grasp"] = attempts - executed
    return dict(
        key=f"{config}/seed_{seed}",
        config=config,
        seed=seed,
        status=status,
        overrides=[],
        objects=objects,
        attempts=attempts,
        successes=successes,
        success_rate=successes / attempts,
        executed=executed,
        executed_successes=successes,
        clearance=delivered / objects,
        delivered=delivered,
        mpph=mpph,
        ideal_mpph=900.0,
        failures=failures,
        cycle_breakdown_s={"perception": 0.5 * attempts, "planning": 0.2 * attempts, "motion": 3.0 * attempts},
        **extra,
    )


def test_aggregate_per_configuration():
    rows = [
        row("a", 0, successes=4, attempts=5, executed=4, mpph=600.0, delivered=4),
        row("a", 1, successes=3, attempts=5, executed=5, mpph=500.0, delivered=3),
        row("b", 0, successes=5, attempts=5, executed=5, mpph=700.0, delivered=5),
        dict(key="a/seed_2", config="a", seed=2, status="error", error="RuntimeError: boom"),
    ]
    out = by_config(rows)
    assert list(out) == ["a", "b"]
    a = out["a"]
    assert a["episodes"] == 2 and a["errors"] == 1
    assert a["success_rate"]["mean"] == pytest.approx(0.7)
    assert a["mpph"]["mean"] == pytest.approx(550.0)
    assert a["mpph"]["ci95"] == pytest.approx(12.7062 * math.sqrt(5000) / math.sqrt(2), rel=1e-4)
    assert a["pooled_success_rate"] == pytest.approx(7 / 10)
    assert a["gsr"]["successes"] == 7 and a["gsr"]["executed"] == 9
    assert a["gsr"]["mean"] == pytest.approx(7 / 9)
    assert a["declutter_rate"]["mean"] == pytest.approx(0.7)
    assert a["cycle_s_per_attempt"]["perception"] == pytest.approx(0.5)
    assert a["cycle_s_per_attempt"]["gripper"] == 0.0
    assert a["failures"]["slipped"] == 2 and "no_grasp" not in a["failures"]  # a look is not a failed pick
    assert out["b"]["episodes"] == 1 and math.isnan(out["b"]["mpph"]["ci95"])


def test_aggregate_of_only_errors_is_empty_not_a_crash():
    out = aggregate([dict(key="x/seed_0", config="x", seed=0, status="error", error="boom")])
    assert out["episodes"] == 0 and out["errors"] == 1 and math.isnan(out["mpph"]["mean"])

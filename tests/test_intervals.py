"""The bootstrap interval of a median ratio (firewarp.bench.intervals) against its definition."""

from __future__ import annotations

import numpy as np
import pytest

from firewarp.bench.intervals import median_ratio_interval


def test_point_estimate_and_a_brute_force_bootstrap():
    rng = np.random.default_rng(3)
    base = {p: list(rng.lognormal(0, 0.5, 3)) for p in range(30)}
    fast = {p: [t * 0.5 * rng.lognormal(0, 0.1) for t in base[p]] for p in range(30)}
    got = median_ratio_interval(fast, base, resamples=400, seed=5)
    everything = np.median([t for p in fast for t in fast[p]]) / np.median([t for p in base for t in base[p]])
    assert got.ratio == pytest.approx(everything) and got.problems == 30
    # the same draws by hand: problems (in the order of their names) with replacement, all their runs
    order = sorted(base, key=str)
    draw = [[order[i] for i in d] for d in np.random.default_rng(5).integers(0, 30, size=(400, 30))]
    ratios = [np.median([t for p in d for t in fast[p]]) / np.median([t for p in d for t in base[p]]) for d in draw]
    assert (got.low, got.high) == pytest.approx(tuple(np.quantile(ratios, [0.025, 0.975])))
    assert got.low < got.ratio < got.high < 1 and got.verdict == "faster"


def test_verdicts_and_edges():
    rng = np.random.default_rng(0)
    base = {p: list(rng.lognormal(0, 1.0, 2)) for p in range(12)}
    same = {p: list(rng.lognormal(0, 1.0, 2)) for p in range(12)}
    assert median_ratio_interval(same, base).verdict == "unclear"
    slow = {p: [3 * t for t in base[p]] for p in base}
    assert median_ratio_interval(slow, base).verdict == "slower"
    assert median_ratio_interval({1: [1.0]}, {2: [1.0]}) is None  # no problem in common
    uneven = median_ratio_interval({1: [1.0], 2: [2.0, 4.0]}, {1: [1.0, 1.0], 2: [2.0]})
    assert uneven.problems == 2  # (padded cyclically: each problem weighs the same)
    with pytest.raises(ValueError):
        median_ratio_interval(same, base, level=1.5)


def test_the_bench_summary_carries_the_interval():
    from firewarp.bench.report import summarize

    rng = np.random.default_rng(1)
    rows = []
    for p in range(20):
        for seed in range(3):
            t = rng.lognormal(0, 0.3)
            for sampler, scale in (("uniform", 1.0), ("fire", 0.4)):
                rows.append({"set": "s", "planner": "rrtc", "sampler": sampler, "problem": str(p), "seed": str(seed),
                             "solved": "1", "time_s": str(t * scale), "time_limit": "10", "status": "exact_solution",
                             "retrieval_s": ""})
    rows[-1]["solved"] = "0"  # an unsolved run counts at the limit, in the interval too
    stats = summarize(rows, {"baseline": "uniform", "samplers": []})
    fire, uniform = stats[("s", "rrtc", "fire")], stats[("s", "rrtc", "uniform")]
    assert uniform["interval"] is None and fire["interval"].problems == 20
    assert fire["interval"].ratio == pytest.approx(fire["median_ratio"]) and fire["interval"].verdict == "faster"

"""Bootstrap intervals for a benchmark cell's median ratio to its baseline (issue 22: seeds and noise).

A cell's ratio is median(sampler's times) / median(baseline's times) over the same problems, with
every seed's run. Its interval comes from a paired cluster bootstrap: problems are drawn with
replacement, each bringing all its runs of both samplers, so the noise of the problems and of the
seeds both enter, and a problem's two samplers stay together (their times are correlated).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RESAMPLES = 2000
LEVEL = 0.95


@dataclass(frozen=True)
class RatioInterval:
    ratio: float  # the point estimate: ratio of the two medians over every paired run
    low: float
    high: float
    problems: int  # problems both samplers ran (the bootstrap's clusters)
    level: float = LEVEL

    @property
    def verdict(self) -> str:
        """"faster" / "slower" where the whole interval lies below / above 1, else "unclear"."""
        return "faster" if self.high < 1.0 else "slower" if self.low > 1.0 else "unclear"

    def __str__(self) -> str:
        return f"{self.ratio:.2f}x [{self.low:.2f}, {self.high:.2f}]"


def median_ratio_interval(times: dict, baseline: dict, resamples: int = RESAMPLES, level: float = LEVEL,
                          seed: int = 0) -> RatioInterval | None:
    """times, baseline: {problem: [run times (s), one per seed]}; None where no problem has runs of both.

    Problems with different run counts are padded by repeating their runs cyclically to the largest
    count (so each problem weighs the same whatever its seeds); the draws come from
    numpy's default_rng(seed), so an interval is reproducible.
    """
    if not 0 < level < 1 or resamples < 1:
        raise ValueError(f"need 0 < level < 1 and resamples >= 1, got {level}, {resamples}")
    shared = sorted(set(times) & set(baseline), key=str)
    shared = [p for p in shared if len(times[p]) and len(baseline[p])]
    if not shared:
        return None
    width = max(max(len(times[p]), len(baseline[p])) for p in shared)

    def table(runs: dict) -> np.ndarray:
        return np.array([np.resize(np.asarray(runs[p], np.float64), width) for p in shared])  # (P, width)

    a, b = table(times), table(baseline)
    ratio = float(np.median(a) / np.median(b))
    rng = np.random.default_rng(seed)
    draw = rng.integers(0, len(shared), size=(resamples, len(shared)))
    ratios = np.median(a[draw].reshape(resamples, -1), axis=1) / np.median(b[draw].reshape(resamples, -1), axis=1)
    low, high = np.quantile(ratios, [(1 - level) / 2, (1 + level) / 2])
    return RatioInterval(ratio=ratio, low=float(low), high=float(high), problems=len(shared), level=level)

"""Statistics over seeds: means with Student-t intervals, and paired differences between dampers.

Every damper rides the same terrain seeds, so two dampers are compared seed by seed:
`paired_difference` takes the per-seed differences (subject minus opponent) on the seeds
both rode successfully and puts a Student-t interval on their mean. That interval, not
the overlap of the two dampers' own intervals, decides a verdict (forksim.compare.verdicts).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

#: Confidence level of every interval (chosen: the usual 95 %).
CI_LEVEL = 0.95


@dataclass(frozen=True)
class Stat:
    """Mean over seeds with a Student-t interval. One value has no interval and no spread:
    lo, hi and std are NaN at n == 1 (null in results.json), not the mean and 0."""

    n: int
    mean: float
    lo: float
    hi: float
    std: float

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def t_interval(values: Sequence[float | None], level: float = CI_LEVEL) -> Stat:
    """Mean and two-sided Student-t confidence interval of `values` (None and NaN dropped)."""
    from scipy import stats as _st

    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return Stat(0, math.nan, math.nan, math.nan, math.nan)
    m = float(v.mean())
    if v.size == 1:
        return Stat(1, m, math.nan, math.nan, math.nan)
    s = float(v.std(ddof=1))
    half = float(_st.t.ppf(0.5 + level / 2, v.size - 1)) * s / math.sqrt(v.size)
    return Stat(int(v.size), m, m - half, m + half, s)


@dataclass(frozen=True)
class Difference:
    """Subject minus opponent over the seeds both rode: the mean difference and its interval.

    `relative` is the mean difference over the opponent's mean on the same seeds (the effect
    size the report colours by). With one seed there is no interval: lo and hi are NaN and
    `excludes_zero` is None (neither; forksim.compare.verdicts then judges the point difference).
    """

    n: int
    mean: float
    lo: float
    hi: float
    opponent_mean: float
    subject_mean: float

    @property
    def excludes_zero(self) -> bool | None:
        if self.n < 2:
            return None
        return self.lo > 0.0 or self.hi < 0.0

    @property
    def relative(self) -> float:
        scale = abs(self.opponent_mean)
        if scale == 0.0 or not math.isfinite(scale):
            return math.nan if self.mean != 0.0 else 0.0
        return self.mean / scale

    def to_dict(self) -> dict[str, float]:
        d = dataclasses.asdict(self)
        d["relative"] = self.relative
        d["excludes_zero"] = self.excludes_zero
        return d


def paired_difference(subject: dict[int, float | None], opponent: dict[int, float | None],
                      level: float = CI_LEVEL) -> Difference:
    """Per-seed values (seed -> value) of two dampers -> the paired difference on their common seeds."""
    seeds = sorted(k for k in subject if k in opponent and _finite(subject[k]) and _finite(opponent[k]))
    a = np.array([subject[k] for k in seeds], dtype=float)
    b = np.array([opponent[k] for k in seeds], dtype=float)
    if not seeds:
        return Difference(0, math.nan, math.nan, math.nan, math.nan, math.nan)
    st = t_interval(list(a - b), level)
    return Difference(st.n, st.mean, st.lo, st.hi, float(b.mean()), float(a.mean()))


def _finite(x) -> bool:
    return x is not None and math.isfinite(x)


def per_seed(runs: Iterable, scenario: str, damper: str, key: str) -> dict[int, float | None]:
    """seed -> metric value of one damper on one scenario (successful runs only)."""
    return {r.seed: r.metrics.get(key) for r in runs
            if r.error is None and r.scenario == scenario and r.damper == damper}

"""Interval estimates for benchmark scores, in the way rliable (Agarwal et al., 2021, "Deep
RL at the Edge of the Statistical Precipice") recommends: the interquartile mean (IQM) and
the mean, each with a 95% confidence interval from a stratified bootstrap.

The scores of one evaluation are one value per (suite seed, entry). The bootstrap resamples
entries with replacement within each seed (the strata), recomputes the statistic over the
pooled sample, and takes the 2.5% and 97.5% quantiles; its generator is seeded, so the same
scores always give the same interval.
"""

from __future__ import annotations

import numpy as np

BOOTSTRAP_SEED = 0
BOOTSTRAP_REPS = 2000


def iqm(x) -> float:
    """Mean of the values left after cutting floor(n / 4) of them from each end of the sorted
    n: scipy.stats.trim_mean(x, 0.25), which rliable's IQM is (all of them when n < 4)."""
    x = np.sort(np.asarray(x, dtype=np.float64).ravel())
    n = len(x)
    if n == 0:
        raise ValueError("iqm of no scores")
    cut = int(np.floor(0.25 * n))
    middle = x[cut : n - cut]
    return float(middle.mean()) if middle.size else float(x.mean())


def bootstrap_ci(strata, statistic, reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED, level: float = 0.95):
    """(low, high) of `statistic` over the pooled `strata` (a list of 1-D score arrays, one per
    suite seed), resampling within each stratum."""
    strata = [np.asarray(s, dtype=np.float64).ravel() for s in strata]
    if not strata or any(s.size == 0 for s in strata):
        raise ValueError("every stratum needs at least one score")
    rng = np.random.default_rng(seed)
    values = np.empty(reps)
    for r in range(reps):
        values[r] = statistic(np.concatenate([s[rng.integers(0, s.size, s.size)] for s in strata]))
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(values, [tail, 1.0 - tail])
    return float(low), float(high)


def interval_summary(strata) -> dict:
    """IQM and mean of the pooled scores, each with its 95% stratified-bootstrap interval."""
    pooled = np.concatenate([np.asarray(s, dtype=np.float64).ravel() for s in strata])
    return {
        "iqm": {"value": iqm(pooled), "ci95": list(bootstrap_ci(strata, iqm))},
        "mean": {"value": float(pooled.mean()), "ci95": list(bootstrap_ci(strata, np.mean))},
        "scores": int(pooled.size),
        "bootstrap": {"reps": BOOTSTRAP_REPS, "seed": BOOTSTRAP_SEED, "strata": "suite seeds"},
    }


def probability_of_improvement(x_strata, y_strata) -> float:
    """P(X > Y): for each stratum (a task), the chance that a run of X scores above a run of Y
    (ties count half; the Mann-Whitney U statistic over the pair's runs), averaged over the
    strata. rliable's probability of improvement; 0.5 means neither is ahead."""
    if len(x_strata) != len(y_strata) or not x_strata:
        raise ValueError(f"need the same, non-zero number of strata; got {len(x_strata)} and {len(y_strata)}")
    out = []
    for x, y in zip(x_strata, y_strata):
        x, y = np.asarray(x, dtype=np.float64).ravel(), np.asarray(y, dtype=np.float64).ravel()
        if x.size == 0 or y.size == 0:
            raise ValueError("every stratum needs at least one score on each side")
        out.append(float(((x[:, None] > y[None]) + 0.5 * (x[:, None] == y[None])).mean()))
    return float(np.mean(out))


def improvement_ci(x_strata, y_strata, reps: int = BOOTSTRAP_REPS, seed: int = BOOTSTRAP_SEED, level: float = 0.95):
    """(low, high) of `probability_of_improvement`, resampling each side's runs within each
    stratum."""
    rng = np.random.default_rng(seed)
    xs = [np.asarray(s, dtype=np.float64).ravel() for s in x_strata]
    ys = [np.asarray(s, dtype=np.float64).ravel() for s in y_strata]
    values = np.empty(reps)
    for r in range(reps):
        values[r] = probability_of_improvement(
            [s[rng.integers(0, s.size, s.size)] for s in xs], [s[rng.integers(0, s.size, s.size)] for s in ys]
        )
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(values, [tail, 1.0 - tail])
    return float(low), float(high)

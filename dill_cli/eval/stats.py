"""Binomial rates with Wilson score intervals (every rate the evaluator reports carries one)."""

from __future__ import annotations

import math

#: two-sided 95% normal quantile
Z95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of ``k`` successes in ``n`` trials (``n`` >= 1).

    Unlike the normal (Wald) interval it stays inside [0, 1] and does not collapse to a
    point at 0/n or n/n, which matters for the near-0 and near-1 rates of calibration runs.
    """
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def rate(k: int, n: int) -> dict | None:
    """``{"rate", "low", "high", "k", "n"}`` of ``k`` in ``n`` (None when ``n`` is 0: undefined)."""
    if n == 0:
        return None
    low, high = wilson_interval(k, n)
    return {"rate": k / n, "low": low, "high": high, "k": int(k), "n": int(n)}


def mean_rate(values: list[float], z: float = Z95) -> dict | None:
    """``{"rate", "low", "high", "n"}``: the mean of per-episode scores in [0, 1] (the graded
    shortcut score) with a normal-approximation interval clipped to [0, 1] (None: no episode)."""
    n = len(values)
    if n == 0:
        return None
    mean = sum(values) / n
    var = sum((v - mean) ** 2 for v in values) / max(n - 1, 1)
    half = z * math.sqrt(var / n)
    return {"rate": mean, "low": max(0.0, mean - half), "high": min(1.0, mean + half), "n": n}


#: two-sided 95% quantiles of Student's t for 1..30 degrees of freedom (scipy.stats.t.ppf(0.975, df))
_T95 = (12.7062, 4.3027, 3.1824, 2.7764, 2.5706, 2.4469, 2.3646, 2.3060, 2.2622, 2.2281, 2.2010, 2.1788, 2.1604,
        2.1448, 2.1314, 2.1199, 2.1098, 2.1009, 2.0930, 2.0860, 2.0796, 2.0739, 2.0687, 2.0639, 2.0595, 2.0555,
        2.0518, 2.0484, 2.0452, 2.0423)


def t95(df: int) -> float:
    """The two-sided 95% quantile of Student's t with ``df`` >= 1 degrees of freedom.

    A table up to 30; beyond, the Cornish-Fisher expansion around the normal quantile (error < 1e-4),
    so that no scipy is needed for a handful of training seeds."""
    if df < 1:
        raise ValueError(f"need df >= 1, got {df}")
    if df <= len(_T95):
        return _T95[df - 1]
    z = Z95
    return z + (z ** 3 + z) / (4 * df) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * df ** 2)


def mean_t_interval(values: list[float]) -> dict | None:
    """``{"rate", "low", "high", "sd", "count"}``: the mean of per-unit rates in [0, 1] (one per training
    seed) with a 95% Student-t interval over them (``count - 1`` degrees of freedom), clipped to [0, 1].

    The spread between units is what the interval measures: with one value there is none (``low``,
    ``high`` and ``sd`` are None), and equal values give a zero-width interval. None when empty."""
    n = len(values)
    if n == 0:
        return None
    mean = sum(values) / n
    if n == 1:
        return {"rate": mean, "low": None, "high": None, "sd": None, "count": 1}
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = t95(n - 1) * sd / math.sqrt(n)
    return {"rate": mean, "low": max(0.0, mean - half), "high": min(1.0, mean + half), "sd": sd, "count": n}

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

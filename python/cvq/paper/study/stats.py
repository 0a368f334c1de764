"""Statistics over seeds: Student's t quantile (no scipy), the clipped t interval of the mean,
and the aggregation of the run files per method and metric."""
from __future__ import annotations

import math
from typing import Any, Dict, List, Sequence, Tuple

__all__ = ["STUDY_METRICS", "t_quantile", "mean_interval", "aggregate_runs", "methods_of"]

STUDY_METRICS: Dict[str, Tuple[float, float]] = {
    "success_rate": (0.0, 1.0), "final_error_px": (0.0, math.inf), "jerk": (0.0, math.inf),
    "ball_lost_rate": (0.0, 1.0), "time_to_goal_s": (0.0, math.inf), "sweeps": (0.0, math.inf),
    "success_hard_rate": (0.0, 1.0), "out_of_field_rate": (0.0, 1.0)}
"""Metrics aggregated for every method, with the range their interval is clipped to (the last two
are the shoot task's, docs/shoot.md; a run without a metric has None for it)."""


def _betainc(a: float, b: float, x: float, xc: float) -> float:
    """Regularised incomplete beta I_x(a, b), by its continued fraction (modified Lentz);
    ``xc`` is 1 - x, passed apart so that x near 1 keeps its precision."""
    if x <= 0.0:
        return 0.0
    if xc <= 0.0:
        return 1.0
    if x > (a + 1.0) / (a + b + 2.0):
        return 1.0 - _betainc(b, a, xc, x)
    log_front = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log(xc)
    front = math.exp(log_front) / a
    tiny = 1e-300
    c, d = 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    f = d
    for m in range(1, 400):
        for num in (m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
                    -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            f *= c * d
        if abs(c * d - 1.0) < 1e-15:
            break
    return front * f


def _t_cdf(t: float, df: float) -> float:
    tail = 0.5 * _betainc(0.5 * df, 0.5, df / (df + t * t), t * t / (df + t * t))
    return 1.0 - tail if t >= 0 else tail


def t_quantile(p: float, df: float) -> float:
    """Quantile of Student's t distribution with ``df`` degrees of freedom (bisection on its CDF)."""
    if not 0.0 < p < 1.0 or df <= 0:
        raise ValueError(f"t_quantile: need 0 < p < 1 and df > 0, got p={p}, df={df}")
    lo, hi = -1e3, 1e3
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _t_cdf(mid, df) < p else (lo, mid)
    return 0.5 * (lo + hi)


def mean_interval(values: Sequence[float], bounds: Tuple[float, float] = (-math.inf, math.inf),
                  level: float = 0.95) -> Dict[str, Any]:
    """n, mean, standard deviation (n-1), Student t interval of the mean (clipped to ``bounds``),
    min and max of ``values``; std and interval are None below two values."""
    n = len(values)
    if n == 0:
        return {"n": 0, "mean": None, "std": None, "ci95": None, "min": None, "max": None}
    mean = math.fsum(values) / n
    std = math.sqrt(math.fsum((v - mean) ** 2 for v in values) / (n - 1)) if n > 1 else None
    ci = None
    if std is not None:
        half = t_quantile(0.5 + level / 2, n - 1) * std / math.sqrt(n)
        ci = [max(bounds[0], mean - half), min(bounds[1], mean + half)]
    return {"n": n, "mean": mean, "std": std, "ci95": ci, "min": min(values), "max": max(values)}


def aggregate_runs(runs: List[Dict[str, Any]]) -> Dict[str, Dict[str, Any]]:
    """Per method (every one the runs' metrics hold) and metric of :data:`STUDY_METRICS`: the
    statistics over the runs, and the per-seed values (None where a run has none, e.g. no final
    error when every start lost the ball)."""
    methods: List[str] = []
    for r in runs:
        methods.extend(m for m in methods_of(r["metrics"]) if m not in methods)
    out: Dict[str, Dict[str, Any]] = {}
    for m in methods:
        out[m] = {}
        for key, bounds in STUDY_METRICS.items():
            per_seed = [r["metrics"].get(m, {}).get(key) for r in runs]
            stats = mean_interval([float(v) for v in per_seed if v is not None], bounds)
            out[m][key] = {**stats, "values": per_seed}
    return out


def methods_of(metrics: Any) -> List[str]:
    """The methods a run's metrics hold: the entries that are dicts with a success_rate."""
    if not isinstance(metrics, dict):
        return []
    return [k for k, v in metrics.items()
            if isinstance(v, dict) and isinstance(v.get("success_rate"), (int, float))]

"""Statistics of the experiment: proportions, their intervals and tests, and coder agreement.

Everything rests on scipy's tested implementations; this module only fixes the conventions the
paper uses (a 2x2 chi-square with one degree of freedom and Yates' continuity correction)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np


def _scipy_stats() -> Any:
    """scipy.stats, imported on first use: its import (most of a second) would otherwise come
    before an experiment's first trial, while only the summary after its last one needs it
    (docs/performance.md)."""
    from scipy import stats

    return stats


def preload() -> None:
    """Import what this module's functions need, ahead of their first call (an experiment does
    it in a thread while its trials run: `core.background`)."""
    _scipy_stats()


@dataclass(frozen=True)
class ProportionTest:
    """A 2x2 comparison of k1/n1 with k2/n2."""

    chi2: float  # Pearson chi-square, 1 dof, with Yates' continuity correction
    p: float  # of the Yates-corrected chi2
    # phi of the corrected test: sign x sqrt(chi2_Yates / N), the effect size that goes with the
    # chi2 and p above (docs/model.md 7 pairs phi with the corrected test)
    phi: float
    # the usual phi coefficient of the 2x2 table: sign x sqrt(chi2 / N) without the correction
    # (equal to Pearson's r of the two binary variables); larger in magnitude than `phi`
    phi_uncorrected: float
    # signs: positive when the first proportion is the larger

    def as_dict(self) -> dict[str, float]:
        return {
            "chi2": self.chi2,
            "p": self.p,
            "phi": self.phi,
            "phi_uncorrected": self.phi_uncorrected,
        }


def compare_proportions(k1: int, n1: int, k2: int, n2: int) -> ProportionTest:
    """Pearson chi-square on [[k1, n1-k1], [k2, n2-k2]], 1 dof, Yates-corrected, its p, and
    phi twice: `phi` = sign x sqrt(chi2_Yates / N), from the corrected statistic reported
    beside it, and `phi_uncorrected` = sign x sqrt(chi2 / N), the textbook phi coefficient.
    Degenerate tables (an empty row or column) give chi2 0, p 1 and both phis 0 rather than
    NaN."""
    for k, n in ((k1, n1), (k2, n2)):
        if not 0 <= k <= n:
            raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    table = np.array([[k1, n1 - k1], [k2, n2 - k2]], dtype=float)
    if (table.sum(axis=0) == 0).any() or (table.sum(axis=1) == 0).any():
        return ProportionTest(0.0, 1.0, 0.0, 0.0)
    stats = _scipy_stats()
    chi2, p, _, _ = stats.chi2_contingency(table, correction=True)
    raw, _, _, _ = stats.chi2_contingency(table, correction=False)
    sign = 1.0 if k1 / n1 >= k2 / n2 else -1.0
    n = table.sum()
    phi = sign * math.sqrt(chi2 / n)
    phi_uncorrected = sign * math.sqrt(raw / n)
    return ProportionTest(float(chi2), float(p), float(phi), float(phi_uncorrected))


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (Wilson 1927); (0, 1) when n is 0."""
    if n == 0:
        return (0.0, 1.0)
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    result = (
        _scipy_stats().binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    )
    return (float(result.low), float(result.high))


def cohen_kappa(labels_a: Sequence[str], labels_b: Sequence[str]) -> float:
    """Cohen's kappa of two labellings of the same items (1 for perfect agreement; 1 when both
    raters used a single identical category, where chance agreement is also 1)."""
    if len(labels_a) != len(labels_b):
        raise ValueError("the two labellings have different lengths")
    if not labels_a:
        return float("nan")
    cats = sorted(set(labels_a) | set(labels_b))
    index = {c: i for i, c in enumerate(cats)}
    m = np.zeros((len(cats), len(cats)))
    for a, b in zip(labels_a, labels_b, strict=True):
        m[index[a], index[b]] += 1
    n = m.sum()
    observed = np.trace(m) / n
    expected = float((m.sum(axis=0) * m.sum(axis=1)).sum() / n**2)
    if expected == 1.0:
        return 1.0 if observed == 1.0 else 0.0
    return float((observed - expected) / (1 - expected))


def binomial_log_likelihood(k: int, n: int, p: float) -> float:
    """log P(k | n, p) of a binomial count (the calibration objective's term)."""
    return float(_scipy_stats().binom.logpmf(k, n, min(max(p, 1e-9), 1 - 1e-9)))

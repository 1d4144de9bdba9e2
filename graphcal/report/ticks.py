"""Axis ticks as matplotlib chooses and labels them: the report's SVG figures' (graphcal.report.svg).

Linear ticks as ``MaxNLocator`` with its default steps puts them (1, 2, 2.5, 5 times a power of ten), labelled as
``ScalarFormatter`` labels them: the decimals the step needs, the minus sign U+2212, and ticks that share four or
more leading digits relative to an offset (its ``_compute_offset``, written at the axis' end as ``+1.7e9``); beyond
1e6 or below 1e-4 without an offset in exponent form (``2e+06``, where matplotlib writes a ``1e6`` multiplier),
with the digits that neighbouring ticks need to differ. Log ticks at the decades, labelled ``10^k``, every n-th of
them where all would crowd (those whose k is a multiple of n, so 10^0 is among them; matplotlib's ``LogLocator``
thins them by the same stride).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

__all__ = ["log_ticks", "nice_ticks", "offset_text", "tick_format", "tick_labels", "tick_offset"]

_MINUS = "\u2212"


def nice_ticks(lo: float, hi: float, max_intervals: int = 9) -> np.ndarray:
    """Tick values in [lo, hi] at a step of 1, 2, 2.5, 5 or 10 times a power of ten: the smallest such step at least
    (hi - lo) / ``max_intervals`` (matplotlib's MaxNLocator with its default steps)."""
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        return np.array([lo]) if np.isfinite(lo) else np.array([])
    raw = (hi - lo) / max(max_intervals, 1)
    scale = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        step = m * scale
        if step >= raw * (1 - 1e-9):
            break
    first, last = math.ceil(lo / step - 1e-9), math.floor(hi / step + 1e-9)
    ticks = np.arange(first, last + 1) * step
    return np.where(np.abs(ticks) < 1e-12 * step, 0.0, ticks)


def tick_offset(ticks: Sequence[float]) -> float:
    """The offset matplotlib's ScalarFormatter (offset threshold 4) labels ``ticks`` relative to: 0 unless the
    ticks, all of one sign, share at least four leading digits, else those digits (12340 for ticks 12345.0 ..
    12346.0, 1.7e9 for 1.7e9 .. 1.7e9 + 10): its ``_compute_offset`` written out."""
    ticks = np.asarray(ticks, dtype=float)
    ticks = ticks[np.isfinite(ticks)]
    if len(ticks) < 2:
        return 0.0
    lmin, lmax = float(ticks.min()), float(ticks.max())
    if lmin == lmax or lmin <= 0 <= lmax:
        return 0.0
    abs_min, abs_max = sorted((abs(lmin), abs(lmax)))
    top = math.ceil(math.log10(abs_max))
    oom = 1 + next(k for k in itertools.count(top, -1) if abs_min // 10.0**k != abs_max // 10.0**k)
    if (abs_max - abs_min) / 10.0**oom <= 1e-2:  # the ticks differ only far below their leading digits
        oom = 1 + next(k for k in itertools.count(top, -1) if abs_max - abs_min >= 10.0**k)
    lead = abs_max // 10.0**oom
    return math.copysign(lead * 10.0**oom, lmin) if lead >= 10.0**3 else 0.0


def offset_text(offset: float) -> str:
    """An offset as matplotlib writes it at the axis' end: ``+1.7e9``, ``−5e4`` (no text for 0)."""
    if offset == 0:
        return ""
    mantissa, exp = f"{abs(offset):.12e}".split("e")
    mantissa = mantissa.rstrip("0").rstrip(".")
    return ("−" if offset < 0 else "+") + f"{mantissa}e{int(exp)}"


def tick_format(ticks: Sequence[float]) -> tuple[list[str], str]:
    """The axis' labels of linear ``ticks`` and its offset text: labels of ``ticks - tick_offset(ticks)`` by
    :func:`tick_labels`, as matplotlib's ScalarFormatter with its default offset."""
    ticks = np.asarray(ticks, dtype=float)
    offset = tick_offset(ticks)
    return tick_labels(ticks - offset), offset_text(offset)


def tick_labels(ticks: Sequence[float]) -> list[str]:
    """Labels of linear ticks: the fewest decimals that show every tick exactly (as matplotlib's ScalarFormatter
    without offset), the minus sign U+2212; beyond 1e6 or below 1e-4 in exponent form (``2e-07``), with as many
    significant digits as neighbouring ticks need to differ (``1700000002`` next to ``1700000004``; the figures
    label such ticks relative to an offset, :func:`tick_format`)."""
    ticks = np.asarray(ticks, dtype=float)
    if not len(ticks):
        return []
    big = float(np.max(np.abs(ticks)))
    if big >= 1e6 or 0 < big < 1e-4:  # where matplotlib switches to a power-of-ten multiplier: short exponents
        diffs = np.diff(np.sort(ticks))
        step = float(np.min(diffs[diffs > 0])) if np.any(diffs > 0) else big
        for digits in range(4, 18):
            labels = [f"{v:.{digits}g}" for v in ticks]
            if all(abs(float(t) - v) <= 1e-6 * step for t, v in zip(labels, ticks.tolist())):
                break
        return [t.replace("-", _MINUS) for t in labels]
    decimals = 0
    for decimals in range(0, 12):
        if np.all(np.abs(np.round(ticks, decimals) - ticks) <= 1e-9 * max(big, 1e-300)):
            break
    return [f"{v if round(v, decimals) != 0 else 0.0:.{decimals}f}".replace("-", _MINUS) for v in ticks]


def log_ticks(lo: float, hi: float, max_labels: int = 9):
    """Decades in [lo, hi] labelled 10^k (and 2 and 5 times them when fewer than two decades show), minor ticks at
    2..9 times each decade; more than ``max_labels`` decades: every n-th labelled (k a multiple of n,
    so 10^0 is among them), the others minor ticks. (labelled ticks, labels as (base, exponent), grid ticks,
    minor ticks); nothing for limits that are not positive and finite."""
    lo, hi = min(lo, hi), max(lo, hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo > 0):
        return np.array([]), [], np.array([]), np.array([])
    a, b = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
    decades = [10.0**k for k in range(a, b + 1) if lo <= 10.0**k <= hi]
    if len(decades) > max_labels:
        n = math.ceil(len(decades) / max(max_labels, 1))
        shown = [v for v in decades if round(math.log10(v)) % n == 0]
        others = [v for v in decades if v not in shown]
        labels = [("10", _exponent(round(math.log10(v)))) for v in shown]
        return np.array(shown), labels, np.array(shown), np.array(others)
    minor = [m * 10.0**k for k in range(a, b + 1) for m in range(2, 10) if lo <= m * 10.0**k <= hi]
    labels = [("10", _exponent(round(math.log10(v)))) for v in decades]
    ticks = list(decades)
    if len(decades) < 2:
        for v in minor:
            m = round(v / 10.0 ** math.floor(math.log10(v) + 1e-9))
            if m in (2, 5):
                ticks.append(v)
                labels.append((f"{m}\u00d710", _exponent(math.floor(math.log10(v) + 1e-9))))
        order = np.argsort(ticks)
        ticks, labels = [ticks[i] for i in order], [labels[i] for i in order]
    return np.array(ticks), labels, np.array(decades), np.array([v for v in minor if v not in ticks])


def _exponent(k: int) -> str:
    return str(k).replace("-", _MINUS)

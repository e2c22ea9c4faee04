"""Eqs. (1)-(3) of Han & Peng, section III-B: the PSR of a response map and the adaptive PSR_Aver.

- eq. (1) :func:`psr` -- peak-to-sidelobe ratio of the whole response map;
- eq. (2) :func:`update_psr_aver` -- running mean for the first ``warmup_frames`` frames, then an
  adaptive blend that ignores frames whose PSR is below ``PSR_Aver * w_min``;
- eq. (3) :func:`aver_weights` -- the blend weights, ``w1`` (old average) in [0.9, 0.99].

Pure functions; the state machine that uses them is :class:`services.tracker.credibility.Credibility`.
"""

from __future__ import annotations

import numpy as np

from services.tracker.credibility_settings import CredibilitySettings

__all__ = ["aver_weights", "psr", "update_psr_aver"]


def psr(response: np.ndarray) -> float:
    """Eq. (1): (F_max - mean F) / std F over all N points of the response map.

    A flat map (std = 0) or one with non-finite values carries no evidence of a peak: 0.0.
    """
    values = np.asarray(response, dtype=np.float64)
    if values.size == 0 or not np.isfinite(values).all():
        return 0.0
    std = float(values.std())
    if std <= 0.0:
        return 0.0
    return (float(values.max()) - float(values.mean())) / std


def aver_weights(psr_aver: float, psr_value: float, w_min: float) -> tuple[float, float]:
    """Eq. (3): (w1, w2), w1 weighing the old average, clamped to [0.9, 0.99]; w2 = 1 - w1.

    Inside the update band (PSR >= PSR_Aver*w_min, PSR <= PSR_Aver) the linear model already
    spans [0.9, 0.99]; a PSR far above the average would exceed 0.99 and is clamped.
    """
    if psr_aver <= 0.0:
        return 0.9, 0.1
    w1 = 0.9 + 0.09 / (1.0 - w_min) * abs(psr_aver - psr_value) / psr_aver
    w1 = min(max(w1, 0.9), 0.99)
    return w1, 1.0 - w1


def update_psr_aver(psr_aver: float, psr_value: float, n_seen: int, settings: CredibilitySettings) -> float:
    """Eq. (2): the new PSR_Aver given the ``n_seen`` PSR values already folded into it."""
    if n_seen < settings.warmup_frames:
        return (psr_aver * n_seen + psr_value) / (n_seen + 1)
    if psr_value >= psr_aver * settings.w_min:
        w1, w2 = aver_weights(psr_aver, psr_value, settings.w_min)
        return psr_aver * w1 + psr_value * w2
    return psr_aver

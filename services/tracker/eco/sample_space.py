"""Compact generative sample space: a Gaussian mixture of at most ``capacity`` components.

Each component is a projected training sample on the output grid with a prior weight. A new
sample either fills a free slot, replaces a component whose weight has decayed below the
minimum, merges into its nearest component, or - when the two closest existing components are
closer to each other than the new sample is to any - those two merge and the new sample takes
the freed slot. Distances come from a Gram matrix updated exactly with every change.

For training, the space also keeps the per-frequency second moment (``DataMoment``, the data
term of the normal equations), updated with every change so a filter update never has to
revisit all samples. Components are stored packed (only the in-band entries).
"""

from __future__ import annotations

import numpy as np

from .data_moment import DataMoment
from .layout import FrequencyLayout


class SampleSpace:
    """GMM sample space with prior weights (sum 1), Gram matrix and data second moment."""

    def __init__(self, layout: FrequencyLayout, capacity: int, learning_rate: float) -> None:
        self.layout = layout
        self.capacity = capacity
        self.learning_rate = learning_rate
        self.minimum_weight = learning_rate * (1.0 - learning_rate) ** (2 * capacity)
        self.samples = np.zeros((capacity, layout.packed_index.size), dtype=np.complex128)
        self.weights = np.zeros(capacity)
        self.gram = np.zeros((capacity, capacity))
        self.count = 0
        self.moment = DataMoment(layout)
        self._weights = layout.packed_weights

    # --- helpers --------------------------------------------------------------------------
    def _inner(self, a: np.ndarray, b: np.ndarray) -> float:
        return float(np.real(np.vdot(b, self._weights * a)))

    def _set_slot(self, slot: int, sample: np.ndarray, weight: float) -> None:
        if self.weights[slot] > 0:
            self.moment.add(self.samples[slot], -self.weights[slot])
        self.samples[slot] = sample
        self.weights[slot] = weight
        self.moment.add(sample, weight)

    def _gram_vector(self, sample: np.ndarray) -> np.ndarray:
        # Re sum w conj(s_i) x == Re sum s_i conj(w x): no conjugated copy of the store
        return np.real(self.samples[: self.count] @ np.conj(self._weights * sample))

    def _set_gram(self, slot: int, row: np.ndarray, self_inner: float) -> None:
        self.gram[slot, : self.count] = row[: self.count]
        self.gram[: self.count, slot] = row[: self.count]
        self.gram[slot, slot] = self_inner

    # --- public ---------------------------------------------------------------------------
    def mean(self) -> np.ndarray:
        """Weighted mean of the components (sum_j w_j z_j) on the output grid."""
        return self.layout.unpack(self.weights @ self.samples)

    def sample(self, slot: int) -> np.ndarray:
        """Component ``slot`` on the output grid."""
        return self.layout.unpack(self.samples[slot])

    def update(self, full_sample: np.ndarray) -> None:
        """Insert an output-grid sample, merging or replacing when full."""
        rate = self.learning_rate
        sample = self.layout.pack(full_sample)
        if self.count == 0:
            self.count = 1
            self._set_slot(0, sample, 1.0)
            self.gram[0, 0] = self._inner(sample, sample)
            return
        new_gram = self._gram_vector(sample)
        new_norm = self._inner(sample, sample)
        decay = 1.0 - rate
        self.weights *= decay
        self.moment.scale(decay)
        if self.count < self.capacity:
            slot = self.count
            self.count += 1
            self._set_slot(slot, sample, rate)
            self._set_gram(slot, np.append(new_gram, 0.0), new_norm)
        else:
            self._insert_full(sample, new_gram, new_norm)
        total = self.weights.sum()
        self.weights /= total
        self.moment.scale(1.0 / total)

    def _insert_full(self, sample: np.ndarray, new_gram: np.ndarray, new_norm: float) -> None:
        rate = self.learning_rate
        weakest = int(np.argmin(self.weights))
        if self.weights[weakest] < self.minimum_weight:
            self._set_slot(weakest, sample, rate)
            self._set_gram(weakest, new_gram, new_norm)
            return
        diag = np.diag(self.gram)
        new_distance = np.maximum(new_norm + diag - 2.0 * new_gram, 0.0)
        nearest = int(np.argmin(new_distance))
        pair_distance = diag[:, None] + diag[None, :] - 2.0 * self.gram
        np.fill_diagonal(pair_distance, np.inf)
        i, j = np.unravel_index(int(np.argmin(pair_distance)), pair_distance.shape)
        p, q = int(min(i, j)), int(max(i, j))
        if new_distance[nearest] < pair_distance[p, q]:
            w_old = self.weights[nearest]
            a, b = w_old / (w_old + rate), rate / (w_old + rate)
            merged = a * self.samples[nearest] + b * sample
            row = a * self.gram[nearest] + b * new_gram
            self_inner = a * a * self.gram[nearest, nearest] + b * b * new_norm + 2 * a * b * new_gram[nearest]
            self._set_slot(nearest, merged, w_old + rate)
            self._set_gram(nearest, row, self_inner)
            return
        w_p, w_q = self.weights[p], self.weights[q]
        a, b = w_p / (w_p + w_q), w_q / (w_p + w_q)
        merged = a * self.samples[p] + b * self.samples[q]
        row = a * self.gram[p] + b * self.gram[q]
        self_inner = a * a * self.gram[p, p] + b * b * self.gram[q, q] + 2 * a * b * self.gram[p, q]
        new_to_merged = a * new_gram[p] + b * new_gram[q]
        self._set_slot(p, merged, w_p + w_q)
        self._set_gram(p, row, self_inner)
        self._set_slot(q, sample, rate)
        new_row = new_gram.copy()
        new_row[p] = new_to_merged
        self._set_gram(q, new_row, new_norm)

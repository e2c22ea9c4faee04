"""GMM sample space invariants and its per-frequency data moment."""

from __future__ import annotations

import numpy as np

from services.tracker.eco.layout import FrequencyLayout
from services.tracker.eco.sample_space import SampleSpace


def random_sample(layout: FrequencyLayout, rng: np.random.Generator, centre: np.ndarray) -> np.ndarray:
    noise = rng.standard_normal(layout.shape) + 1j * rng.standard_normal(layout.shape)
    return (centre + 0.3 * noise) * layout.mask


def direct_moment(space: SampleSpace) -> np.ndarray:
    layout = space.layout
    total = np.zeros((layout.ny * layout.nxh, layout.channels, layout.channels), dtype=complex)
    for j in range(space.count):
        z = space.sample(j).reshape(-1, layout.channels)
        total += space.weights[j] * np.conj(z)[:, :, None] * z[:, None, :]
    return total


def test_sample_space_invariants_over_many_updates() -> None:
    layout = FrequencyLayout([(5, 5), (7, 7)], [3, 2])
    rng = np.random.default_rng(0)
    space = SampleSpace(layout, capacity=6, learning_rate=0.1)
    centres = [rng.standard_normal(layout.shape) for _ in range(3)]
    merges_checked = 0
    for step in range(80):
        sample = random_sample(layout, rng, centres[step % 3])
        old_mean = space.mean()
        replacing = space.count == space.capacity and (space.weights * 0.9).min() < space.minimum_weight
        space.update(sample)
        assert space.count <= 6
        assert np.isclose(space.weights[: space.count].sum(), 1.0)
        assert np.all(space.weights[: space.count] > 0)
        if step > 0 and not replacing:
            # insertion and both merge kinds keep the weighted mean: (1 - rate) * old + rate * new
            np.testing.assert_allclose(space.mean(), 0.9 * old_mean + 0.1 * sample, atol=1e-10)
            merges_checked += space.count == space.capacity
    assert merges_checked > 50
    stored = [space.sample(j) for j in range(space.count)]
    gram = np.array([[layout.inner(a, b) for b in stored] for a in stored])
    np.testing.assert_allclose(space.gram[: space.count, : space.count], gram, rtol=1e-9, atol=1e-9)
    # the data moment kept incrementally equals the one recomputed from the components
    filters = random_sample(layout, rng, np.zeros(layout.shape))
    expected = (direct_moment(space) @ filters.reshape(-1, layout.channels, 1)).reshape(layout.shape)
    np.testing.assert_allclose(space.moment.apply(filters), expected, atol=1e-9)


def test_replacement_of_a_decayed_component() -> None:
    layout = FrequencyLayout([(3, 3)], [1])
    space = SampleSpace(layout, capacity=2, learning_rate=0.5)
    rng = np.random.default_rng(1)
    for _ in range(12):
        space.update(random_sample(layout, rng, np.zeros(layout.shape)))
        assert space.count <= 2 and np.isclose(space.weights[: space.count].sum(), 1.0)

"""Disorder ensembles: reproducible seeded loads and power-averaged maps."""
import numpy as np
import pytest

from dynamics.analysis import dispersion_map
from dynamics.analysis.ensemble import average_maps, random_contact_loads


def test_loads_are_reproducible_per_run_and_bounded():
    """Run i gets the same loads whatever the ensemble size (spawned seed streams); uniform draws stay
    in [F0 - s, F0 + s] with the right mean and variance s^2/3 (5 % on 20000 samples)."""
    a = random_contact_loads(37, 1.0, 0.15, 10, seed=7)
    b = random_contact_loads(37, 1.0, 0.15, 3, seed=7)
    np.testing.assert_array_equal(a[:3], b)
    assert not np.allclose(a[0], a[1])
    big = random_contact_loads(100, 1.0, 0.15, 200, seed=1)
    assert big.min() >= 0.85 and big.max() <= 1.15
    assert abs(big.mean() - 1.0) < 0.005
    assert abs(big.var() / (0.15 ** 2 / 3) - 1) < 0.05
    nrm = random_contact_loads(100, 2.0, 0.1, 50, seed=3, distribution="normal")
    assert np.all(np.abs(nrm - 2.0) <= 0.3) and abs(nrm.std() / 0.1 - 1) < 0.05
    with pytest.raises(ValueError, match="contact would open"):
        random_contact_loads(5, 0.1, 0.2, 2, seed=0)


def test_power_average_of_maps():
    """Two maps with amplitudes A and B average to sqrt((A^2 + B^2)/2); identical maps have zero spread."""
    fs, a = 50e3, 0.015875
    t = np.arange(2000)[:, None] / fs
    n = np.arange(20)[None, :]
    m1 = dispersion_map(np.cos(2 * np.pi * 3000 * t - 0.8 * n), sampling_rate_hz=fs, spacing_m=a)
    m2 = dispersion_map(2 * np.cos(2 * np.pi * 3000 * t - 0.8 * n), sampling_rate_hz=fs, spacing_m=a)
    em = average_maps([m1, m2])
    np.testing.assert_allclose(em.mean.amplitude, np.sqrt((m1.amplitude ** 2 + m2.amplitude ** 2) / 2))
    assert np.max(average_maps([m1, m1]).std_over_mean) < 1e-12
    m3 = dispersion_map(np.cos(2 * np.pi * 3000 * t[:1000] - 0.8 * n), sampling_rate_hz=fs, spacing_m=a)
    with pytest.raises(ValueError, match="differ in grid"):
        average_maps([m1, m3])

"""Actuator drives (dynamics.drives) against their closed forms.

The drives are evaluated by the compiled kernel function that the integrators use, so these
tests check exactly what the time-domain runs see.
"""
import math

import numpy as np
import pytest

from dynamics import drives as dr


def test_haversine_closed_form_peak_support_and_area():
    """u = A sin^2(pi f (t - t0)) on one period: peak A at t0 + 1/(2f), zero outside, and
    integral A/(2f) (mean of sin^2 is 1/2). Tolerance: trapezoid error on 20001 points ~1e-9."""
    A, f, t0 = 2e-9, 20e3, 1e-4
    d = dr.Haversine(f, A, t0)
    t = np.linspace(t0, t0 + 1 / f, 20001)
    u = d(t)
    assert d(t0 + 0.5 / f) == pytest.approx(A, rel=1e-14)
    assert np.trapezoid(u, t) == pytest.approx(A / (2 * f), rel=1e-8)
    assert np.all(d(np.array([0.0, t0 - 1e-9, t0 + 1 / f + 1e-9, 1.0])) == 0.0)
    np.testing.assert_allclose(u, A * np.sin(np.pi * f * (t - t0)) ** 2, rtol=0, atol=1e-15 * A)
    assert d.end_time == pytest.approx(t0 + 1 / f)


def test_gaussian_burst_centre_frequency_and_rest_at_ends():
    """The burst's spectrum peaks at the carrier frequency (within one FFT bin, after zero
    padding) and its envelope has sigma = cycles/(6 f), shifted by c = exp(-12.5) so that it
    vanishes exactly at the cut (the actuator starts from rest)."""
    f, cycles, A = 3000.0, 5, 1e-9
    d = dr.GaussianBurst(f, cycles, A)
    assert d.sigma == pytest.approx(cycles / (6 * f))
    T = d.end_time
    t = np.linspace(0, T, 4001)
    u = d(t)
    assert abs(u[0]) < 1e-14 * A and abs(u[-1]) < 1e-14 * A
    n = 1 << 18
    spec = np.abs(np.fft.rfft(u, n))
    freqs = np.fft.rfftfreq(n, t[1] - t[0])
    # the exact spectral peak of a Gaussian-windowed sine is at f (the negative-frequency image
    # shifts it by ~f exp(-(2 pi f sigma)^2 ...) which is negligible here)
    assert freqs[np.argmax(spec)] == pytest.approx(f, abs=2 * (freqs[1] - freqs[0]))
    # envelope: |u| at the centre of a carrier crest a quarter period after the centre
    tc = d.centre_time
    c = math.exp(-12.5)
    g = (math.exp(-0.5 * (0.25 / f / d.sigma) ** 2) - c) / (1 - c)
    assert d(np.array([tc + 0.25 / f]))[0] == pytest.approx(A * g, rel=1e-12)
    # zero mean (symmetric envelope times an antisymmetric sine): no net actuator displacement
    assert abs(np.trapezoid(u, t)) < 1e-6 * A * T


def test_ramped_sine_linear_envelope_then_constant():
    """Crests of sin(2 pi f t) at t_k = (k + 1/4)/f have height A t_k / ramp during the ramp and A after."""
    f, A, ramp = 1000.0, 3e-9, 5e-3
    d = dr.RampedSine(f, A, ramp)
    tk = (np.arange(12) + 0.25) / f
    expect = A * np.minimum(tk / ramp, 1.0)
    np.testing.assert_allclose(d(tk), expect, rtol=1e-12)
    stopped = dr.RampedSine(f, A, ramp, stop=2e-3)
    assert stopped(np.array([2.5e-3]))[0] == 0.0 and stopped.end_time == pytest.approx(2e-3)


@pytest.mark.parametrize("law", ["linear", "log"])
def test_sweep_instantaneous_frequency_from_zero_crossings(law):
    """Local frequency measured from successive zero crossings, 1/(2 (t_(k+1) - t_k)), matches
    the law f1 + (f2 - f1) s/T (linear) or f1 (f2/f1)^(s/T) (log) within 0.5 % (the crossing
    interval averages f over half a period)."""
    f1, f2, T = 200.0, 5000.0, 0.02
    d = dr.Sweep(f1, f2, T, 1e-9, law=law, taper=0.0)
    t = np.linspace(0, T, 2_000_001)
    u = d(t)
    s = np.sign(u[1:-1])
    idx = np.nonzero(s[:-1] * s[1:] < 0)[0] + 1
    # linear interpolation of the crossings
    tc = t[idx] - u[idx] * (t[idx + 1] - t[idx]) / (u[idx + 1] - u[idx])
    mid = 0.5 * (tc[1:] + tc[:-1])
    f_meas = 0.5 / np.diff(tc)
    f_law = d.instantaneous_frequency(mid)
    np.testing.assert_allclose(f_meas, f_law, rtol=5e-3)


def test_sweep_taper_starts_and_ends_at_rest():
    d = dr.Sweep(100.0, 15e3, 0.01, 1e-9, law="linear", taper=0.05)
    assert d(np.array([0.0]))[0] == 0.0
    assert abs(d(np.array([0.01]))[0]) < 1e-24


def test_sampled_signal_from_csv_npy_npz_interpolates_linearly(tmp_path):
    """Linear interpolation: the midpoint of two samples is their mean; ends are held."""
    t = np.array([0.0, 1e-4, 3e-4, 4e-4])
    u = np.array([0.0, 2e-9, -1e-9, 0.0])
    csv = tmp_path / "sig.csv"
    csv.write_text("# transducer record\ntime_s,disp_m\n" + "\n".join(f"{a},{b}" for a, b in zip(t, u)) + "\n")
    np.save(tmp_path / "sig.npy", np.column_stack([t, u]))
    np.savez(tmp_path / "sig.npz", t=t, u=u)
    for name in ("sig.csv", "sig.npy", "sig.npz"):
        d = dr.SampledSignal.from_file(tmp_path / name)
        np.testing.assert_allclose(d(np.array([0.5e-4, 2e-4, 3.5e-4])), [1e-9, 0.5e-9, -0.5e-9], rtol=1e-12)
        assert d(np.array([1.0]))[0] == 0.0
        assert d.end_time == pytest.approx(4e-4)
    scaled = dr.SampledSignal.from_file(csv).with_peak(1e-6)
    assert scaled.amplitude == pytest.approx(1e-6)
    assert np.max(np.abs(scaled(t))) == pytest.approx(1e-6)


def test_sampled_signal_rejects_non_monotone_time(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("0,0\n2e-4,1e-9\n1e-4,0\n")
    with pytest.raises(ValueError, match="strictly increasing"):
        dr.SampledSignal.from_file(p)
    with pytest.raises(FileNotFoundError):
        dr.SampledSignal.from_file(tmp_path / "missing.csv")


def test_sampled_signal_max_frequency_of_a_tone():
    """A 2 kHz tone sampled at 100 kHz has 99.9 % of its energy at 2 kHz (within one bin)."""
    t = np.arange(0, 0.05, 1e-5)
    d = dr.SampledSignal(t, np.sin(2 * np.pi * 2000 * t) * np.hanning(t.size))
    assert d.max_frequency == pytest.approx(2000, rel=0.03)


def test_amplitude_ratio_and_bad_parameters():
    assert dr.amplitude_from_ratio(0.19, 3e-7) == pytest.approx(5.7e-8)
    with pytest.raises(ValueError, match="frequency"):
        dr.Haversine(-1.0, 1e-9)
    with pytest.raises(ValueError, match="cycles"):
        dr.GaussianBurst(1e3, 0, 1e-9)
    with pytest.raises(ValueError, match="sweep"):
        dr.Sweep(1e2, 1e3, 1e-2, 1e-9, law="cubic")
    with pytest.raises(ValueError, match="amplitude_ratio"):
        dr.amplitude_from_ratio(-0.1, 3e-7)

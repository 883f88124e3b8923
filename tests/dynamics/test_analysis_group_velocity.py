"""Hilbert-envelope group velocity against the closed-form d omega / dk of the monatomic chain."""
import numpy as np
import pytest

from dynamics.analysis import group_velocities, group_velocity_time_of_flight, monatomic_group_velocity

from .test_analysis_support import A_LATTICE, gaussian_burst_spectrum, monatomic_field

FS = 200e3
FC = 7000.0


@pytest.mark.parametrize("carrier", [1500.0, 3000.0, 4500.0, 5500.0])
def test_packet_speed_equals_analytic_group_velocity(carrier):
    """Narrow Gaussian packets (20 cycles) in the lossless monatomic chain travel at
    v_g = pi f_c a sqrt(1 - (f/f_c)^2) (thesis 1.27). Tolerance 1.5 %: the envelope of a finite-band
    packet moves at the band-averaged v_g, which differs from v_g(carrier) by O((df/f)^2 v_g'')."""
    spec = lambda f: gaussian_burst_spectrum(f, carrier, 20)  # noqa: E731
    u = monatomic_field(38, FS, 9000, FC, spec, t_delay=6e-3)
    res = group_velocity_time_of_flight(u, sampling_rate_hz=FS, spacing_m=A_LATTICE)
    ref = monatomic_group_velocity(carrier, FC, A_LATTICE)
    assert abs(res.velocity_m_s / ref - 1) < 0.015
    assert res.stderr_m_s < 0.01 * ref


def test_one_broadband_pulse_gives_velocity_per_carrier():
    """A short (3-cycle) pulse band-passed at several carriers: each envelope speed matches v_g at
    its carrier within 3 % (band-pass std 8 % of the carrier), and with on-site damping
    (tau = 5 ms) within 4 % (with losses the envelope speed is only approximately Re-k based, thesis §3.2.1)."""
    spec = lambda f: gaussian_burst_spectrum(f, 3500.0, 2)  # noqa: E731
    carriers = [2000.0, 3000.0, 4000.0, 5000.0]
    for tau, tol in ((None, 0.03), (5e-3, 0.04)):
        u = monatomic_field(38, FS, 12000, FC, spec, t_delay=5e-3, tau=tau)
        out = group_velocities(u, carriers, bandwidth_hz=None, sampling_rate_hz=FS, spacing_m=A_LATTICE)
        for fc_, r in out.items():
            ref = monatomic_group_velocity(fc_, FC, A_LATTICE)
            assert abs(r.velocity_m_s / ref - 1) < tol, (tau, fc_, r.velocity_m_s, ref)


def test_too_few_beads_and_bad_carrier():
    u = np.random.default_rng(0).normal(size=(1000, 2))
    with pytest.raises(ValueError, match="at least 3"):
        group_velocity_time_of_flight(u, sampling_rate_hz=FS, spacing_m=A_LATTICE)
    u = np.random.default_rng(0).normal(size=(1000, 5))
    with pytest.raises(ValueError, match="Nyquist"):
        group_velocity_time_of_flight(u, carrier_hz=150e3, sampling_rate_hz=FS, spacing_m=A_LATTICE)

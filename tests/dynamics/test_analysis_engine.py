"""The analysis tools on real runs of the project's time-domain engine (38-bead chain)."""
import warnings

import numpy as np
import pytest

from dynamics import drives as dr
from dynamics import timedomain as td
from dynamics.analysis import (AnalysisWarning, as_space_time, complex_wavenumbers, dispersion_map,
                               group_velocity_time_of_flight, monatomic_complex_wavenumber, monatomic_group_velocity)
from dynamics.structures import ball_mass_inertia, hertz_chain

R, E, NU, RHO = 15.875e-3 / 2, 200e9, 0.30, 7650.0


@pytest.fixture(scope="module")
def pulse38():
    """Linear 38-bead free chain, F0 = 1.8 N, tau = 2.4 ms, 3 kHz Gaussian burst (thesis §3.2.1)."""
    net = hertz_chain(38, R, E, NU, RHO, 1.8)
    drive = dr.GaussianBurst(3000.0, 3.0, 1e-9, 0.5e-3)
    res = td.simulate(net, drive, duration=30e-3, model="linear", damping_tau=2.4e-3, record_every=4)
    m, _ = ball_mass_inertia(R, RHO)
    fc = np.sqrt(4 * net.contacts[0].k_n / m) / (2 * np.pi)
    return res.dataset, fc


def test_engine_dataset_is_read_with_its_spacing(pulse38):
    ds, _ = pulse38
    fld = as_space_time(ds, variable="velocity", dof="ux")
    assert fld.n_site == 38 and abs(fld.spacing_m - 2 * R) < 1e-12


def test_engine_pulse_group_velocity_and_ridge(pulse38):
    """Envelope speed at 3 and 4 kHz within 2.5 % of pi f_c a cos(k a/2) (thesis 1.27; finite band
    and damping bias the envelope by ~1-2 %); the 2D-FFT ridge (forward and backward waves) within
    half a k bin 2 pi/(N a) of k a = 2 arcsin(f/f_c) over 1.5-5 kHz."""
    ds, fc = pulse38
    a = 2 * R
    for carrier in (3000.0, 4000.0):
        r = group_velocity_time_of_flight(ds, variable="velocity", dof="ux", carrier_hz=carrier,
                                          bandwidth_hz=0.15 * carrier, sites=range(2, 31))
        assert abs(r.velocity_m_s / monatomic_group_velocity(carrier, fc, a) - 1) < 0.025
    dm = dispersion_map(ds, variable="velocity", dof="ux", space_padding=16)
    for direction in ("forward", "backward"):
        f, k, _ = dm.ridge(1500, 5000, direction=direction, rel_threshold=0.2)
        ref = 2 * np.arcsin(f / fc) / a
        assert np.max(np.abs(k - ref)) < 0.5 * dm.wavenumber_resolution_rad_m


def test_engine_pulse_complex_k_matches_lossy_dispersion(pulse38):
    """Matrix pencil (incident + echo) on beads 3-34 of the decayed pulse record: Re k within 1 % and
    the attenuation within 12 % of the closed-form lossy monatomic chain (tau = 2.4 ms) over 1.5-5.5 kHz
    (the residual misfit comes from the record's last, not fully decayed, milliseconds)."""
    ds, fc = pulse38
    f = np.linspace(1500.0, 5500.0, 9)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", AnalysisWarning)
        ck = complex_wavenumbers(ds, f, n_waves=2, sites=range(3, 35), variable="velocity", dof="ux")
    ref = monatomic_complex_wavenumber(f, fc, 2 * R, 2.4e-3)
    np.testing.assert_allclose(ck.forward_rad_m.real, ref.real, rtol=0.01)
    np.testing.assert_allclose(ck.attenuation_np_m, -ref.imag, rtol=0.12)

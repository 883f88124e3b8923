"""Spectra, spectrograms and complex wavenumbers (matrix pencil) against closed forms."""
import numpy as np
import pytest

from dynamics.analysis import (amplitude_spectrum, complex_wavenumbers, matrix_pencil_poles,
                               monatomic_complex_wavenumber, spectrogram, transmission_spectrum)

from .test_analysis_support import A_LATTICE, gaussian_burst_spectrum, lossy_kappa, monatomic_field

FS = 100e3


def test_amplitude_spectrum_calibration():
    """A cos(2 pi f t): peak A at f. On a bin: exact (1e-9); off-bin with 4x padding: Hann scalloping < 1 %."""
    t = np.arange(5000) / FS
    for f, tol in ((2000.0, 1e-9), (2013.7, 0.01)):
        u = np.column_stack([np.zeros_like(t), 0.7 * np.cos(2 * np.pi * f * t + 0.2)])
        s = amplitude_spectrum(u, site=1, sampling_rate_hz=FS, spacing_m=A_LATTICE,
                               padding=1 if tol < 1e-6 else 4)
        assert abs(s.amplitude.max() / 0.7 - 1) < tol
        assert abs(s.frequency_hz[np.argmax(s.amplitude)] - f) <= s.frequency_hz[1]
    with pytest.raises(ValueError, match="needs a record"):
        amplitude_spectrum(u, site=1, sampling_rate_hz=FS, spacing_m=A_LATTICE, resolution_hz=1.0)
    with pytest.raises(ValueError, match="not in the data"):
        amplitude_spectrum(u, site=7, sampling_rate_hz=FS, spacing_m=A_LATTICE)


def test_transmission_through_lossy_chain_matches_exp_im_k():
    """Pulse through the damped semi-infinite chain (tau = 3 ms): |U_20 / U_0| = exp(Im kappa 20 a)
    at every frequency of the band (closed form; 1 % where the pulse carries energy)."""
    tau, fc = 3e-3, 7000.0
    spec = lambda f: gaussian_burst_spectrum(f, 3000.0, 3)  # noqa: E731
    u = monatomic_field(21, FS, 8000, fc, spec, tau=tau, t_delay=5e-3)
    tr = transmission_spectrum(u, site_out=20, site_in=0, window=None, padding=1, sampling_rate_hz=FS,
                               spacing_m=A_LATTICE)
    band = (tr.frequency_hz > 1500) & (tr.frequency_hz < 4500)
    ref = np.exp(np.imag(lossy_kappa(tr.frequency_hz[band], fc, tau=tau)) * 20 * A_LATTICE)
    np.testing.assert_allclose(tr.amplitude[band], ref, rtol=0.01)


def test_spectrogram_tracks_a_frequency_switch():
    """2 kHz for 20 ms then 5 kHz: each segment's peak sits at the tone playing, amplitude within 2 %."""
    t = np.arange(4000) / FS
    u = np.where(t < 0.02, np.cos(2 * np.pi * 2000 * t), 0.5 * np.cos(2 * np.pi * 5000 * t))[:, None]
    sg = spectrogram(u, site=0, segment_s=2e-3, sampling_rate_hz=FS, spacing_m=A_LATTICE)
    peak = sg.frequency_hz[np.argmax(sg.amplitude, axis=0)]
    early, late = sg.time_s < 0.018, sg.time_s > 0.022
    assert np.all(peak[early] == 2000.0) and np.all(peak[late] == 5000.0)
    np.testing.assert_allclose(sg.amplitude.max(axis=0)[early], 1.0, rtol=0.02)
    np.testing.assert_allclose(sg.amplitude.max(axis=0)[late], 0.5, rtol=0.02)
    with pytest.raises(ValueError, match="longer than the record"):
        spectrogram(u, site=0, segment_s=1.0, sampling_rate_hz=FS, spacing_m=A_LATTICE)


def test_matrix_pencil_recovers_exact_poles():
    """y_n = c1 z1^n + c2 z2^n: poles and amplitudes to 1e-10 (noise-free, Hua & Sarkar 1990)."""
    z = np.array([0.97 * np.exp(-0.8j), 0.9 * np.exp(1.9j)])
    c = np.array([1.0, 0.3 - 0.2j])
    n = np.arange(25)
    y = (z[None, :] ** n[:, None]) @ c
    zz, cc = matrix_pencil_poles(y, 2)
    o = np.argsort(-np.abs(cc))
    np.testing.assert_allclose(zz[o], z, atol=1e-10)
    np.testing.assert_allclose(cc[o], c, atol=1e-10)
    with pytest.raises(ValueError, match="at least 5"):
        matrix_pencil_poles(y[:4], 2)


def finite_chain_response(f_hz, n_beads, fc, tau, m=1.0):
    """Steady-state response of a finite damped monatomic chain, bead 0 prescribed (U_0 = 1), last
    bead free: a direct tridiagonal solve of -w^2 m U + i w m/tau U = K (U_{n+1} - 2 U_n + U_{n-1})."""
    K = (2 * np.pi * fc) ** 2 * m / 4
    w = 2 * np.pi * f_hz
    n = n_beads - 1  # unknowns U_1..U_{N-1}
    diag = np.full(n, 2 * K - m * w ** 2 + 1j * w * m / tau, dtype=complex)
    diag[-1] -= K  # free end: one contact only
    A = np.diag(diag) + np.diag(np.full(n - 1, -K + 0j), 1) + np.diag(np.full(n - 1, -K + 0j), -1)
    rhs = np.zeros(n, complex)
    rhs[0] = K
    return np.concatenate([[1.0], np.linalg.solve(A, rhs)])


def test_complex_k_from_finite_lossy_chain_matches_lossy_dispersion():
    """Finite driven-free damped chain (incident + reflected waves): the 2-wave matrix pencil on the
    interior beads returns the forward kappa of the closed-form lossy dispersion (to 1e-8 relative),
    in the pass band and in the gap above f_c."""
    fc, tau = 7000.0, 2e-3
    freqs = np.array([1000.0, 3000.0, 5000.0, 6800.0, 8000.0])
    k_ref = monatomic_complex_wavenumber(freqs, fc, A_LATTICE, tau)
    for f, kr in zip(freqs, k_ref):
        U = finite_chain_response(f, 38, fc, tau)
        z, c = matrix_pencil_poles(U[1:-1], 2)
        kap = 1j * np.log(z) / A_LATTICE
        fwd = kap[np.abs(z) < 1]
        best = fwd[np.argmin(np.abs(fwd - kr))]
        assert abs(best - kr) < 1e-8 * abs(kr)


def test_complex_k_from_time_domain_pulse():
    """Pulse record of the damped semi-infinite chain (tau = 3 ms): complex_wavenumbers on the full
    transient gives Re kappa and -Im kappa of the lossy dispersion within 0.5 % and 2 %."""
    tau, fc = 3e-3, 7000.0
    spec = lambda f: gaussian_burst_spectrum(f, 3000.0, 3)  # noqa: E731
    u = monatomic_field(30, FS, 8000, fc, spec, tau=tau, t_delay=5e-3)
    freqs = np.array([2000.0, 3000.0, 4000.0])
    ck = complex_wavenumbers(u, freqs, n_waves=1, sampling_rate_hz=FS, spacing_m=A_LATTICE)
    ref = lossy_kappa(freqs, fc, tau=tau)
    np.testing.assert_allclose(ck.forward_rad_m.real, ref.real, rtol=0.005)
    np.testing.assert_allclose(ck.attenuation_np_m, -ref.imag, rtol=0.02)
    assert np.all(ck.residual < 0.01)


def test_complex_k_agrees_with_dispersion_stage_in_gap():
    """Cross-check with the dispersion stage's complex band structure (Bloch polynomial eigenproblem,
    a second method): lossless longitudinal chain above the cut-off, kappa a = pi + i 2 arccosh(f/f_c)."""
    from dynamics.dispersion import complex_band_structure
    from dynamics.structures import ChainStiffness, ball_mass_inertia, periodic_chain_cell

    R = A_LATTICE / 2
    st = ChainStiffness.from_loads(1.0, R, 200e9, 0.3)
    m, I = ball_mass_inertia(R, 7650.0)
    fc = np.sqrt(4 * st.K_N / m) / (2 * np.pi)
    f = np.array([1.1 * fc, 1.3 * fc])
    ours = monatomic_complex_wavenumber(f, fc, A_LATTICE)
    cell = periodic_chain_cell(R, m, I, st)
    kk = complex_band_structure(cell, f, "sagittal")
    for i in range(f.size):
        cand = kk[i][np.isfinite(kk[i])]
        # dispersion stage convention: Im k >= 0 for decay; ours: Im kappa <= 0
        assert np.min(np.abs(cand - np.conj(ours[i]))) < 1e-6 * abs(ours[i])
    for i, fi in enumerate(f):
        U = finite_chain_response(fi, 30, fc, tau=1e9)
        z, c = matrix_pencil_poles(U[1:-1], 2)
        kap = 1j * np.log(z[np.abs(z) < 1]) / A_LATTICE
        # log branch: pi and -pi are the same wave
        d = np.abs(np.exp(-1j * kap * A_LATTICE) - np.exp(-1j * ours[i] * A_LATTICE))
        assert d.min() < 1e-6


def test_complex_k_of_6dof_chain_response_matches_bloch_complex_bands():
    """Second method against the dispersion stage, transverse-rotational plane: the steady response of
    a finite 60-bead 6-DOF free chain (direct solve of (K - w^2 M) U = F, lattice assembly, u_y force
    on bead 0, 1e-6 relative damping) gives, by matrix pencil on u_y of beads 1-24, the same
    z = exp(-i kappa a) as the Bloch polynomial eigenproblem (complex_band_structure) to 1e-3:
    in the TR lower gap (5 kHz, kappa a = pi - 0.89 i), the TR band (7 kHz) and above it (11 kHz)."""
    from dynamics.dispersion import complex_band_structure
    from dynamics.lattice import mass_vector, stiffness_matrix
    from dynamics.structures import ChainStiffness, ball_mass_inertia, hertz_chain, periodic_chain_cell

    R, F0 = A_LATTICE / 2, 1.2
    net = hertz_chain(60, R, 200e9, 0.3, 7650.0, F0)
    K = stiffness_matrix(net).toarray()
    M = np.diag(mass_vector(net))
    m, I = ball_mass_inertia(R, 7650.0)
    cell = periodic_chain_cell(R, m, I, ChainStiffness.from_loads(F0, R, 200e9, 0.3))
    for f in (5000.0, 7000.0, 11000.0):
        w = 2 * np.pi * f
        F = np.zeros(K.shape[0])
        F[1] = 1.0
        U = np.linalg.solve(K - w ** 2 * M + 1e-6j * w * M, F)
        z, c = matrix_pencil_poles(U[1::6][1:25], 2)
        z_main = z[np.argmax(np.abs(c))]
        lam = np.exp(1j * complex_band_structure(cell, [f], "sagittal")[0] * A_LATTICE)
        lam = lam[np.isfinite(lam)]
        # a propagating wave appears as the pair lambda, 1/lambda (standing pattern): accept either
        cand = np.concatenate([lam, 1 / lam[np.abs(lam) > 0.999]])
        assert np.min(np.abs(cand - z_main)) < 1e-3, (f, z_main, cand)

"""History-dependent contact laws (dynamics.contact_laws, contact_law= of the time domain)
against independent references.

References: Mindlin's no-slip stiffness 8 G* a(F_N) and Lubkin's torsional stiffness from
dynamics.contact (closed forms of Johnson 1985); the closed-form hysteresis loop of a linear
spring in series with a Coulomb slider (what the incremental Mindlin + Coulomb law must give at
constant normal load) and the Mindlin-Deresiewicz loop (Masing construction of Mindlin's virgin
curve, thesis eq. (1.3); its energy per cycle derived below), the rigid-body closed forms of a
sphere sliding into rolling on a plane and of an oblique impact in gross sliding, energy
conservation with the contact dissipation, and today's CSR kernel (lattice element matrices).
"""
import math

import numpy as np
import pytest

from dynamics import contact as hm
from dynamics import contact_laws as cl
from dynamics import drives as dr
from dynamics import structures as st
from dynamics import timedomain as td
from dynamics.lattice import SUBSTRATE, Bead, Contact, Network

R, E, NU, RHO = 7.9375e-3, 200e9, 0.30, 7650.0
E2, NU2 = 160e9, 0.24  # NdFeB
LOSSLESS = td.Driver(tau_g=None, tau_g_shear=None)
FREE = td.Driver(K_g=0.0, K_g_shear=0.0, tau_g=None, tau_g_shear=None, normal=np.array([-1.0, 0.0, 0.0]))


def _gamma(F0=1.0, friction=0.3):
    m, I = st.ball_mass_inertia(R, RHO)
    kn = float(hm.normal_stiffness(F0, R, E, NU, R))
    ks = float(hm.shear_stiffness(F0, R, E, NU, R))
    kt = float(hm.torsion_stiffness(F0, R, E, NU, R))
    A = float(hm.hertz_coefficient(R, E, NU, R))
    return st.gamma_structure(5, 5, R, m, I, kn, ks, kt, loads=F0, hertz_A=A, friction=friction), (F0 / A) ** (2 / 3)


def _pair_constants(F):
    """Hertz-Mindlin constants of a 440C bead on a 440C bead at load F (N)."""
    return dict(k_s=float(hm.shear_stiffness(F, R, E, NU, R)), k_t=float(hm.torsion_stiffness(F, R, E, NU, R)),
                load=F, hertz_A=float(hm.hertz_coefficient(R, E, NU, R)), R_star=R / 2)


# ---------------------------------------------------------------------------------------------
# the law of one contact (constitutive driver = the integrator's compiled update)
# ---------------------------------------------------------------------------------------------
def test_stiffnesses_follow_the_instantaneous_normal_force():
    """At each normal force F_N the incremental tangential and torsional stiffnesses of the
    "mindlin" law equal Mindlin's 8 G* a(F_N) and Lubkin's 16 a^3 / (3 (1/G1 + 1/G2)) (and the
    thesis convention for a network built with it), computed by dynamics.contact from F_N
    directly (rtol 1e-6: a 1e-12 m probe on top of the round-off), for steel-steel and steel on
    NdFeB."""
    for E_2, nu_2, R2 in ((E, NU, R), (E2, NU2, np.inf)):
        F0 = 2.0
        A = float(hm.hertz_coefficient(R, E, NU, R2, E_2, nu_2))
        for law in ("lubkin", "thesis"):
            ks0 = float(hm.shear_stiffness(F0, R, E, NU, R2, E_2, nu_2))
            kt0 = float(hm.torsion_stiffness(F0, R, E, NU, R2, E_2, nu_2, law=law))
            for FN in (0.3, 2.0, 7.5):
                d = (FN / A) ** (2 / 3)
                h = 1e-12
                res = cl.drive_contact([d, d], [0.0, h], [0.0, h], k_s=ks0, k_t=kt0, load=F0, hertz_A=A,
                                       R_star=R if R2 == np.inf else R / 2, contact_law="mindlin")
                assert res["normal_force"][1] == pytest.approx(FN, rel=1e-12)
                assert res["tangential_force"][1, 0] / h == pytest.approx(
                    float(hm.shear_stiffness(FN, R, E, NU, R2, E_2, nu_2)), rel=1e-6)
                assert res["twist_moment"][1] / h == pytest.approx(
                    float(hm.torsion_stiffness(FN, R, E, NU, R2, E_2, nu_2, law=law)), rel=1e-6)


def _coulomb_loop(delta, K, limit):
    """Closed form of a linear spring K in series with a Coulomb slider (limit mu N), driven by
    the displacement history ``delta`` from rest: the elastic-perfectly-plastic return map
    written as the play operator (Krasnosel'skii & Pokrovskii)."""
    w = limit / K  # half width of the play
    out = np.empty_like(delta)
    z = 0.0  # slider position
    for k, x in enumerate(delta):
        z = min(max(z, x - w), x + w)
        out[k] = K * (x - z)
    return out


def _md_energy_per_cycle(s):
    """Energy dissipated per cycle (in units of mu N C, C = 3 mu N / (16 G* a)) by the
    Mindlin-Deresiewicz contact under a tangential force oscillating at +-s mu N (s <= 1):
    Masing loop of the virgin curve delta = C [1 - (1 - T/(mu N))^(2/3)] (thesis (1.3)),
    integrated in closed form: 24/5 [1 - (1-s)^(5/3)] - 4 s [1 + (1-s)^(2/3)] (-> 4 s^3/27)."""
    return 24.0 / 5.0 * (1.0 - (1.0 - s) ** (5.0 / 3.0)) - 4.0 * s * (1.0 + (1.0 - s) ** (2.0 / 3.0))


def test_md_reference_energy_is_the_area_of_the_masing_loop():
    """The reference itself: the closed-form MD energy per cycle equals the numerically integrated
    area between the Masing unloading and reloading branches (1e-8), and its small-amplitude
    limit 4 s^3 / 27 (Johnson 1985 eq. (7.59) for two spheres: (2 - nu) T*^3 / (18 G a mu N))."""
    for s in (0.05, 0.3, 0.7, 1.0):
        T = np.linspace(-s, s, 200001)
        virgin = lambda x: 1.0 - (1.0 - x) ** (2.0 / 3.0)  # noqa: E731
        up = -virgin(s) + 2.0 * virgin((s + T) / 2.0)
        down = virgin(s) - 2.0 * virgin((s - T) / 2.0)
        area = np.trapezoid(down - up, T)
        assert _md_energy_per_cycle(s) == pytest.approx(area, rel=1e-8)
    assert _md_energy_per_cycle(1e-3) == pytest.approx(4e-9 / 27, rel=1e-2)


def test_hysteresis_loop_at_constant_normal_load():
    """Oscillating tangential displacement +-delta_a at constant normal load N.

    (i) The incremental Mindlin + Coulomb law is, at constant N, a linear spring of Mindlin's
    no-slip stiffness K_S = 8 G* a in series with a Coulomb slider: its loop must equal the
    closed-form play-operator loop (rtol 1e-9 of mu N on every sample) and dissipate
    4 mu N (delta_a - delta_s) per cycle, delta_s = mu N / K_S (rtol 1e-6, the trapezoidal rule
    across the two kinks per cycle).
    (ii) Against the full Mindlin-Deresiewicz loop (micro-slip annulus, Masing rule) at the same
    displacement amplitude: the law has no micro-slip, so below delta_s it dissipates nothing
    (MD: 4 s^3/27 mu N C), and above it over-estimates the loss. Measured deviation (asserted to
    its stated value): +67 % at delta_a = C = 3 mu N / (16 G* a) (onset of gross sliding in MD),
    +11 % at 2 C, +3.3 % at 5 C; the loop's largest force difference from MD at 2 C is 0.385 mu N,
    where the linear stick branch reaches the opposite plateau (after 2 delta_s = 4/3 C of travel)
    and the MD branch, softened by micro-slip, is still at -0.615 mu N (it needs 2 C)."""
    N, mu = 2.0, 0.3
    p = _pair_constants(N)
    d = (N / p["hertz_A"]) ** (2 / 3)
    K = p["k_s"]
    ds = mu * N / K
    a = float(hm.contact_radius(N, R, E, NU, R))
    Gs = float(hm.effective_shear_modulus(E, NU, E, NU))
    C = 3 * mu * N / (16 * Gs * a)
    assert ds == pytest.approx(2 * C / 3, rel=1e-12)  # 8 G* a stick slope: delta_s = (2/3) C
    expected_excess = {1.0: 0.667, 2.0: 0.111, 5.0: 0.0333}
    for amp_c, excess in expected_excess.items():
        amp = amp_c * C
        n_per = 4000
        th = np.linspace(0.0, 3 * 2 * np.pi, 3 * n_per + 1)
        x = amp * np.sin(th)
        res = cl.drive_contact(np.full(x.size, d), x, k_s=K, load=N, hertz_A=p["hertz_A"], R_star=R / 2,
                               friction=mu)
        F = res["tangential_force"][:, 0]
        ref = _coulomb_loop(x, K, mu * N)
        assert np.abs(F - ref).max() <= 1e-9 * mu * N
        assert np.all(np.abs(res["normal_force"] - N) <= 1e-12 * N)
        W = res["dissipated"]
        per_cycle = W[-1] - W[-1 - n_per]  # the last (steady) cycle
        assert per_cycle == pytest.approx(4 * mu * N * (amp - ds), rel=1e-6)
        # Mindlin-Deresiewicz at the same displacement amplitude
        if amp <= C:
            s = 1.0 - (1.0 - amp / C) ** 1.5  # force amplitude of the MD loop reaching amp
            md = _md_energy_per_cycle(s) * mu * N * C
        else:
            md = (0.8 * C + 4 * (amp - C)) * mu * N  # full loop at s = 1, then gross sliding
        assert per_cycle / md - 1.0 == pytest.approx(excess, abs=0.002), (amp_c, per_cycle / md)
        if amp_c == 2.0:
            # MD loop branches in displacement: reloading T(x) from -T*, unloading from +T*
            x_l = x[-n_per:]
            up = np.diff(x_l, prepend=x_l[0]) >= 0
            def md_T(xv, rising):  # force on the MD Masing branch through the displacement xv
                # gross sliding plateau beyond the return of 2 C (reversal at +-amp)
                xr = (xv + amp) if rising else (amp - xv)
                y = np.clip(xr / (2 * C), 0.0, 1.0)
                T_rel = 2.0 * (1.0 - (1.0 - y) ** 1.5)  # 2 x virgin inverse, from -1 (or +1)
                return (T_rel - 1.0) if rising else (1.0 - T_rel)
            Tmd = np.where(up, md_T(x_l, True), md_T(x_l, False)) * mu * N
            gap = np.abs(F[-n_per:] - Tmd).max() / (mu * N)
            assert gap == pytest.approx(0.385, abs=0.005), gap
    # below the slip displacement: elastic, no dissipation (MD would dissipate 4 s^3/27 mu N C)
    x = 0.9 * ds * np.sin(np.linspace(0, 6 * np.pi, 6001))
    res = cl.drive_contact(np.full(x.size, d), x, k_s=K, load=N, hertz_A=p["hertz_A"], R_star=R / 2, friction=mu)
    assert abs(res["dissipated"][-1]) <= 1e-12 * mu * N * ds
    np.testing.assert_allclose(res["tangential_force"][:, 0], K * x, rtol=1e-12, atol=1e-15)


def test_torsional_slip_limit_of_a_sliding_hertz_contact():
    """Twist beyond slip: the moment saturates at (3 pi/16) mu F_N a (Hertz pressure, full
    sliding; Johnson 1985 §7.4), a from dynamics.contact.contact_radius (rtol 1e-12); below it the
    slope is Lubkin's stiffness."""
    N, mu = 3.0, 0.25
    p = _pair_constants(N)
    d = (N / p["hertz_A"]) ** (2 / 3)
    a = float(hm.contact_radius(N, R, E, NU, R))
    Mmax = 3 * math.pi / 16 * mu * N * a
    th = np.linspace(0.0, 5 * Mmax / p["k_t"], 501)
    res = cl.drive_contact(np.full(th.size, d), np.zeros(th.size), th, **p, friction=mu)
    M = res["twist_moment"]
    assert M[-1] == pytest.approx(Mmax, rel=1e-12)
    assert M[1] == pytest.approx(p["k_t"] * th[1], rel=1e-12)
    assert res["slipping"][-1] and not res["slipping"][1]


def test_unloading_rescale_and_opening():
    """Normal load cycled N -> N/2 -> N at a locked tangential displacement: the history force
    follows a(F_N) down, K_S(N/2)/K_S(N) = 2^(-1/3), and stays there on reloading (LAMMPS'
    mindlin_rescale/force recurrence); the stored energy lost, U (1 - 2^(-2/3)), is booked as
    dissipation (nothing is created). Opening (overlap <= 0) removes every force and the history;
    re-closing starts from zero (force = K_S x the displacement after re-closure)."""
    N = 2.0
    p = _pair_constants(N)
    A = p["hertz_A"]
    dN = (N / A) ** (2 / 3)
    dh = (N / 2 / A) ** (2 / 3)
    x0 = 1e-8
    over = np.array([dN, dN, dh, dN, -1e-7, dN, dN])
    tang = np.array([0.0, x0, x0, x0, x0, x0, 2 * x0])
    res = cl.drive_contact(over, tang, **p, contact_law="mindlin")
    S = res["tangential_force"][:, 0]
    K = p["k_s"]
    assert S[1] == pytest.approx(K * x0, rel=1e-12)
    assert S[2] == pytest.approx(K * x0 * 2 ** (-1 / 3), rel=1e-12)
    assert S[3] == pytest.approx(S[2], rel=1e-12)
    U1 = 0.5 * (K * x0) ** 2 / K
    assert res["dissipated"][3] == pytest.approx(U1 * (1 - 2 ** (-2 / 3)), rel=1e-9)
    assert S[4] == 0.0 and res["normal_force"][4] == 0.0 and res["twist_moment"][4] == 0.0
    assert S[5] == 0.0  # re-closed at the same tangential displacement: no history left
    assert S[6] == pytest.approx(K * x0, rel=1e-12)
    assert np.all(np.diff(res["dissipated"]) >= -1e-25)


# ---------------------------------------------------------------------------------------------
# the time-domain kernel
# ---------------------------------------------------------------------------------------------
def test_law_kernel_reproduces_the_linear_tangential_model():
    """The contact-law kernel run with the linear-tangential law (kernel="law") integrates the
    same equations as today's CSR kernel built from the lattice element matrices: Gamma
    structure (sagittal DOFs) at delta/delta0 = 0.5 (contacts open), and a chain on a substrate
    driven along z (full 6 DOF, torsion and rotations everywhere): equal to 1e-9 (round-off
    through different summation orders), energies too."""
    g, d0 = _gamma()
    cases = [(g, dr.Haversine(6e3, 0.5 * d0), "x"),
             (st.hertz_chain(6, R, E, NU, RHO, 1.0, F=5.0, E_substrate=E2, nu_substrate=NU2), dr.GaussianBurst(5e3, 4, 2e-8), "z")]
    for net, drive, direction in cases:
        kw = dict(duration=1.5e-3, dt=4e-7, record_every=10, model="nonlinear", damping_tau=2e-3,
                  drive_direction=direction)
        a = td.simulate(net, drive, kernel="law", **kw)
        b = td.simulate(net, drive, **kw)
        assert a.summary["kernel"] == "law_verlet" and b.summary["kernel"] == "verlet"
        x, y = a.dataset.displacement.values, b.dataset.displacement.values
        assert np.abs(x - y).max() <= 1e-9 * np.abs(y).max()
        np.testing.assert_allclose(a.dataset.energy.values, b.dataset.energy.values, rtol=1e-9, atol=1e-9 * b.dataset.energy.values.max())
        assert abs(a.summary["contact_dissipation"]) <= 1e-9 * b.dataset.energy.values.max()


def test_small_amplitude_limit_is_the_linear_tangential_model():
    """As delta/delta0 -> 0 the Mindlin-Coulomb law tends to the linear-tangential one: nothing
    slips, K_S and K_T deviate from their static values by O(delta/delta0), so the trajectory
    difference is first order in the amplitude (10x smaller amplitude -> 7-13x smaller
    difference) with an O(1) coefficient (< 2 delta/delta0)."""
    g, d0 = _gamma(friction=0.3)
    diffs = []
    for ratio in (1e-3, 1e-4):
        drive = dr.GaussianBurst(6e3, 4, ratio * d0)
        kw = dict(duration=2e-3, dt=5e-7, record_every=10, model="nonlinear", damping_tau=2.4e-3)
        lin = td.simulate(g, drive, **kw)
        mc = td.simulate(g, drive, contact_law="mindlin-coulomb", **kw)
        assert mc.summary["contacts_slipped"] == 0 and mc.summary["contacts_opened"] == 0
        u, w = lin.dataset.velocity.values, mc.dataset.velocity.values
        diffs.append(np.abs(u - w).max() / np.abs(u).max())
    assert 7 < diffs[0] / diffs[1] < 13, diffs
    assert diffs[1] < 2 * 1e-4


def _bead_on_substrate(N, mu, F_load_substrate=None):
    m, I = st.ball_mass_inertia(R, RHO)
    kn = float(hm.normal_stiffness(N, R, E, NU, np.inf, E2, NU2))
    ks = float(hm.shear_stiffness(N, R, E, NU, np.inf, E2, NU2))
    kt = float(hm.torsion_stiffness(N, R, E, NU, np.inf, E2, NU2))
    A = float(hm.hertz_coefficient(R, E, NU, np.inf, E2, NU2))
    c = Contact(0, SUBSTRATE, np.array([0.0, -1.0, 0.0]), kn, ks, kt, N, A, friction=mu)
    return Network((Bead(np.zeros(3), R, m, I),), (c,)), m, I


@pytest.mark.parametrize("dofs", ["auto", "full"])  # the reduced (sagittal) and the all-6-DOF kernel paths
def test_bead_sliding_into_rolling_on_the_substrate(dofs):
    """A bead pressed on the substrate by its magnet (N = 5 N) is launched sliding at v0 = 1 m/s
    without spin. Rigid-body closed form with Coulomb friction: v(t) = v0 - mu N t / m while the
    contact point slips, spin-up mu N R / I; slipping stops at t* = 2 m v0 / (7 mu N) (I = 2/5 m
    R^2), then the bead rolls at 5/7 v0, and friction has dissipated m v0^2 / 7. Checked: v at
    t*/2 (rtol 3e-3: the tangential spring takes ~0.1 ms to build up the Coulomb force), the mean
    rolling speed after t* (rtol 1e-3; the elastic stick oscillation averages out), the onset of
    rolling (contact point speed < 2 % of v0 from 1.05 t* on), the dissipated energy (rtol 5e-3)
    and the energy balance (E + D = E0 within 1e-3 of E0)."""
    N, mu, v0 = 5.0, 0.2, 1.0
    net, m, I = _bead_on_substrate(N, mu)
    ts = 2 * m * v0 / (7 * mu * N)
    v_init = np.array([v0, 0.0, 0.0]) if dofs == "auto" else np.array([v0, 0.0, 0.0, 0.0, 0.0, 0.0])
    res = td.simulate(net, None, duration=3 * ts, dt=2e-7, model="nonlinear", driver=FREE, v0=v_init,
                      contact_law="mindlin-coulomb", record_every=10, dofs=dofs)
    assert res.summary["dofs"] == ("sagittal" if dofs == "auto" else "full")
    vel = res.dataset.velocity.values[:, 0, :]
    if dofs == "full":  # (ux, uy, uz, phix, phiy, phiz) -> the sagittal (ux, uy, phiz) of the reduced run
        vel = vel[:, [0, 1, 5]]
    t = res.dataset.time.values
    vx, wz = vel[:, 0], vel[:, 2]
    assert np.interp(ts / 2, t, vx) == pytest.approx(v0 - mu * N * ts / (2 * m), rel=3e-3)
    after = t > 1.05 * ts
    assert vx[after].mean() == pytest.approx(5 / 7 * v0, rel=1e-3)
    vcp = vx + R * wz  # contact-point speed (omega_z x r, r = -R e_y)
    assert np.abs(vcp[after]).max() < 0.02 * v0
    E0 = 0.5 * m * v0**2
    D = res.dataset.contact_dissipation.values
    assert D[-1] == pytest.approx(m * v0**2 / 7, rel=5e-3)
    E = res.dataset.energy.values
    assert np.abs(E + D - E0).max() < 1e-3 * E0
    # rolling without slip from the start: nothing happens (no rolling resistance is modelled)
    roll = td.simulate(net, None, duration=ts, dt=2e-7, model="nonlinear", driver=FREE,
                       v0=np.array([v0, 0.0, -v0 / R]), contact_law="mindlin-coulomb", record_every=10)
    vr = roll.dataset.velocity.values[:, 0, :]
    assert np.abs(vr[:, 0] - v0).max() < 1e-9 * v0 and roll.summary["contact_dissipation"] < 1e-12 * E0


def test_oblique_impact_with_opening_gross_sliding():
    """Two beads collide obliquely (relative normal speed v_n, tangential contact-point speed v_t)
    and separate (lossless Hertz normal law, contact opening). In gross sliding (v_t > 7 mu v_n)
    the tangential impulse is mu times the normal impulse 2 (m/2) v_n, so the rigid-body closed
    form gives the tangential restitution e_t = v_t'/v_t = 1 - 7 mu v_n / v_t (1/m_t = 2 (1/m +
    R^2/I) = 7/m) and e_n = 1. Checked to 2e-3 (the tangential spring's build-up at first touch),
    the separated pair carries no contact force (exactly constant spin and tangential speed in
    flight), and the energy balance E + D = E0 (1e-4). The no-slip "mindlin" law: e_n = 1, the
    energy balance holds and the contact dissipation is >= 0 (the unloading rescale loses the
    stored tangential energy instead of creating any)."""
    F0 = 1e-3  # weak magnet pull: the pair flies apart after the impact
    m, I = st.ball_mass_inertia(R, RHO)
    vn, vt, mu = 0.1, 0.3, 0.1
    for law in ("mindlin-coulomb", "mindlin"):
        net = st.hertz_chain(2, R, E, NU, RHO, F0, friction=mu)
        c = net.contacts[0]
        d0 = (c.load / c.hertz_A) ** (2 / 3)
        gap = 20 * d0
        # sagittal DOFs (ux, uy, phiz) per bead; start separated, approaching
        q0 = np.array([-gap, 0.0, 0.0, gap, 0.0, 0.0])
        v0 = np.array([vn / 2, vt / 2, 0.0, -vn / 2, -vt / 2, 0.0])
        res = td.simulate(net, None, duration=4e-4, dt=1e-8, model="nonlinear", driver=FREE, q0=q0, v0=v0,
                          drive_direction="y", contact_law=law, record_every=10)
        assert res.summary["dofs"] == "sagittal"
        q = res.dataset.displacement.values
        v = res.dataset.velocity.values
        xi = q[:, 0, 0] - q[:, 1, 0]
        closed = d0 + xi > 0
        assert closed.any() and not closed[-1] and not closed[0]
        vrel_n = lambda k: v[k, 0, 0] - v[k, 1, 0]  # noqa: E731 approach speed
        vrel_t = lambda k: (v[k, 1, 1] - v[k, 0, 1]) - R * (v[k, 0, 2] + v[k, 1, 2])  # noqa: E731
        first = int(np.argmax(closed))
        last = closed.size - 1 - int(np.argmax(closed[::-1]))
        before, after = first - 1, last + 1
        # in flight nothing tangential changes
        assert np.abs(v[after:, :, 2] - v[after, :, 2]).max() <= 1e-12 * vt / R
        assert np.abs(v[after:, :, 1] - v[after, :, 1]).max() <= 1e-12 * vt
        en = -vrel_n(after) / vrel_n(before)
        assert en == pytest.approx(1.0, abs=2e-3)
        et = vrel_t(after) / vrel_t(before)
        E0 = res.dataset.energy.values[0]
        D = res.dataset.contact_dissipation.values
        assert np.abs(res.dataset.energy.values + D - E0).max() < 1e-4 * E0
        assert D[-1] >= -1e-12 * E0
        if law == "mindlin-coulomb":
            assert et == pytest.approx(1 - 7 * mu * abs(vrel_n(before) / vrel_t(before)), abs=2e-3)
            assert res.summary["contacts_slipped"] == 1 and res.summary["contacts_opened"] == 1


def test_contact_law_bad_input_is_rejected_before_work():
    g, d0 = _gamma(friction=None)
    drive = dr.Haversine(6e3, 0.1 * d0)
    kw = dict(duration=1e-4, model="nonlinear")
    with pytest.raises(ValueError, match="contact_law = 'coulomb'.*linear-tangential, mindlin, mindlin-coulomb"):
        td.simulate(g, drive, contact_law="coulomb", **kw)
    for integ in ("rk4", "exact", "dop853", "verlet4"):
        with pytest.raises(ValueError, match=f"integrator = '{integ}' cannot integrate"):
            td.simulate(g, drive, contact_law="mindlin", integrator=integ, **kw)
    with pytest.raises(ValueError, match="model = 'nonlinear'"):
        td.simulate(g, drive, contact_law="mindlin", duration=1e-4, model="linear")
    with pytest.raises(ValueError, match="friction.*no Coulomb coefficient"):
        td.simulate(g, drive, contact_law="mindlin-coulomb", **kw)
    with pytest.raises(ValueError, match="friction = -0.1"):
        td.simulate(g, drive, contact_law="mindlin-coulomb", friction=-0.1, **kw)
    with pytest.raises(ValueError, match="friction: expected a scalar or 8 values"):
        td.simulate(g, drive, contact_law="mindlin-coulomb", friction=[0.1, 0.2], **kw)
    with pytest.raises(ValueError, match="friction = -1"):
        Contact(0, SUBSTRATE, np.array([0.0, -1.0, 0.0]), 1.0, 1.0, 1.0, friction=-1.0)
    for kern in ("chain", "generic"):
        with pytest.raises(ValueError, match=f"kernel = '{kern}' cannot carry"):
            td.simulate(g, drive, contact_law="mindlin", kernel=kern, **kw)
    # per-contact coefficients (bead-bead and bead-substrate may differ), and the Contact's own
    net = st.hertz_chain(4, R, E, NU, RHO, 1.0, F=5.0, friction=0.15, substrate_friction=0.3)
    res = td.simulate(net, dr.Haversine(6e3, 1e-9), duration=1e-4, model="nonlinear", drive_direction="y",
                      contact_law="mindlin-coulomb")
    assert res.summary["friction"] == {"min": 0.15, "max": 0.3}
    # the longitudinal chain has no tangential DOFs: the law is the Hertz model there, exactly
    chain = st.hertz_chain(10, R, E, NU, RHO, 1.0)
    a = td.simulate(chain, dr.Haversine(20e3, 1e-7), duration=5e-4, model="nonlinear", contact_law="mindlin")
    b = td.simulate(chain, dr.Haversine(20e3, 1e-7), duration=5e-4, model="nonlinear")
    assert a.summary["kernel"] == "chain_verlet" and "longitudinal" in a.summary["contact_law_effective"]
    np.testing.assert_array_equal(a.dataset.displacement.values, b.dataset.displacement.values)

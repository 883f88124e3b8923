"""The field-stage API (magnetics.solve, magnetics.accuracy): tolerance in, error bars out.

Independent references: closed-form Richardson sequences; the dipole-limit force on a small
sphere F = (2 pi a^3/mu0) (mu-1)/(mu+2) d|B|^2/dy with magpylib's field of the magnet; zero force
in a uniform field (symmetry); the converged axisymmetric bead-on-magnet force 4.6955 N found
independently by two codes (scikit-fem here and NGSolve, see docs/magnetics_forces.md).
All cases are axisymmetric (well under a second each).
"""
import math
import pickle

import numpy as np
import pytest

from magnetics.accuracy import Accuracy, Estimate, NotConvergedError, richardson
from magnetics.bh import builtin_bh
from magnetics.fem import MU0, PermanentMagnet, SoftMagnetic
from magnetics.forces import ForceNotConvergedError
from magnetics.solve import FieldModel, ForceTable, probe_field, solve_forces
from meshes.geometry import Cylinder, Sphere

B1 = 1.32


def magnet(mu_r=1.05):
    return Cylinder("m0", (0.0, -5e-3, 0.0), (0.0, 1.0, 0.0), 4e-3, 10e-3), PermanentMagnet((0.0, B1, 0.0), mu_r)


# ----------------------------------------------------------------------------- accuracy machinery
def test_richardson_recovers_order_and_error_of_a_power_law():
    """Q(N) = 2 + 3 h^1.5 with h = N^(-1/2): the observed order is 1.5 and the extrapolated value
    2 to round-off; the error bar (1.25 x the extrapolated error, at least the last change) covers
    the true error of the finest level."""
    Ns = [1000, 4000, 16000]
    seq = [(n, 2.0 + 3.0 * n ** -0.75) for n in Ns]
    e = richardson(seq, dim=2, assumed_order=2.0, tolerance=0.01)
    assert e.order == pytest.approx(1.5, rel=1e-4)
    assert e.extrapolated == pytest.approx(2.0, abs=1e-9)
    true_err = abs(seq[-1][1] - 2.0)
    assert true_err <= e.error <= 2.5 * true_err
    assert e.converged == (e.error <= 0.01 * abs(e.value))


def test_richardson_two_levels_assumes_order_and_says_so():
    e = richardson([(1000, 1.1), (8000, 1.025)], dim=3, assumed_order=2.0, tolerance=0.01)
    assert "assumed order 2" in e.method and e.order is None
    # h halves: extrapolated 1.025 - 0.075/3 = 1.0
    assert e.extrapolated == pytest.approx(1.0)
    assert e.error == pytest.approx(2.0 * 0.075)  # two-level safety factor 2, at least the last change


def test_richardson_floor_accepts_a_quantity_that_vanishes():
    e = richardson([(1000, 3e-9), (4000, -1e-9)], dim=2, assumed_order=2.0, tolerance=0.01, floor=1e-6)
    assert e.converged and e.error < 1e-6


def test_richardson_refuses_changes_that_do_not_shrink():
    """Q = 10 + 0.5 ln(1/h): the contact force of two touching linear permeable bodies grows like
    this (docs/magnetics_forces.md, section 4). Every refinement adds the same 0.5 ln(1.5), so the
    sequence has no limit; the old fallback accepted it at 5 % on the size of the last change
    (2 % of the value). The geometric tail of non-shrinking changes is (near) infinite."""
    Ns = [1000, 2250, 5062]  # h ratio 1.5 per level in 2D
    seq = [(n, 10.0 + 0.5 * math.log(n ** 0.5)) for n in Ns]
    e = richardson(seq, dim=2, assumed_order=2.0, tolerance=0.05)
    assert not e.converged and e.error > e.value  # (the changes shrink by 0.99995 only: round-off of N)
    # changes far below the tolerance that do not shrink are noise, not divergence
    noise = richardson([(1000, 1.0), (2250, 1.0 + 1e-6), (5062, 1.0 + 2.5e-6)], dim=2, assumed_order=2.0, tolerance=0.01)
    assert noise.converged and "outside" in noise.method and noise.error < 1e-4
    # a fast-converging sequence (observed order above the range) still passes
    fast = richardson([(1000, 1.0), (2250, 1.001), (5062, 1.001 + 1e-9)], dim=2, assumed_order=2.0, tolerance=0.01)
    assert fast.converged and fast.error < 0.002


def test_linear_beads_in_point_contact_have_no_converged_force():
    """Magnet / linear mu_r = 700 bead / linear bead stack, touching: the bead-bead contact load
    grows as the contact elements shrink (once refined to 1.2 M DOFs and reported as a "converged"
    10.77 +- 0.07 N). It is refused before any meshing, naming the quantity and the cause; with
    accept_unconverged the numbers come back marked (infinite error bar)."""
    import time

    R = 15.875e-3 / 2
    m, pm = magnet()
    bodies = [m, Sphere("b0", (0.0, R, 0.0), 2 * R), Sphere("b1", (0.0, 3 * R, 0.0), 2 * R)]
    mats = {"m0": pm, "b0": SoftMagnetic(700.0), "b1": SoftMagnetic(700.0)}
    t = time.perf_counter()
    with pytest.raises(NotConvergedError, match="no mesh-converged value") as ei:
        solve_forces(bodies, mats, contacts=[(0, 1)])
    assert time.perf_counter() - t < 0.5  # refused before meshing
    assert ei.value.quantity == "F0 of contact (0, 1)" and "'b0' and 'b1'" in str(ei.value)
    ft = solve_forces(bodies, mats, contacts=[(0, 1)],
                      accuracy=Accuracy(tolerance=0.05, max_dofs=3000, accept_unconverged=True))
    F0 = ft.contacts[0].F0
    assert not F0.converged and F0.error == math.inf and "unverified" in str(F0)
    # refining further cannot help such a number: two levels, not the whole budget (a planar copy of
    # this stack had once refined for 200 s to the default budget)
    ft = solve_forces(bodies, mats, contacts=[(0, 1)], accuracy=Accuracy(tolerance=0.05, accept_unconverged=True))
    assert len(ft.levels) == 2 and ft.contacts[0].F0.error == math.inf
    # the same stack with the saturating curve is not refused (test_stack_F0_is_checked_against_its_own_size)


def test_single_level_has_no_estimate():
    e = richardson([(1000, 1.0)], dim=2, assumed_order=2.0, tolerance=0.01)
    assert e.error == math.inf and not e.converged


@pytest.mark.parametrize("kw, word", [
    ({"tolerance": 0.0}, "tolerance"), ({"tolerance": 1.5}, "tolerance"), ({"tolerance": "1%"}, "tolerance"),
    ({"field_tolerance": -1}, "field_tolerance"), ({"max_dofs": 0}, "max_dofs"), ({"max_dofs": 2.5}, "max_dofs"),
    ({"max_seconds": float("nan")}, "max_seconds"), ({"accept_unconverged": 1}, "accept_unconverged")])
def test_accuracy_validation_names_the_parameter(kw, word):
    with pytest.raises(ValueError, match=word):
        Accuracy(**kw)


def test_accuracy_defaults():
    a = Accuracy()
    assert a.tolerance == 0.01
    assert a.field_tolerance_for("axisym") == 0.005 and a.field_tolerance_for("planar") == 0.005
    assert a.field_tolerance_for("3d") == 0.02


@pytest.mark.parametrize("kw, word", [
    ({"dimension": "2d"}, "dimension"), ({"order": 5}, "order"), ({"order": 0, "dimension": "3d"}, "order"),
    ({"resolution": -1}, "resolution"), ({"boundary": "open"}, "boundary"), ({"depth": 0.01}, "depth"),
    ({"symmetry": ("w",)}, "symmetry"), ({"symmetry": "half"}, "symmetry"), ({"refine": 1.0}, "refine"),
    ({"outer_radius": 0}, "outer_radius")])
def test_field_model_validation_names_the_parameter(kw, word):
    with pytest.raises(ValueError, match=word):
        FieldModel(**kw)


def test_bad_arguments_fail_before_meshing():
    m, pm = magnet()
    bead = Sphere("b0", (0.0, 4e-3, 0.0), 8e-3)
    mats = {"m0": pm, "b0": SoftMagnetic(700.0)}
    with pytest.raises(ValueError, match="materials"):
        solve_forces([m, bead], {"m0": pm})
    with pytest.raises(ValueError, match="method"):
        solve_forces([m, bead], mats, method="virtual")
    with pytest.raises(ValueError, match="contacts"):
        solve_forces([m, bead], mats, contacts=[(0, 1)])
    with pytest.raises(ValueError, match="bead_masses"):
        solve_forces([m, bead], mats, bead_masses=[1.0, 2.0])
    with pytest.raises(ValueError, match="support_normal"):
        solve_forces([m, bead], mats, support_normal=(0, 0, 0))
    with pytest.raises(ValueError, match="forces_of"):
        solve_forces([m, bead], mats, forces_of=["nosuch"])
    with pytest.raises(ValueError, match="points"):
        probe_field([m], {"m0": pm}, np.zeros((2, 2)))


def test_force_not_converged_error_is_the_general_one():
    assert issubclass(ForceNotConvergedError, NotConvergedError)
    assert issubclass(NotConvergedError, ArithmeticError)


# ----------------------------------------------------------------------------- regression cases
def test_bead_in_uniform_field_returns_zero_with_an_error_bar():
    """The old refinement check (tolerance x the largest force) refused any answer here because the
    true force is 0; now the absolute floor B0^2/(2 mu0) x pi a^2 x tolerance accepts round-off."""
    a, B0 = 2e-3, 0.1
    ft = solve_forces([Sphere("b0", (0.0, 0.0, 0.0), 2 * a)], {"b0": SoftMagnetic(700.0)}, B_applied=(0.0, B0, 0.0))
    assert ft.converged and ft.model == "axisym"
    F = ft.bodies[0].components[1]
    scale = B0 ** 2 / (2 * MU0) * math.pi * a ** 2
    assert abs(F.value) < 1e-3 * scale and F.error < 0.01 * scale
    assert ft.supports[0].F.converged


def test_small_sphere_above_magnet_gives_the_dipole_force_without_flag():
    """1 mm sphere (mu = 700) with its centre 8 mm above the face of an ideal (mu_r = 1) B1 magnet:
    the dipole-limit force with magpylib's d|B|^2/dy agrees within 1.5 % (the finite-size
    correction is O((a / 8 mm)^2) ~ 0.4 %), and it is converged at the default tolerance with
    the magnet's slowly converging reaction reported but not refused."""
    magpy = pytest.importorskip("magpylib")
    a, y, mu = 0.5e-3, 8e-3, 700.0
    m, pm = magnet(mu_r=1.0)
    ft = solve_forces([m, Sphere("b0", (0.0, y, 0.0), 2 * a)], {"m0": pm, "b0": SoftMagnetic(mu)})
    assert ft.converged
    cyl = magpy.magnet.Cylinder(polarization=(0, 0, B1), dimension=(4e-3, 10e-3), position=(0, 0, -5e-3))
    d = 1e-6
    Bz = lambda z: np.linalg.norm(cyl.getB((0, 0, z)))  # noqa: E731
    dB2 = (Bz(y + d) ** 2 - Bz(y - d) ** 2) / (2 * d)
    F_dip = 2 * math.pi * a ** 3 / MU0 * (mu - 1) / (mu + 2) * dB2
    Fy = ft.bodies[1].components[1]
    print(Fy, F_dip, Fy.value / F_dip - 1)
    assert Fy.value == pytest.approx(F_dip, rel=0.015)
    # converged against max(1 % |F|, floor); the floor 1 % x <|B|^2>/(2 mu0) x pi a^2 is ~2 % of this
    # weak force (small body: F / (B^2 a^2 / 2 mu0) ~ a / distance)
    assert Fy.converged and Fy.error <= Fy.tolerance < 0.03 * abs(Fy.value)


def test_stack_F0_is_checked_against_its_own_size():
    """Magnet / 440C bead / 440C bead stack (F ~ 6 N on the lower bead, F0 ~ 0.56 N at the
    bead-bead contact, docs/magnetics_forces.md section 4). The old check allowed F0 to move by
    tolerance x 6 N (~11 % of F0); now F0's own tolerance is 1 % of F0."""
    R = 15.875e-3 / 2
    m, pm = magnet(mu_r=1.05)
    law = builtin_bh("440C")
    bodies = [m, Sphere("b0", (0.0, R, 0.0), 2 * R), Sphere("b1", (0.0, 3 * R, 0.0), 2 * R)]
    mats = {"m0": PermanentMagnet((0.0, B1, 0.0), 1.0), "b0": SoftMagnetic(law), "b1": SoftMagnetic(law)}
    ft = solve_forces(bodies, mats, contacts=[(0, 1)], accuracy=Accuracy(tolerance=0.01, accept_unconverged=True))
    F0 = ft.contacts[0].F0
    F = ft.supports[0].F
    assert 0.5 < F0.value < 0.62 and F.value > 4.0
    assert F0.tolerance <= 0.011 * F0.value  # its own size (plus a floor far below it)
    assert F0.converged, F0
    assert F0.error < 0.01 * F0.value


def test_bead_on_magnet_force_and_error_bar_against_the_converged_value():
    """8 mm bead (mu = 700) touching the 4 x 10 mm B1 magnet: converged 4.6955 N (two codes).
    At 1 % the reported value is within its error bar of the reference and the bar is < 1 %."""
    m, pm = magnet()
    ft = solve_forces([m, Sphere("b0", (0.0, 4e-3, 0.0), 8e-3)], {"m0": pm, "b0": SoftMagnetic(700.0)})
    F = ft.supports[0].F
    assert F.converged and F.error < 0.01 * F.value
    assert abs(F.value - 4.6955) <= F.error
    assert ft.unit == "N" and ft.dofs > 0 and len(ft.levels) >= 2
    assert set(ft.timings) >= {"mesh", "solve", "forces", "total", "levels"}
    # picklable for the stage cache, without the (large) field solution
    assert ft.solution is not None
    ft2 = pickle.loads(pickle.dumps(ft))
    assert isinstance(ft2, ForceTable) and ft2.solution is None and ft2.supports[0].F == F


def test_not_converged_names_quantity_values_and_budget_no_contact_hint():
    """Budget too small: the error names the quantity and its last two values; the linear-mu_r
    contact hint appears only when a linear bead touches something (here it does not)."""
    m, pm = magnet()
    bodies = [m, Sphere("b0", (0.0, 3e-3, 0.0), 2e-3)]
    with pytest.raises(NotConvergedError) as ei:
        solve_forces(bodies, {"m0": pm, "b0": SoftMagnetic(700.0)},
                     accuracy=Accuracy(tolerance=1e-5, max_dofs=30000))
    msg = str(ei.value)
    assert "bead 0" in msg and "->" in msg and "max_dofs" in msg and "mu_r" not in msg
    assert len(ei.value.values) == 2 and ei.value.error > ei.value.tolerance


def test_max_dofs_holds_for_the_second_level_too():
    """max_dofs is the user's limit for every level: when already the next level would exceed it,
    the one level solved is reported as unverifiable and the message says how to proceed (a 3D
    probe run once built a 3.3 M-DOF second level past a 1.5 M budget, 12 GB)."""
    m, pm = magnet()
    bodies = [m, Sphere("b0", (0.0, 3e-3, 0.0), 2e-3)]
    with pytest.raises(NotConvergedError) as ei:
        solve_forces(bodies, {"m0": pm, "b0": SoftMagnetic(700.0)}, accuracy=Accuracy(tolerance=1e-5, max_dofs=6000))
    msg = str(ei.value)
    assert "the only level gives" in msg and "single level" in msg and "lower model.resolution" in msg
    ft = solve_forces(bodies, {"m0": pm, "b0": SoftMagnetic(700.0)},
                      accuracy=Accuracy(tolerance=1e-5, max_dofs=6000, accept_unconverged=True))
    assert len(ft.levels) == 1 and not ft.supports[0].F.converged


def test_not_converged_hint_when_a_linear_bead_touches():
    m, pm = magnet()
    with pytest.raises(NotConvergedError, match="linear mu_r"):
        solve_forces([m, Sphere("b0", (0.0, 4e-3, 0.0), 8e-3)], {"m0": pm, "b0": SoftMagnetic(700.0)},
                     accuracy=Accuracy(tolerance=1e-6, max_dofs=8000))


def test_accept_unconverged_flags_numbers():
    m, pm = magnet()
    ft = solve_forces([m, Sphere("b0", (0.0, 4e-3, 0.0), 8e-3)], {"m0": pm, "b0": SoftMagnetic(700.0)},
                      accuracy=Accuracy(tolerance=1e-6, max_dofs=8000, accept_unconverged=True))
    assert not ft.converged and not ft.supports[0].F.converged
    assert "unverified" in str(ft.supports[0].F)


def test_planar_depth_turns_forces_per_metre_into_newtons():
    from meshes.geometry import Rectangle

    rect = Rectangle("m0", (0.0, -5e-3), (4e-3, 10e-3))
    bead = Sphere("b0", (0.0, 3e-3, 0.0), 4e-3)
    mats = {"m0": PermanentMagnet((0.0, B1, 0.0)), "b0": SoftMagnetic(700.0)}
    acc = Accuracy(tolerance=0.05, accept_unconverged=True)
    f_m = solve_forces([rect, bead], mats, model=FieldModel(resolution=0.7), accuracy=acc)
    f_n = solve_forces([rect, bead], mats, model=FieldModel(dimension="planar", depth=0.01, resolution=0.7),
                       accuracy=acc)
    assert f_m.unit == "N/m" and f_n.unit == "N"
    assert f_n.supports[0].F.value == pytest.approx(0.01 * f_m.supports[0].F.value, rel=1e-9)


def test_probe_field_meets_its_default_target_against_magpylib():
    """6 x 3 mm cylinder magnet (ideal, mu_r = 1), 8 probes 1 mm outside the rim and above the face:
    the default axisymmetric field tolerance is 0.5 %; the achieved error against magpylib must be
    within it (the old `magran field` default was 1.5 % off there)."""
    magpy = pytest.importorskip("magpylib")
    m = Cylinder("m0", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 6e-3, 3e-3)
    pm = PermanentMagnet((0.0, B1, 0.0), 1.0)
    ang = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    P = np.column_stack([4e-3 * np.cos(ang), np.linspace(-2.5e-3, 2.5e-3, 8), 4e-3 * np.sin(ang)])
    B, err, ok = probe_field([m], {"m0": pm}, P)
    cyl = magpy.magnet.Cylinder(polarization=(0, 0, B1), dimension=(6e-3, 3e-3))
    Bref = cyl.getB(P[:, [0, 2, 1]])  # magpylib's axis is z; |B| is invariant under the y <-> z swap
    rel = np.abs(np.linalg.norm(B, axis=1) / np.linalg.norm(Bref, axis=1) - 1)
    assert ok
    assert np.max(rel) < 0.005, rel
    assert np.all(err >= 0)


def test_3d_probes_verified_to_their_default_target_against_magpylib():
    """The same magnet in 3D (one-eighth model, ball means of B, see docs/magnetics_solve.md):
    the default 3D field tolerance is 2 %; it must be verified (it never was with point values)
    and met against magpylib. Measured: worst error 0.27 % over 60 probes (benchmarks/peer_fem.py)."""
    magpy = pytest.importorskip("magpylib")
    m = Cylinder("m0", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 6e-3, 3e-3)
    ang = np.linspace(0.0, 2 * np.pi, 8, endpoint=False)
    P = np.column_stack([4e-3 * np.cos(ang), np.linspace(-2.5e-3, 2.5e-3, 8), 4e-3 * np.sin(ang)])
    fp = probe_field([m], {"m0": PermanentMagnet((0.0, B1, 0.0), 1.0)}, P, model=FieldModel(dimension="3d"))
    Bref = magpy.magnet.Cylinder(polarization=(0, 0, B1), dimension=(6e-3, 3e-3)).getB(P[:, [0, 2, 1]])
    rel = np.abs(np.linalg.norm(fp.B, axis=1) / np.linalg.norm(Bref, axis=1) - 1)
    assert fp.converged and len(fp.levels) == 2
    assert np.max(rel) < 0.02, rel
    assert np.all(fp.error <= 0.02 * np.linalg.norm(fp.B, axis=1))


def test_ball_mean_of_a_harmonic_field_is_its_centre_value():
    """Mean-value property (the basis of FieldSolution.B_mean): the quadrature reproduces the
    centre value of harmonic polynomials (here the field of a quadratic and a cubic potential)
    to round-off, and the mean of |x|^2 over the unit ball, 3/5."""
    from magnetics.fem import ball_quadrature

    Q, W = ball_quadrature()
    assert W.sum() == pytest.approx(1.0, abs=1e-13)
    assert np.sum(W * np.sum(Q ** 2, axis=1)) == pytest.approx(0.6, rel=1e-12)
    c, rho = np.array([0.3, -0.2, 0.5]), 0.25
    X = c + rho * Q
    # grad of x^2 - y^2 + x y z (harmonic): (2x + yz, -2y + xz, xy), each component harmonic
    field = np.column_stack([2 * X[:, 0] + X[:, 1] * X[:, 2], -2 * X[:, 1] + X[:, 0] * X[:, 2], X[:, 0] * X[:, 1]])
    centre = np.array([2 * c[0] + c[1] * c[2], -2 * c[1] + c[0] * c[2], c[0] * c[1]])
    assert np.allclose(W @ field, centre, atol=1e-12)


def test_newton_from_the_coarser_level_gives_the_same_field_in_fewer_steps():
    """solve_field(initial=coarser solution): Newton starts from a linear solve with the coarse
    secant permeability. Same discrete solution (to the Newton tolerance), fewer steps. Axisym
    stack magnet / 440C bead (the saturating curve)."""
    from meshes.builders import build_mesh
    from magnetics.fem import solve_field

    R = 15.875e-3 / 2
    m, _ = magnet()
    bodies = [m, Sphere("b0", (0.0, R, 0.0), 2 * R)]
    mats = {"m0": PermanentMagnet((0.0, B1, 0.0), 1.05), "b0": SoftMagnetic(builtin_bh("440C"))}
    coarse = solve_field(build_mesh(bodies, "axisym", resolution=0.7, kelvin=True, curved=True), mats)
    fine_mesh = build_mesh(bodies, "axisym", resolution=1.4, kelvin=True, curved=True)
    cold = solve_field(fine_mesh, mats, nonlinear_tol=1e-9)
    warm = solve_field(fine_mesh, mats, nonlinear_tol=1e-9, initial=coarse)
    assert warm.info["nonlinear_iterations"] < cold.info["nonlinear_iterations"]
    assert np.max(np.abs(warm.potential - cold.potential)) <= 1e-6 * np.max(np.abs(cold.potential))


def test_reduced_newton_equals_the_full_reference():
    """The reduced Newton (fixed part assembled once, nonlinear elements re-assembled by NumPy,
    inexact solves) converges to the same solution as the reference full re-assembly: the
    nonlinear residual tolerance 1e-8 bounds the difference of the forces to ~1e-7 relative."""
    from magnetics.fem import solve_field
    from magnetics.forces import body_force, view_from_solution
    from meshes.builders import build_mesh

    R = 15.875e-3 / 2
    m, _ = magnet()
    law = builtin_bh("440C")
    bodies = [m, Sphere("b0", (0.0, R, 0.0), 2 * R), Sphere("b1", (0.0, 3 * R, 0.0), 2 * R)]
    mats = {"m0": PermanentMagnet((0.0, B1, 0.0)), "b0": SoftMagnetic(law), "b1": SoftMagnetic(law)}
    sm = build_mesh(bodies, "axisym", resolution=0.7, kelvin=True, contact_refinement=32)
    F = []
    for newton in ("reduced", "full"):
        sol = solve_field(sm, mats, newton=newton)
        assert sol.info["residual_nonlinear"] < 1e-8
        F.append(body_force(view_from_solution(sol), ("bead", 1)).force[1])
    assert F[0] == pytest.approx(F[1], rel=1e-6)


# ----------------------------------------------------------------------------- symmetry
def _chain(polarity=-1, dimension_bodies="3d"):
    D = 15.875e-3
    bodies, mats = [], {}
    for i, x in enumerate((-D / 2, D / 2)):
        s = 1 if i == 0 else polarity
        bodies.append(Cylinder(f"m{i}", (x, -5e-3, 0.0), (0.0, 1.0, 0.0), 4e-3, 10e-3))
        mats[f"m{i}"] = PermanentMagnet((0.0, s * 1.37, 0.0), 1.05)
    law = builtin_bh("440C")
    for i, x in enumerate((-D / 2, D / 2)):
        bodies.append(Sphere(f"b{i}", (x, 10e-3, 0.0), D))
        mats[f"b{i}"] = SoftMagnetic(law)
    return bodies, mats


def test_mirror_planes_of_the_free_chain():
    """Alternating magnets: the contact plane x = 0 is antisymmetric (phi = 0), z = 0 symmetric;
    aligned magnets make x = 0 symmetric; y is no plane (magnets below the beads)."""
    from magnetics.symmetry import find_planes

    bodies, mats = _chain(-1)
    planes, why = find_planes(bodies, mats, (0, 0, 0), "3d")
    assert [(p.axis, p.kind) for p in planes] == [("x", "antisymmetric"), ("z", "symmetric")]
    assert "no plane y" in why
    bodies, mats = _chain(+1)
    planes, _ = find_planes(bodies, mats, (0, 0, 0), "3d")
    assert [(p.axis, p.kind) for p in planes] == [("x", "symmetric"), ("z", "symmetric")]


def test_symmetry_request_the_scene_lacks_names_body_and_plane():
    bodies, mats = _chain(-1)
    bodies[0] = Cylinder("m0", (-15.875e-3 / 2, -6e-3, 0.0), (0.0, 1.0, 0.0), 4e-3, 10e-3)
    with pytest.raises(ValueError, match=r"m0.*plane x|plane x.*m0"):
        solve_forces(bodies, mats, contacts=[(0, 1)], model=FieldModel(dimension="3d", symmetry=("x",)))
    with pytest.raises(ValueError, match="plane y"):
        solve_forces(bodies, mats, contacts=[(0, 1)], model=FieldModel(dimension="3d", symmetry=("y",)))


def test_reduced_model_reproduces_the_full_model():
    """Planar free chain (cheap analogue of the 3D one): the half model on the antisymmetric
    plane x = 0 and the full model give the same F0 and F_i within their error bars, and the
    reassembled forces obey the mirror relations exactly (bead 0 = reflection of bead 1)."""
    bodies, mats = _chain(-1)
    acc = Accuracy(tolerance=0.02)
    half = solve_forces(bodies, mats, contacts=[(0, 1)], model=FieldModel(dimension="planar"), accuracy=acc)
    full = solve_forces(bodies, mats, contacts=[(0, 1)], model=FieldModel(dimension="planar", symmetry="none"),
                        accuracy=acc)
    assert [s[0] for s in half.symmetry] == ["x"] and full.symmetry == ()
    assert half.dofs < 0.7 * full.dofs
    for a, b in [(half.contacts[0].F0, full.contacts[0].F0), (half.supports[1].F, full.supports[1].F)]:
        assert abs(a.value - b.value) <= a.error + b.error, (a, b)
    f0, f1 = half.bodies[2].force, half.bodies[3].force
    assert f0[0] == -f1[0] and f0[1] == f1[1]


def test_half_model_equals_the_full_model_on_the_mirrored_mesh():
    """The mirror-plane conditions are exact: the half model of a planar free chain (alternating
    magnets, plane x = 0 antisymmetric, phi = 0 on it) and the full model solved on the half mesh
    reflected across the plane (the same discrete space) give the same potential and element B to
    round-off (measured 5e-14, 2e-13) and the same magnet forces (6e-14). The bead forces differ by
    the force method's own discretisation error (measured 1.1e-4 relative): the volume method's
    virtual displacement g is the discrete harmonic extension of the bead's indicator, which in the
    half model is mirror symmetric about the plane and in the full model vanishes on the mirror bead."""
    import dataclasses

    from skfem import MeshTri

    from magnetics.export import field_cell_data
    from magnetics.fem import solve_field
    from magnetics.forces import body_force, view_from_solution
    from magnetics.solve import _mesh_level
    from magnetics.symmetry import find_planes, fold_body, reassemble_force
    from meshes.geometry import Rectangle

    D, gap = 15.875e-3, 1e-3
    xs = (-(D + gap) / 2, (D + gap) / 2)
    bodies = [Rectangle(f"m{i}", (x, -5e-3), (4e-3, 10e-3)) for i, x in enumerate(xs)]
    bodies += [Sphere(f"b{i}", (x, 10e-3, 0.0), D) for i, x in enumerate(xs)]
    mats = {"m0": PermanentMagnet((0.0, 1.37, 0.0), 1.05), "m1": PermanentMagnet((0.0, -1.37, 0.0), 1.05),
            "b0": SoftMagnetic(700.0), "b1": SoftMagnetic(700.0)}
    planes, _ = find_planes(bodies, mats, np.zeros(3), "planar", ("x",))
    assert [(q.axis, q.kind) for q in planes] == [("x", "antisymmetric")]
    model = FieldModel(dimension="planar", boundary="dirichlet", curved=False, symmetry=("x",))
    half, _ = _mesh_level(bodies, "planar", model, 2, 1.0, planes)
    # reflect the half mesh across x = 0, sharing the nodes on the plane
    p, t = half.mesh.p, half.mesh.t
    off = np.flatnonzero(np.abs(p[0]) > 1e-12 * half.outer_radius)
    image = np.arange(p.shape[1])
    image[off] = p.shape[1] + np.arange(off.size)
    mesh = MeshTri(np.hstack([p, p[:, off] * np.array([[-1.0], [1.0]])]),
                   np.hstack([t, image[t][[0, 2, 1]]]))  # a reflection reverses the orientation
    ne = t.shape[1]
    partner = {"m1": "m0", "b1": "b0", "air": "air"}
    regions = {}
    for name, el in half.regions.items():
        regions.setdefault(name, []).append(el)
        regions.setdefault(partner[name], []).append(el + ne)
    bf = mesh.boundary_facets()
    r = np.linalg.norm(mesh.p[:, mesh.facets[:, bf]].mean(axis=1) - np.asarray(half.center)[:, None], axis=0)
    full = dataclasses.replace(half, mesh=mesh, regions={k: np.concatenate(v) for k, v in regions.items()},
                               boundaries={"outer": bf[r > 0.99 * half.outer_radius]}, planes=(), plane_offsets={},
                               absent=(), bodies=tuple(bodies))
    sol_h = solve_field(half, {n: mats[n] for n in ("m1", "b1")}, order=2, boundary="dirichlet",
                        planes={"x": "antisymmetric"})
    sol_f = solve_field(full, mats, order=2, boundary="dirichlet", planes={})
    n = p.shape[1]  # the vertex values come first in both P2 bases
    assert np.abs(sol_h.potential[:n] - sol_f.potential[:n]).max() < 1e-10 * np.abs(sol_f.potential).max()
    Bh, Bf = field_cell_data(sol_h)["B"], field_cell_data(sol_f)["B"]
    assert np.abs(Bh - Bf[:ne]).max() < 1e-10 * np.abs(Bf).max()
    labels = {"m0": ("magnet", 0), "m1": ("magnet", 1), "b0": ("bead", 0), "b1": ("bead", 1)}
    vh = view_from_solution(sol_h, labels={k: labels[k] for k in ("m1", "b1")})
    vf = view_from_solution(sol_f, labels=labels)
    for body in bodies:
        Ff = body_force(vf, vf.body_labels.index(labels[body.name]), "volume").force
        img, flips, cuts = fold_body(body, list(half.bodies), planes)
        Fh = reassemble_force(body_force(vh, vh.body_labels.index(labels[img]), "volume").force, flips, cuts)
        rel = np.abs(Ff - Fh).max() / np.abs(Ff).max()
        assert rel < (1e-10 if body.name.startswith("m") else 1e-3), (body.name, Ff, Fh)


# ----------------------------------------------------------------------------- periodic cell
def _cell(D=15.875e-3, x_mag=0.0, mag_d=4e-3):
    bead = Sphere("b", (0.0, 10e-3, 0.0), D)
    mag = Cylinder("m", (x_mag, -5e-3, 0.0), (0.0, 1.0, 0.0), mag_d, 10e-3)
    return bead, mag, {"b": SoftMagnetic(builtin_bh("440C")), "m": PermanentMagnet((0.0, 1.37, 0.0), 1.05)}


def test_periodic_cell_bad_input_names_body_and_plane():
    from magnetics.solve import solve_periodic_F0

    D = 15.875e-3
    bead, mag, mats = _cell()
    with pytest.raises(ValueError, match=r"'b' does not touch.*x = 0.0080875"):
        solve_periodic_F0(bead, [mag], mats, pitch=D + 0.3e-3)
    with pytest.raises(ValueError, match=r"'b'.*crosses the cell face"):
        solve_periodic_F0(bead, [mag], mats, pitch=D - 0.3e-3)
    bead2, mag2, mats2 = _cell(mag_d=18e-3)
    with pytest.raises(ValueError, match=r"'m' crosses the cell face x = 0.00793"):
        solve_periodic_F0(bead2, [mag2], mats2, pitch=D)
    bead3, mag3, mats3 = _cell(x_mag=1e-3)
    with pytest.raises(ValueError, match=r"bead-centre plane x = 0"):
        solve_periodic_F0(bead3, [mag3], mats3, pitch=D)
    with pytest.raises(ValueError, match="B_applied"):
        solve_periodic_F0(bead, [mag], mats, pitch=D, B_applied=(0.0, 0.01, 0.0))
    with pytest.raises(ValueError, match="polarity"):
        solve_periodic_F0(bead, [mag], mats, pitch=D, polarity="random")


def test_periodic_cell_load_is_the_plane_stress_and_has_the_right_sign():
    """Planar cell (cheap): the weighted-stress load across the antisymmetric contact plane equals
    the direct facet integral of B_x^2/(2 mu0) over that plane (two discretisations of the same
    integral; tangential B vanishes there) within 2 %, and aligned polarity repels (F0 < 0,
    -int B_t^2 / 2 mu0) while alternating attracts."""
    from skfem import FacetBasis

    from magnetics.fem import solve_field
    from magnetics.forces import boundary_traction, view_from_solution
    from magnetics.solve import solve_periodic_F0
    from meshes.builders import build_mesh

    D = 15.875e-3
    bead, mag, mats = _cell()
    acc = Accuracy(tolerance=0.05, accept_unconverged=True)
    alt = solve_periodic_F0(bead, [mag], mats, pitch=D, model=FieldModel(dimension="planar"), accuracy=acc)
    ali = solve_periodic_F0(bead, [mag], mats, pitch=D, polarity="aligned", model=FieldModel(dimension="planar"),
                            accuracy=acc)
    assert alt.value > 0 > ali.value and alt.unit == "N/m"
    assert "periodic cell (alternating" in alt.method
    nb = Sphere("n", (D, 10e-3, 0.0), D)
    sm = build_mesh([bead, mag, nb], "planar", resolution=2.0, outer_radius=0.054, center=(0, 2.5e-3, 0),
                    contact_refinement=32, planes=(("c", "x", 0.0, 1), ("face", "x", D / 2, -1)))
    sol = solve_field(sm, mats, boundary="dirichlet", planes={"c": "symmetric", "face": "antisymmetric"})
    S = boundary_traction(view_from_solution(sol), sm.boundaries["plane_face"])
    air = np.zeros(sm.mesh.t.shape[1], bool)
    air[sm.regions["air"]] = True
    f = sm.boundaries["plane_face"]
    f = f[air[sm.mesh.f2t[0, f]]]
    fb = FacetBasis(sm.mesh, sol.basis.elem, facets=f, intorder=6)
    Bx = -MU0 * np.asarray(fb.interpolate(sol.potential).grad)[0]
    direct = float(np.sum(Bx ** 2 / (2 * MU0) * fb.dx))
    assert S[0] == pytest.approx(direct, rel=0.02)
    assert S[0] == pytest.approx(alt.value, rel=0.05)


def test_higher_order_triangles_on_curved_geometry_converge_to_the_reference():
    """Axisymmetric 8 mm bead on the B1 magnet with curved (isoparametric) geometry: P2 at
    resolution 1 and P3/P4 at resolution 2 against the converged 4.6955 N of two codes
    (measured -0.097 %, -0.011 %, -0.008 %)."""
    from magnetics.fem import solve_field
    from magnetics.forces import body_force, view_from_solution
    from meshes.builders import build_mesh

    m, pm = magnet()
    bead = Sphere("b0", (0.0, 4e-3, 0.0), 8e-3)
    for order, res, tol in ((2, 1.0, 2e-3), (3, 2.0, 3e-4), (4, 2.0, 3e-4)):
        sm = build_mesh([m, bead], "axisym", resolution=res, kelvin=True, contact_refinement=32, curved=True)
        sol = solve_field(sm, {"m0": pm, "b0": SoftMagnetic(700.0)}, order=order)
        F = -body_force(view_from_solution(sol), ("bead", 0)).force[1]
        assert F == pytest.approx(4.6955, rel=tol), (order, F)


def test_importing_the_field_stage_pulls_no_plotting_or_scheduling_libraries():
    import subprocess
    import sys

    code = ("import sys, magnetics.solve, magnetics.fem, magnetics.forces, magnetics.symmetry, meshes; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'pyvista', 'matplotlib', 'dask', 'pipelines', "
            "'dynamics'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"

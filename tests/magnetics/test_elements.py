"""Cubic and quartic Lagrange tetrahedra (magnetics.elements) against closed-form references."""
import numpy as np
import pytest
from skfem import Basis, BilinearForm, LinearForm, MeshTet1, asm, condense, solve
from skfem.helpers import dot, grad

from magnetics.elements import ElementTetP3, ElementTetP4, is_vertex_sorted, vertex_sorted_mesh

ELEMENTS = [(ElementTetP3, 3, 20), (ElementTetP4, 4, 35)]


@BilinearForm
def laplace(u, v, w):
    return dot(grad(u), grad(v))


@LinearForm
def load(v, w):
    return w.f * v


def _shuffled_cube(n, seed=0):
    """Unit cube, n^3 cells of 6 tetrahedra, each element's vertex order randomly permuted."""
    m = MeshTet1.init_tensor(*(np.linspace(0.0, 1.0, n + 1),) * 3)
    rng = np.random.default_rng(seed)
    t = m.t.copy()
    for e in range(t.shape[1]):
        t[:, e] = t[rng.permutation(4), e]
    return MeshTet1(m.p, t)


@pytest.mark.parametrize("E, k, nb", ELEMENTS)
def test_lagrange_property_partition_of_unity_and_gradients(E, k, nb):
    e = E()
    assert e.doflocs.shape == (nb, 3) and e.maxdeg == k
    # phi_i(x_j) = delta_ij at the lattice nodes
    V = np.array([e.lbasis(e.doflocs.T, i)[0] for i in range(nb)])
    assert np.abs(V - np.eye(nb)).max() < 1e-13
    X = np.random.default_rng(1).dirichlet(np.ones(4), 40)[:, 1:].T  # points inside the reference tet
    s = sum(e.lbasis(X, i)[0] for i in range(nb))
    ds = sum(e.lbasis(X, i)[1] for i in range(nb))
    assert np.abs(s - 1).max() < 1e-13 and np.abs(ds).max() < 1e-12
    # analytic gradients against central differences (truncation ~h^2 * third derivatives ~ 1e-9)
    h = 1e-5
    for i in range(nb):
        _, d = e.lbasis(X, i)
        for c in range(3):
            dx = np.zeros((3, 1))
            dx[c] = h
            fd = (e.lbasis(X + dx, i)[0] - e.lbasis(X - dx, i)[0]) / (2 * h)
            assert np.abs(fd - d[c]).max() < 1e-6


@pytest.mark.parametrize("E, k, nb", ELEMENTS)
def test_interpolation_reproduces_a_degree_k_polynomial(E, k, nb):
    e = E()
    rng = np.random.default_rng(2)
    # arbitrary complete polynomial of degree k in (x, y, z)
    powers = [(a, b, c) for a in range(k + 1) for b in range(k + 1) for c in range(k + 1) if a + b + c <= k]
    coef = rng.normal(size=len(powers))

    def poly(P):
        return sum(cf * P[0] ** a * P[1] ** b * P[2] ** c for cf, (a, b, c) in zip(coef, powers))

    nodal = poly(e.doflocs.T)
    X = rng.dirichlet(np.ones(4), 60)[:, 1:].T
    interp = sum(nodal[i] * e.lbasis(X, i)[0] for i in range(nb))
    assert np.abs(interp - poly(X)).max() < 1e-12 * np.abs(coef).sum()


def test_vertex_sorting_keeps_elements_and_facets():
    m = _shuffled_cube(2)
    assert not is_vertex_sorted(m)
    s = vertex_sorted_mesh(m)
    assert is_vertex_sorted(s) and vertex_sorted_mesh(s) is s
    np.testing.assert_array_equal(np.sort(m.t, axis=0), s.t)  # element e is the same tetrahedron
    np.testing.assert_array_equal(m.facets, s.facets)  # facet numbering unchanged
    np.testing.assert_array_equal(m.edges, s.edges)


def _cubic(P):
    x, y, z = P
    return x ** 3 + 2 * y ** 2 * z - x * y * z + z ** 3 + 0.5 * x * y + 1.0


def _minus_laplacian_cubic(P):
    x, y, z = P
    return -(6 * x + 4 * z + 6 * z)


@pytest.mark.parametrize("E", [ElementTetP3, ElementTetP4])
def test_global_poisson_with_cubic_solution_is_exact(E):
    # conforming (continuous across faces) space containing the cubic => Galerkin solution exact
    m = vertex_sorted_mesh(_shuffled_cube(2))
    b = Basis(m, E(), intorder=2 * E.order)
    A = asm(laplace, b)
    f = asm(load, b, f=_minus_laplacian_cubic(np.asarray(b.global_coordinates())))
    u_ex = _cubic(b.doflocs)
    D = b.get_dofs().all()
    u = solve(*condense(A, f, x=u_ex, D=D))
    assert np.abs(u - u_ex).max() < 1e-10
    # the same space on the UNSORTED mesh is not conforming (edge nodes disagree): not exact
    bu = Basis(_shuffled_cube(2), E(), intorder=2 * E.order)
    Au = asm(laplace, bu)
    fu = asm(load, bu, f=_minus_laplacian_cubic(np.asarray(bu.global_coordinates())))
    uu = solve(*condense(Au, fu, x=_cubic(bu.doflocs), D=bu.get_dofs().all()))
    assert np.abs(uu - _cubic(bu.doflocs)).max() > 1e-4


def _h1_error(n, E):
    """|u - u_h|_{H1} for -lap u = 3 pi^2 u, u = sin(pi x) sin(pi y) sin(pi z) on the unit cube."""
    m = vertex_sorted_mesh(_shuffled_cube(n))
    b = Basis(m, E(), intorder=2 * E.order)

    def u_ex(P):
        return np.sin(np.pi * P[0]) * np.sin(np.pi * P[1]) * np.sin(np.pi * P[2])

    A = asm(laplace, b)
    f = asm(load, b, f=3 * np.pi ** 2 * u_ex(np.asarray(b.global_coordinates())))
    u = solve(*condense(A, f, D=b.get_dofs().all()))
    bq = Basis(m, E(), intorder=min(2 * E.order + 2, 9))
    P = np.asarray(bq.global_coordinates())
    s, c = np.sin(np.pi * P), np.cos(np.pi * P)
    g_ex = np.pi * np.array([c[0] * s[1] * s[2], s[0] * c[1] * s[2], s[0] * s[1] * c[2]])
    e = bq.interpolate(u).grad - g_ex
    return float(np.sqrt(np.sum(np.sum(e ** 2, axis=0) * bq.dx)))


@pytest.mark.parametrize("E, measured", [(ElementTetP3, 2.87), (ElementTetP4, 3.87)])
def test_h1_error_converges_as_h_to_the_order(E, measured):
    # a priori estimate |u - u_h|_1 = O(h^k) for P_k (Ciarlet 1978, Thm. 3.2.2); measured rates on
    # n = 2 -> 4 cells per side: P3 2.87, P4 3.87 (P2 from scikit-fem: 1.77), pre-asymptotic by ~0.1
    e1, e2 = _h1_error(2, E), _h1_error(4, E)
    rate = np.log2(e1 / e2)
    assert abs(rate - E.order) < 0.3, rate


def _sphere_errors(order, resolution, curved):
    """mu_r = 700 sphere (r = 4 mm) in B0 = 0.1 T along x, 3D + Kelvin: max errors of B inside
    (relative to the closed-form 3 mu/(mu + 2) B0) and outside (relative to B0, dipole closed form)."""
    from magnetics import analytic as an
    from magnetics.fem import SoftMagnetic, solve_field
    from meshes.builders import build_mesh
    from meshes.geometry import Sphere

    B0, mu = np.array([0.1, 0.0, 0.0]), 700.0
    rng = np.random.default_rng(0)
    inside = rng.uniform(-1, 1, (200, 3))
    inside = inside[np.linalg.norm(inside, axis=1) < 1][:20] * 2.5e-3
    d = rng.normal(size=(20, 3))
    outside = d / np.linalg.norm(d, axis=1)[:, None] * rng.uniform(5.5e-3, 9e-3, (20, 1))
    sm = build_mesh([Sphere("bead", (0.0, 0.0, 0.0), 8e-3)], "3d", resolution=resolution, kelvin=True, curved=curved)
    sol = solve_field(sm, {"bead": SoftMagnetic(mu)}, B_applied=B0, order=order)
    ref = an.sphere_interior_field(mu, B0)
    e_in = np.abs(sol.B(inside) - ref).max() / np.linalg.norm(ref)
    e_out = np.abs(sol.B(outside) - an.sphere_in_uniform_field(outside, (0, 0, 0), 4e-3, mu, B0)).max() / 0.1
    return sm, sol, e_in, e_out


def test_p3_curved_sphere_in_uniform_field_beats_p2_at_equal_dofs():
    """Closed form (Jackson, Classical Electrodynamics, Sec. 5.11). Curved (P2-geometry) meshes at
    ~48-50k DOFs: P2 resolution 1.25 measured 5.0e-4 inside / 9.4e-3 outside, P3 resolution 0.75
    1.2e-4 / 4.3e-3 (4x and 2x better)."""
    sm2, sol2, e2_in, e2_out = _sphere_errors(2, 1.25, True)
    sm3, sol3, e3_in, e3_out = _sphere_errors(3, 0.75, True)
    assert sol3.dofs < 1.1 * sol2.dofs
    assert sol3.mesh is sm3.mesh  # curved meshes are built vertex-sorted: used as they are
    assert e3_in < 2.5e-4 and e3_out < 7e-3, (e3_in, e3_out)
    assert e3_in < e2_in and e3_out < e2_out, (e2_in, e3_in, e2_out, e3_out)


def test_p3_on_a_straight_mesh_uses_a_vertex_sorted_copy():
    """Straight mesh (unsorted from gmsh): solved on a sorted copy with the same regions and facets;
    interior error measured 1.9e-2 at resolution 0.5 (straight P2: 2.8e-2; the faceted sphere's
    volume deficit dominates)."""
    sm, sol, e_in, _ = _sphere_errors(3, 0.5, False)
    assert not is_vertex_sorted(sm.mesh) and is_vertex_sorted(sol.mesh)
    np.testing.assert_array_equal(np.sort(sm.mesh.t, axis=0), sol.mesh.t)
    np.testing.assert_array_equal(sm.mesh.facets, sol.mesh.facets)
    assert e_in < 3e-2, e_in

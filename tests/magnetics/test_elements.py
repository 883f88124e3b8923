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

"""Higher-order Lagrange elements on tetrahedra that scikit-fem does not provide (P3, P4).

scikit-fem 12 has Lagrange tetrahedra up to P2. The field solver's cubic and quartic tetrahedra
are written here as :class:`skfem.ElementH1` subclasses, from the Lagrange interpolation
property on the principal lattice of the reference tetrahedron (Silvester, "High-order
polynomial triangular finite elements for potential problems", Int. J. Eng. Sci. 7 (1969) 849;
Ciarlet, "The finite element method for elliptic problems", 1978, Sec. 2.2).

Derivation. With barycentric coordinates ``L = (1 - x - y - z, x, y, z)`` of the reference
tetrahedron, the degree-k lattice nodes are ``L = alpha / k`` for the multi-indices
``alpha in N^4, |alpha| = k``. The polynomial

    phi_alpha(L) = prod_i prod_{j = 0}^{alpha_i - 1} (k L_i - j) / (j + 1)

has degree ``|alpha| = k``; at a node ``beta`` its i-th factor is the binomial coefficient
``C(beta_i, alpha_i)`` when ``beta_i >= alpha_i`` and 0 otherwise (one factor vanishes). Since
``|beta| = |alpha|``, ``beta_i >= alpha_i`` for every i only for ``beta = alpha``: so
``phi_alpha(beta / k) = delta_{alpha beta}`` -- the Lagrange basis of P_k (dimension
``(k+1)(k+2)(k+3)/6``: 20 for P3, 35 for P4).

Degree-of-freedom order (what scikit-fem's ``Dofs`` expects for ``nodal_dofs``, ``edge_dofs``,
``facet_dofs``, ``interior_dofs``): the 4 vertices; the edges in ``RefTet.edges`` order
(0-1, 1-2, 0-2, 0-3, 1-3, 2-3), each with its k - 1 nodes from its first vertex to its second;
the faces in ``RefTet.facets`` order, each with its interior nodes in a fixed order of the
face's local vertices; then the element's interior nodes.

Orientation (required). An edge node "1/3 of the way from the first vertex" is the same global
node in two elements sharing the edge only if both traverse the edge in the same direction, and
likewise for the several nodes on a face of P4. Both hold if every element lists its vertices in
increasing global index (each column of ``mesh.t`` ascending): then every local edge and face
runs from its lowest to its highest global vertex. scikit-fem sorts triangles (``MeshTri1``) but
not tetrahedra; :func:`vertex_sorted_mesh` returns a sorted copy and :func:`is_vertex_sorted`
checks. The curved (isoparametric) ``MeshTet2`` meshes of :mod:`meshes.builders` are built
sorted; the element then uses the mesh's quadratic geometry mapping unchanged (P_k field on
P2 geometry).
"""
from __future__ import annotations

from itertools import product

import numpy as np
from skfem import ElementH1
from skfem.refdom import RefTet

__all__ = ["ElementTetP3", "ElementTetP4", "is_vertex_sorted", "vertex_sorted_mesh"]

# d L_i / d(x, y, z) of the reference barycentric coordinates L = (1 - x - y - z, x, y, z)
_DL = np.array([[-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def _lattice(k: int) -> list[tuple[int, int, int, int]]:
    """Multi-indices alpha (|alpha| = k) of the degree-k lattice in scikit-fem's dof order."""
    nodes = [tuple(k * (np.arange(4) == v)) for v in range(4)]
    for a, b in RefTet.edges:  # k - 1 nodes per edge, from vertex a towards vertex b
        for m in range(1, k):
            al = [0, 0, 0, 0]
            al[a], al[b] = k - m, m
            nodes.append(tuple(al))
    for a, b, c in RefTet.facets:  # face-interior nodes, ordered by their weights on (a, b, c)
        for p, q in product(range(k - 2, 0, -1), repeat=2):
            r = k - p - q
            if r >= 1:
                al = [0, 0, 0, 0]
                al[a], al[b], al[c] = p, q, r
                nodes.append(tuple(al))
    for al in product(range(1, k), repeat=4):  # element interior
        if sum(al) == k:
            nodes.append(al)
    return nodes


class _ElementTetLagrange(ElementH1):
    """Degree-``order`` Lagrange element on the reference tetrahedron (see module docstring)."""

    order: int = 0
    refdom = RefTet

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        k = cls.order
        cls.maxdeg = k
        cls.nodal_dofs = 1
        cls.edge_dofs = k - 1
        cls.facet_dofs = (k - 1) * (k - 2) // 2
        cls.interior_dofs = (k - 1) * (k - 2) * (k - 3) // 6
        cls.dofnames = ["u"] * (cls.nodal_dofs + cls.edge_dofs + cls.facet_dofs + cls.interior_dofs)
        alphas = _lattice(k)
        assert len(alphas) == (k + 1) * (k + 2) * (k + 3) // 6 == len(set(alphas))
        cls._alphas = np.array(alphas, dtype=np.int64)  # (nb, 4)
        # barycentric -> reference coordinates (x, y, z) = (L1, L2, L3)
        cls.doflocs = cls._alphas[:, 1:] / k
        # each basis function as its list of linear factors (i, j): (k L_i - j) / (j + 1)
        cls._factors = [[(i, j) for i in range(4) for j in range(al[i])] for al in alphas]

    def lbasis(self, X, i):
        """Value and reference gradient of basis function ``i`` at reference points ``X`` (3, ...)."""
        if not 0 <= i < len(self._factors):
            self._index_error()
        x = np.asarray(X)
        L = np.array([1.0 - x[0] - x[1] - x[2], x[0], x[1], x[2]])
        k = self.order
        vals = [(k * L[m] - j) / (j + 1) for m, j in self._factors[i]]
        phi = np.ones_like(x[0])
        for v in vals:
            phi = phi * v
        dphi = np.zeros_like(x)
        for n, (m, j) in enumerate(self._factors[i]):
            # product rule: derivative of factor n times all other factors
            rest = np.ones_like(x[0])
            for q, v in enumerate(vals):
                if q != n:
                    rest = rest * v
            dfac = k / (j + 1)
            for c in range(3):
                if _DL[m, c] != 0.0:
                    dphi[c] = dphi[c] + _DL[m, c] * dfac * rest
        return phi, dphi


class ElementTetP3(_ElementTetLagrange):
    """Piecewise cubic Lagrange tetrahedron: 20 dofs (4 vertex, 2 per edge, 1 per face).

    Needs a vertex-sorted mesh (:func:`vertex_sorted_mesh`); see the module docstring.
    """

    order = 3


class ElementTetP4(_ElementTetLagrange):
    """Piecewise quartic Lagrange tetrahedron: 35 dofs (4 vertex, 3 per edge, 3 per face, 1 interior).

    Needs a vertex-sorted mesh (:func:`vertex_sorted_mesh`); see the module docstring.
    """

    order = 4


def is_vertex_sorted(mesh) -> bool:
    """True if every element lists its vertices in increasing global index (``mesh.t`` (4, ne))."""
    tv = np.asarray(mesh.t)[:4]
    return bool(np.all(tv[1:] > tv[:-1]))


def vertex_sorted_mesh(mesh):
    """Copy of a straight tetrahedral mesh with each element's vertices in increasing index.

    Same points, same element numbering (element e is the same tetrahedron), same facet and edge
    numbering (scikit-fem numbers facets and edges by their sorted vertex tuples, independent of
    the element vertex order); only the local vertex order, and with it the sign of some
    Jacobians (scikit-fem integrates with ``|det J|``), changes. Returns ``mesh`` itself if it is
    sorted already.

    Raises
    ------
    ValueError
        ``mesh`` is an unsorted curved (quadratic) mesh: its edge nodes are tied to the vertex
        order, so it must be built sorted (``meshes.builders`` does).
    """
    if is_vertex_sorted(mesh):
        return mesh
    if np.asarray(mesh.t).shape[0] != 4 or not getattr(mesh, "affine", True):
        raise ValueError(f"mesh of type {type(mesh).__name__} has unsorted element vertices; only a straight "
                         "MeshTet can be re-sorted here (build curved meshes sorted)")
    from dataclasses import replace

    return replace(mesh, t=np.sort(np.asarray(mesh.t), axis=0), sort_t=False)

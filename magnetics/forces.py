"""Magnetic forces on rigid bodies from a scalar-potential field solution (Maxwell stress).

Three methods, all working on the air part of the same finite-element solution:

``"volume"`` (default)
    Volume-weighted Maxwell stress (the "weighted stress tensor" of FEMM and GetDP):
    ``F = - int_air T . grad(g) dV`` with ``g = 1`` on the body (or set of bodies), ``0`` on every
    other body and on the outer boundary, and ``g`` the discrete harmonic extension in the air
    (P1 Laplace solve). Smooth, converges at the rate of the energy.
``"shell"``
    The same formula with ``g`` the P1 hat-function sum of the body's nodes only (one layer of
    air elements): Coulomb's virtual-work formula (Coulomb 1983), the exact derivative of the
    discrete coenergy under a rigid virtual displacement of the body's nodes.
``"surface"``
    The stress tensor integrated on a closed facet surface ``k`` element layers into the air
    around the body (``k = 2`` by default, never on a material interface), with ``B`` averaged
    from the two elements sharing each facet.

Why they agree: ``div T = 0`` in source-free air, so ``int_air T . grad(g) = -oint_body T . n``
for any ``g`` that is 1 on the body and 0 elsewhere on the air boundary. Their discrete errors
differ, which is what :mod:`benchmarks.force_accuracy` measures.

Touching bodies: a node shared by the body and another body cannot carry both ``g = 1`` and
``g = 0``. Such nodes get ``g = 1/2`` (the virtual displacement opens the contact half way) and
the result is flagged ``touching``; :func:`converged_force` then decides by mesh refinement
whether the number can be trusted (for two high-permeability beads in point contact it cannot:
see ``docs/magnetics_forces.md``).

Coordinates and units: the model's own coordinates (planar ``(x, y)``, axisymmetric ``(r, z)``
with ``z`` the symmetry axis, 3D ``(x, y, z)``); forces in N (planar: N per metre of depth).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import scipy.sparse.linalg as spla
from skfem import Basis, BilinearForm, FacetBasis, asm
from skfem.helpers import dot, grad

from .accuracy import NotConvergedError

MU0 = 4e-7 * math.pi

METHODS = ("volume", "shell", "surface")

__all__ = ["MU0", "METHODS", "FieldView", "ForceResult", "ForceNotConvergedError", "maxwell_stress", "view_from_solution",
           "body_force", "all_body_forces", "converged_force", "boundary_traction"]


class ForceNotConvergedError(NotConvergedError):
    """A force whose mesh-refinement check disagrees by more than the requested tolerance
    (a :class:`magnetics.accuracy.NotConvergedError`, hence an ``ArithmeticError``)."""


@dataclass(frozen=True)
class FieldView:
    """What the force methods need from a field solution (plain data; adapters build it).

    Attributes
    ----------
    model : {"planar", "axisym", "3d"}
        ``axisym`` meshes use ``(r, z)`` with ``r = x[0] >= 0``.
    mesh : skfem.Mesh
    basis : skfem.CellBasis
        Basis of the scalar potential on the whole mesh.
    psi : ndarray, shape (basis.N,)
        Reduced scalar potential, A (``H = H_applied - grad psi``).
    air_elements : ndarray of int
        Elements of the air region.
    body_elements : tuple of ndarray of int
        Elements of each body, one array per body.
    body_labels : tuple of (str, int)
        ``(kind, index)`` of each body, e.g. ``("bead", 0)``.
    H_applied : ndarray, shape (dim,)
        Uniform applied field in model coordinates, A/m (zero when none).
    plane_facets : dict name -> ndarray of int
        Facets on each mirror plane of a reduced model. A body that only touches a plane (at
        its contact with its own mirror image) gets ``g = 1/2`` on the touching nodes, as at any
        contact; a body cut by a plane keeps ``g = 1`` on its cut face (the stress on the plane
        is normal to it there, so only the normal force component, which symmetry cancels, is
        affected).
    """

    model: str
    mesh: object
    basis: object
    psi: np.ndarray
    air_elements: np.ndarray
    body_elements: tuple
    body_labels: tuple
    H_applied: np.ndarray = field(default_factory=lambda: np.zeros(3))
    plane_facets: dict = field(default_factory=dict)

    @property
    def dim(self) -> int:
        return int(self.mesh.p.shape[0])

    def body_index(self, label) -> int:
        """Position of body ``label`` (``(kind, index)`` or an int position)."""
        if isinstance(label, (int, np.integer)):
            if not 0 <= int(label) < len(self.body_elements):
                raise ValueError(f"body {label!r} does not exist; the scene has {len(self.body_elements)} bodies")
            return int(label)
        label = (str(label[0]), int(label[1]))
        try:
            return self.body_labels.index(label)
        except ValueError:
            raise ValueError(f"body {label!r} does not exist; bodies: {list(self.body_labels)}") from None


@dataclass(frozen=True)
class ForceResult:
    """Magnetic force on one body or a set of bodies.

    Attributes
    ----------
    force : ndarray, shape (3,)
        Force in model coordinates padded to 3 components, N (planar: N/m).
        Axisymmetric: ``(0, F_z, 0)`` -- only the axial component survives the symmetry, reported
        in the second slot because the scene's vertical axis is y.
    method : str
    bodies : tuple of (str, int)
    touching : bool
        The body shares mesh nodes with another body (contact); see module notes.
    """

    force: np.ndarray
    method: str
    bodies: tuple
    touching: bool = False
    info: dict = field(default_factory=dict)



@BilinearForm
def _laplace(u, v, w):
    return dot(grad(u), grad(v))


@BilinearForm
def _laplace_axisym(u, v, w):
    return dot(grad(u), grad(v)) * w.x[0]


def _extension_laplacian(view):
    """The form whose discrete harmonic extension gives the virtual displacement g: in the
    axisymmetric model weighted by r (any g is valid; this one is the smooth axisymmetric one)."""
    return _laplace_axisym if view.model == "axisym" else _laplace

def maxwell_stress(B: np.ndarray) -> np.ndarray:
    """Maxwell stress tensor of vacuum ``T = (B (x) B - |B|^2 I / 2) / mu0``.

    Parameters
    ----------
    B : ndarray, shape (d, ...)
        Flux density, T.

    Returns
    -------
    ndarray, shape (d, d, ...)
        Stress, Pa.
    """
    B = np.asarray(B, dtype=float)
    d = B.shape[0]
    T = np.einsum("i...,j...->ij...", B, B)
    b2 = np.einsum("i...,i...->...", B, B)
    for i in range(d):
        T[i, i] -= 0.5 * b2
    return T / MU0


def _weight(view: FieldView, xq: np.ndarray) -> np.ndarray:
    """Volume/area weight turning the model's measure into 3D volume (axisym: 2 pi r)."""
    if view.model == "axisym":
        return 2.0 * math.pi * xq[0]
    return np.ones_like(xq[0])


def _air_B(view: FieldView, basis_air) -> np.ndarray:
    """Flux density in air at the quadrature points of ``basis_air``: ``mu0 (H_applied - grad psi)``."""
    gpsi = basis_air.interpolate(view.psi).grad
    H = -np.asarray(gpsi)
    Ha = np.asarray(view.H_applied, dtype=float)[: H.shape[0]]
    H = H + Ha[:, None, None]
    return MU0 * H


def _n_vertices(mesh) -> int:
    """Number of vertices (P1 dofs); a curved mesh's ``p`` also holds its edge nodes, after them."""
    return int(mesh.p.shape[1]) if getattr(mesh, "affine", True) else int(mesh.t.max()) + 1


def _set_nodes(view: FieldView, elements: np.ndarray) -> np.ndarray:
    return np.unique(view.mesh.t[:, elements])


def _node_sets(view: FieldView, positions: Sequence[int]):
    """Vertex sets: of the chosen bodies, of everything else that is not air (other bodies,
    exterior-transformation shells), and their intersection (contacts)."""
    mesh = view.mesh
    chosen = np.zeros(mesh.t.shape[1], bool)
    for k in positions:
        chosen[view.body_elements[k]] = True
    other = ~chosen
    other[view.air_elements] = False
    n_in = _set_nodes(view, np.nonzero(chosen)[0])
    n_out = _set_nodes(view, np.nonzero(other)[0]) if other.any() else np.zeros(0, int)
    # contacts are shared vertices with another *body* (not with an exterior shell)
    bodies_other = np.zeros(mesh.t.shape[1], bool)
    for k in range(len(view.body_elements)):
        if k not in positions:
            bodies_other[view.body_elements[k]] = True
    n_body_other = _set_nodes(view, np.nonzero(bodies_other)[0]) if bodies_other.any() else np.zeros(0, int)
    both = np.intersect1d(n_in, n_body_other)
    n_out = np.setdiff1d(n_out, both)
    return n_in, n_out, both


def _g_vertex_values(view: FieldView, positions, method: str):
    """P1 virtual-displacement field g on the mesh vertices (see module notes)."""
    mesh = view.mesh
    n_in, n_out, both = _node_sets(view, positions)
    g = np.zeros(_n_vertices(mesh))
    g[n_in] = 1.0
    g[both] = 0.5
    inside = np.zeros(g.size, bool)
    inside[n_in] = True
    for facets in view.plane_facets.values():
        fn = mesh.facets[:, facets]
        if fn.size and not np.any(np.all(inside[fn], axis=0)):  # touches the plane, not cut by it
            on = np.unique(fn)
            touch = on[inside[on]]
            if touch.size:
                g[touch] = 0.5
                both = np.union1d(both, touch)
    if method == "shell":
        return g, both.size > 0
    # harmonic extension in the air: Dirichlet on body vertices and the outer boundary
    from skfem import ElementTriP1, ElementTetP1, ElementQuad1, ElementHex1
    e1 = {3: ElementTriP1(), 4: ElementTetP1() if mesh.p.shape[0] == 3 else ElementQuad1(), 8: ElementHex1()}[mesh.t.shape[0]]
    basis1 = Basis(mesh, e1, elements=view.air_elements)
    lap = _extension_laplacian(view)
    air_nodes = _set_nodes(view, view.air_elements)
    far = _beyond_band(view, positions, n_in, air_nodes)
    if far.size:
        # assemble only where g can vary: air elements with a vertex inside the band
        is_far = np.zeros(g.size, bool)
        is_far[far] = True
        near_el = view.air_elements[~np.all(is_far[mesh.t[:, view.air_elements]], axis=0)]
        basis1 = Basis(mesh, e1, elements=near_el)
        air_nodes = _set_nodes(view, near_el)
    K = asm(lap, basis1).tocsr()
    outer = mesh.boundary_nodes()
    if view.model == "axisym":
        # the symmetry axis r = 0 is a mesh boundary but not a boundary of space: g stays free there
        scale = float(np.max(np.abs(mesh.p)))
        outer = outer[mesh.p[0, outer] > 1e-9 * scale]
    fixed = np.union1d(np.union1d(np.union1d(n_in, n_out), outer), far)
    free = np.setdiff1d(air_nodes, fixed)
    fixed = np.intersect1d(fixed, air_nodes)
    if free.size:
        rhs = -K[free][:, fixed] @ g[fixed]
        Kff = K[free][:, free].tocsc()
        g[free] = spla.spsolve(Kff, rhs) if free.size < 30_000 else _cg(Kff, rhs)
    return g, both.size > 0


BAND_FRACTION = 0.5


def _beyond_band(view: FieldView, positions, n_in, air_nodes):
    """Air vertices where the volume method's g is set to 0: farther from the chosen bodies
    than half the gap to the nearest body they do not touch (and than a quarter of their
    size). Any g that is 1 on the bodies and 0 on the others gives the same force in exact
    arithmetic; keeping its support away from the other bodies keeps the field singularities
    at their edges (magnet rims) out of the integral (measured: the vertical force on a bead
    10 mm above a magnet converged ~4x faster in DOFs)."""
    from scipy.spatial import cKDTree

    mesh = view.mesh
    P = mesh.p.T
    tree = cKDTree(P[n_in])
    lo, hi = P[n_in].min(axis=0), P[n_in].max(axis=0)
    band = 0.25 * float(np.linalg.norm(hi - lo))
    inside = np.zeros(_n_vertices(mesh), bool)
    inside[n_in] = True
    for k in range(len(view.body_elements)):
        if k in positions:
            continue
        nk = _set_nodes(view, view.body_elements[k])
        if inside[nk].any():  # touching: its contact is part of the problem
            continue
        d, _ = tree.query(P[nk], k=1)
        band = min(band, BAND_FRACTION * float(d.min()))
    d, _ = tree.query(P[air_nodes], k=1)
    return air_nodes[d > band]


def boundary_traction(view: FieldView, facets, band: float | None = None) -> np.ndarray:
    """Resultant of the Maxwell stress on a boundary part of the air, ``int T . n dA`` (N; model
    coordinates padded to 3), computed as the volume integral ``int_air T . grad(g) dV`` with
    ``g`` = 1 on the facets' vertices (1/2 where a body touches them), 0 on bodies and the rest
    of the boundary, harmonic in a band of width ``band`` (m; default a quarter of the facets'
    extent) -- the weighted-stress form of a surface integral (n: outward normal of the air).

    Used for the load across a periodic cell's face (a plane through a bead contact).
    """
    from scipy.spatial import cKDTree
    from skfem import ElementTetP1, ElementTriP1

    mesh = view.mesh
    facets = np.asarray(facets)
    if facets.size == 0:
        raise ValueError("boundary_traction: no facets given")
    nv = _n_vertices(mesh)
    on = np.unique(mesh.facets[:, facets])
    g = np.zeros(nv)
    body_nodes = np.zeros(nv, bool)
    for el in view.body_elements:
        body_nodes[_set_nodes(view, el)] = True
    g[on] = np.where(body_nodes[on], 0.5, 1.0)
    P = mesh.p.T
    if band is None:
        ext = P[on].max(axis=0) - P[on].min(axis=0)
        band = 0.25 * float(np.sort(ext)[-1])
    air_nodes = _set_nodes(view, view.air_elements)
    d, _ = cKDTree(P[on]).query(P[air_nodes], k=1)
    far = air_nodes[d > band]
    is_far = np.zeros(nv, bool)
    is_far[far] = True
    near_el = view.air_elements[~np.all(is_far[mesh.t[:, view.air_elements]], axis=0)]
    e1 = ElementTetP1() if mesh.p.shape[0] == 3 else ElementTriP1()
    basis1 = Basis(mesh, e1, elements=near_el)
    lap = _extension_laplacian(view)
    K = asm(lap, basis1).tocsr()
    near_nodes = _set_nodes(view, near_el)
    outer = mesh.boundary_nodes()
    if view.model == "axisym":
        scale = float(np.max(np.abs(mesh.p)))
        outer = outer[mesh.p[0, outer] > 1e-9 * scale]
    fixed = np.intersect1d(np.union1d(np.union1d(np.nonzero(body_nodes)[0], outer), np.union1d(on, far)), near_nodes)
    free = np.setdiff1d(near_nodes, fixed)
    if free.size:
        rhs = -K[free][:, fixed] @ g[fixed]
        Kff = K[free][:, free].tocsc()
        g[free] = spla.spsolve(Kff, rhs) if free.size < 30_000 else _cg(Kff, rhs)
    gt = g[mesh.t[:, near_el]]
    active = near_el[(gt.max(axis=0) - gt.min(axis=0)) > 0]
    q = max(_force_intorder(view), 1)
    b_air = Basis(mesh, view.basis.elem, elements=active, intorder=q)
    b_g = Basis(mesh, e1, elements=active, quadrature=(b_air.X, b_air.W))
    dg = np.asarray(b_g.interpolate(g).grad)
    B = _air_B(view, b_air)
    w = b_air.dx * _weight(view, np.asarray(b_air.global_coordinates()))
    S = np.sum(_stress_dot(B, dg) * w[None], axis=(1, 2))
    out = np.zeros(3)
    out[: S.size] = S
    return out


def _cg(A, b, tol=1e-8):
    """AMG-preconditioned CG for the (SPD) Laplace problem of g; raises if it stalls."""
    import pyamg
    A = A.tocsr()
    ml = pyamg.smoothed_aggregation_solver(A)
    res = []
    x = ml.solve(b, tol=tol, accel="cg", maxiter=200, residuals=res)
    rel = float(np.linalg.norm(b - A @ x) / max(np.linalg.norm(b), 1e-300))
    if not rel < 10 * tol:
        raise ArithmeticError(f"harmonic extension of g: CG stalled at relative residual {rel:.2e}")
    return x


def _force_intorder(view: FieldView) -> int:
    """Quadrature order that integrates the weighted stress exactly on straight elements.

    ``B`` is a polynomial of degree ``p - 1`` per element (``p`` the potential's order), so
    ``T`` has degree ``2 (p - 1)``; ``grad g`` is constant (P1 ``g``); the axisymmetric weight
    ``r`` adds one degree.
    """
    p = int(getattr(view.basis.elem, "maxdeg", 2))
    return 2 * (p - 1) + (1 if view.model == "axisym" else 0)


def _stress_dot(B: np.ndarray, n: np.ndarray) -> np.ndarray:
    """``T . n = ((B . n) B - |B|^2 n / 2) / mu0`` without forming T; shapes (d, ...)."""
    Bn = np.sum(B * n, axis=0)
    B2 = np.sum(B * B, axis=0)
    return (Bn[None] * B - 0.5 * B2[None] * n) / MU0


def _volume_force(view: FieldView, positions, method: str):
    from skfem import ElementTriP1, ElementTetP1
    mesh = view.mesh
    g, touching = _g_vertex_values(view, positions, method)
    # only air elements where g varies contribute
    gt = g[mesh.t[:, view.air_elements]]
    active = view.air_elements[(gt.max(axis=0) - gt.min(axis=0)) > 0]
    if active.size == 0:
        raise ValueError("the chosen bodies are not surrounded by air elements; cannot apply the weighted stress tensor")
    q = max(_force_intorder(view), 1)
    b_air = Basis(mesh, view.basis.elem, elements=active, intorder=q)
    e1 = ElementTriP1() if mesh.t.shape[0] == 3 else ElementTetP1()
    b_g = Basis(mesh, e1, elements=active, quadrature=(b_air.X, b_air.W))
    dg = np.asarray(b_g.interpolate(g).grad)  # (d, ne, nq), constant per element
    B = _air_B(view, b_air)
    w = b_air.dx * _weight(view, np.asarray(b_air.global_coordinates()))
    Fm = -np.sum(_stress_dot(B, dg) * w[None], axis=(1, 2))
    return _pad(view, Fm), touching, {"elements": int(active.size)}


def _pad(view: FieldView, Fm: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    if view.model == "axisym":
        out[1] = Fm[1]  # radial component integrates to zero by symmetry
    else:
        out[: Fm.size] = Fm
    return out


def _element_layers(view: FieldView, positions, layers: int):
    """Air elements within ``layers`` vertex-neighbour layers of the chosen bodies."""
    mesh = view.mesh
    inside = np.concatenate([view.body_elements[k] for k in positions])
    is_air = np.zeros(mesh.t.shape[1], bool)
    is_air[view.air_elements] = True
    region = np.zeros(mesh.t.shape[1], bool)
    region[inside] = True
    for _ in range(layers):
        nodes = np.zeros(mesh.p.shape[1], bool)
        nodes[mesh.t[:, region].ravel()] = True
        touch = nodes[mesh.t].any(axis=0)
        grow = touch & ~region
        if np.any(grow & ~is_air):
            raise ValueError("cannot place a closed surface in air around the body: another body lies within "
                             f"{layers} element layers (bodies touch or nearly touch); use method = 'volume' "
                             "with a gap, or refine the mesh")
        region |= grow
    return region


def _surface_force(view: FieldView, positions, layers: int = 2):
    mesh = view.mesh
    region = _element_layers(view, positions, layers)
    f2t = mesh.f2t
    interior = f2t[1] >= 0
    inside0 = region[f2t[0]]
    inside1 = np.where(interior, region[np.maximum(f2t[1], 0)], False)
    facets = np.nonzero(interior & (inside0 != inside1))[0]
    if facets.size == 0:
        raise ValueError("the stress surface is empty or reaches the outer boundary; enlarge the air region")
    Fm = np.zeros(mesh.p.shape[0])
    sign = np.where(inside0[facets], 1.0, -1.0)  # side-0 outward normal must point out of the region
    Bs = []
    for side in (0, 1):
        fb = FacetBasis(mesh, view.basis.elem, facets=facets, side=side, intorder=max(_force_intorder(view), 1))
        Bs.append((fb, _air_B(view, fb)))
    fb0, B0 = Bs[0]
    B = 0.5 * (B0 + Bs[1][1])
    n = np.asarray(fb0.normals) * sign[None, :, None]
    xq = np.asarray(fb0.global_coordinates())
    w = fb0.dx * _weight(view, xq)
    Fm = np.sum(_stress_dot(B, n) * w[None], axis=(1, 2))
    return _pad(view, Fm), False, {"facets": int(facets.size), "layers": layers}


def body_force(view: FieldView, bodies, method: str = "volume", *, layers: int = 2) -> ForceResult:
    """Total magnetic force on one body or on a rigid set of bodies.

    Parameters
    ----------
    view : FieldView
    bodies : label, int, or sequence of them
        ``("bead", 0)``, a body position, or a list (forces on a set: one ``g`` equal to 1 on all
        of them, so contacts inside the set do not matter).
    method : {"volume", "shell", "surface"}
    layers : int
        Surface method: element layers between the body and the stress surface (>= 2).

    Returns
    -------
    ForceResult
    """
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not allowed; choose one of: {', '.join(METHODS)}")
    if isinstance(bodies, (int, np.integer)) or (isinstance(bodies, tuple) and len(bodies) == 2 and isinstance(bodies[0], str)):
        bodies = [bodies]
    positions = sorted({view.body_index(b) for b in bodies})
    if not positions:
        raise ValueError("no body selected for the force")
    if method == "surface":
        if layers < 2:
            raise ValueError(f"layers = {layers}: the stress surface must lie at least 2 element layers into the air")
        F, touching, info = _surface_force(view, positions, layers)
    else:
        F, touching, info = _volume_force(view, positions, method)
    if not np.all(np.isfinite(F)):
        raise ArithmeticError(f"force on {[view.body_labels[p] for p in positions]} is not finite")
    return ForceResult(force=F, method=method, bodies=tuple(view.body_labels[p] for p in positions),
                       touching=touching, info=info)


def all_body_forces(view: FieldView, method: str = "volume", **kw) -> list[ForceResult]:
    """Force on every body of the solution, in the order of ``view.body_labels``."""
    return [body_force(view, k, method, **kw) for k in range(len(view.body_elements))]


def converged_force(compute: Callable[[int], np.ndarray], *, rtol: float = 0.01, levels: Sequence[int] = (0, 1),
                    scale: float | None = None, atol: float = 0.0, what: str = "force"):
    """Run ``compute(level)`` on successively refined meshes and check the result converged.

    Parameters
    ----------
    compute : callable
        ``compute(level) -> ndarray`` (a force vector or a stack of them, N); larger level = finer.
    rtol : float
        Allowed relative change between the last two levels (against ``scale`` or the norm of
        the finest result).
    levels : sequence of int
        Refinement levels to run, coarse to fine (at least two).
    atol : float
        Absolute tolerance (N) added to ``rtol * scale``: forces that are physically zero
        (symmetry) compare against this.

    Returns
    -------
    (ndarray, dict)
        Finest result and ``{"levels", "results", "change"}``.

    Raises
    ------
    ForceNotConvergedError
        The last two levels differ by more than ``rtol * scale + atol``.
    """
    if len(levels) < 2:
        raise ValueError(f"levels = {list(levels)}: a refinement check needs at least two levels")
    results = [np.asarray(compute(lv), dtype=float) for lv in levels]
    fine, prev = results[-1], results[-2]
    ref = float(np.linalg.norm(fine)) if scale is None else float(scale)
    change = float(np.max(np.abs(fine - prev)))
    if not np.isfinite(change) or change > rtol * ref + atol:
        raise ForceNotConvergedError(
            f"{what} did not converge under mesh refinement: levels {list(levels)[-2:]} give "
            f"{np.round(prev, 6).tolist()} and {np.round(fine, 6).tolist()} N (change {change:.3g} N > "
            f"{rtol:g} x {ref:.3g} N + {atol:g} N)")
    return fine, {"levels": list(levels), "results": [r.tolist() for r in results], "change": change}


def view_from_solution(sol, labels=None) -> FieldView:
    """Build the :class:`FieldView` of a :class:`magnetics.fem.FieldSolution`.

    Parameters
    ----------
    sol : magnetics.fem.FieldSolution
    labels : mapping name -> (kind, index), optional
        Body labels; default: kind ``"magnet"`` for permanent magnets and ``"bead"`` for soft
        bodies, numbered in the order of the scene's bodies.
    """
    from .fem import PermanentMagnet

    names = [b.name for b in sol.scene.bodies] if getattr(sol.scene, "bodies", ()) else \
        [n for n in sol.regions if n not in ("air", "kelvin")]
    if labels is None:
        count = {"magnet": 0, "bead": 0}
        labels = {}
        for n in names:
            kind = "magnet" if isinstance(sol.materials.get(n), PermanentMagnet) else "bead"
            labels[n] = (kind, count[kind])
            count[kind] += 1
    planes = getattr(sol.scene, "planes", ())
    return FieldView(model=sol.model, mesh=sol.mesh, basis=sol.basis, psi=np.asarray(sol.potential),
                     air_elements=np.asarray(sol.regions["air"]),
                     body_elements=tuple(np.asarray(sol.regions[n]) for n in names),
                     body_labels=tuple(tuple(labels[n]) for n in names),
                     H_applied=np.asarray(sol.H_applied_model, dtype=float),
                     plane_facets={p: np.asarray(sol.scene.boundaries[f"plane_{p}"]) for p in planes})

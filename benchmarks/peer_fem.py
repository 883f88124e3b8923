"""magran's field stage side by side with NGSolve (a peer FEM code) on the same machine, same run.

Cases (wall time includes meshing, solve and post-processing; imports excluded for both codes)
-----------------------------------------------------------------------------------------------
a. Field of a 6 x 3 mm cylinder magnet (B_r 1.32 T) at 60 probes >= 0.5 mm from its surface,
   worst relative |B| error against magpylib (closed form, independent). mu_r = 1 in both codes
   because the closed form assumes it (mu_r = 1.05 lowers the field ~1 %, which would swamp a
   0.5 % comparison). Axisymmetric and 3D.
b. Force on an 8 mm bead (linear mu_r = 700) touching a 4 x 10 mm B_r = 1.32 T magnet (mu_r 1.05),
   axisymmetric: reference 4.6955 N +- 0.0002 N (converged independently by both codes).
   magran: P2 and (3D) P3 tetrahedra on curved P2 geometry, single levels and verified runs.
c. Free chain in 3D: two touching 15.875 mm beads with the saturating 440C curve
   (Frohlich-Kennelly, mu_i 700, J_s 1.40 T), alternating 4 x 10 mm B_r 1.37 T magnets with their
   top faces 10 mm below the bead centres: F0. Reference: NGSolve's finest solve (P3, fine
   contact), i.e. the peer's own converged value.

NGSolve set-up (benchmark only, never a dependency of magran): OCC geometry with named
boundaries (the outer boundary is only the outer sphere; interfaces carry the body names,
checked against the mesh's boundary list), curved elements (mesh.Curve(order)), orders 2-4, local
mesh size at magnet edges and at the contact vertex, static condensation; BDDC-preconditioned CG
in 3D (case a), sparse Cholesky in 2D and for Newton (case c); Robin condition
d(phi)/dn + 2 phi / R = 0 on the outer sphere (cases a, b) or phi = 0 far away (c, alternating
chain: fast decay). Case c uses the quarter model in both codes (planes x = 0: phi = 0; z = 0:
natural); in case a NGSolve solves the full model (magran: one eighth, found automatically).
Forces in NGSolve: weighted Maxwell stress with g harmonic in the air, g = 1 on the bead, 0 on
the other bodies and far away -- the same method as magran's default ("volume").

Writes benchmarks/results/peer_fem.{json,png}. Run: python benchmarks/peer_fem.py [--quick]
The machine load (os.getloadavg) is stored with every row; compare the two codes within a run.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from field_stage import cylinder_probes, free_chain  # noqa: E402

OUT = ROOT / "benchmarks" / "results"
MU0 = 4e-7 * np.pi
D = 15.875e-3
REF_BEAD_8MM = 4.6955


def load():
    return round(os.getloadavg()[0], 2)


# ============================================================================ NGSolve
def _ngs():
    import ngsolve as ngs

    return ngs


#: NGSolve threads (its TaskManager); 0 = no TaskManager (one thread, like magran's solver).
#: Measured: on a 2-core machine shared with another job NGSolve's 2-thread task scheduler is
#: 10-50x slower than on an idle one (threads wait for a busy core), its 1-thread runs are not
NGS_THREADS = [2]


def _task_manager():
    import contextlib

    if NGS_THREADS[0] <= 1:
        return contextlib.nullcontext()
    ngs = _ngs()
    ngs.SetNumThreads(NGS_THREADS[0])
    return ngs.TaskManager()


def ngs_cylinder(order, h, dim, R=40e-3, edge=3.0, Br=1.32, P=None, rho=None):
    """NGSolve: field of the cylinder magnet at the probes; returns (dofs, seconds, B (n, 3), boundary
    names, B from ball means (n, 3) or None, seconds of that extra post-processing)."""
    ngs = _ngs()
    from netgen.occ import Circle, Cylinder, Glue, MoveTo, OCCGeometry, Pnt, Sphere, Y

    t = time.perf_counter()
    if dim == "3d":
        mag = Cylinder(Pnt(0, -1.5e-3, 0), Y, r=3e-3, h=3e-3)
        mag.faces.name = "magnet"
        mag.mat("magnet")
        mag.maxh = h
        mag.edges.maxh = h / edge
        air = Sphere(Pnt(0, 0, 0), R)
        air.faces.name = "outer"          # named BEFORE the cut: the interface keeps "magnet"
        air = air - mag
        air.mat("air")
        geo = OCCGeometry(Glue([air, mag]))
    else:
        mag = MoveTo(0, -1.5e-3).Rectangle(3e-3, 3e-3).Face()
        mag.edges.name = "magnet"
        mag.name = "magnet"
        mag.maxh = h
        mag.vertices.maxh = h / edge
        disc = Circle((0, 0), R).Face()
        disc.edges.name = "outer"
        box = MoveTo(0, -1.1 * R).Rectangle(1.1 * R, 2.2 * R).Face()
        box.edges.name = "axis"
        air = disc * box - mag
        air.name = "air"
        geo = OCCGeometry(Glue([air, mag]), dim=2)
    with _task_manager():
        mesh = ngs.Mesh(geo.GenerateMesh(maxh=R / 4, grading=0.3))
        mesh.Curve(order)
    bnd = set(mesh.GetBoundaries())
    assert bnd >= {"outer", "magnet"} and "outer" not in set(mesh.GetBoundaries()[:0]), bnd
    r = ngs.x if dim == "axisym" else 1.0
    fes = ngs.H1(mesh, order=order)
    u, v = fes.TnT()
    a = ngs.BilinearForm(fes, symmetric=True, condense=True)
    a += r * ngs.grad(u) * ngs.grad(v) * ngs.dx + r * 2.0 / R * u * v * ngs.ds("outer")
    f = ngs.LinearForm(fes)
    f += r * (Br / MU0) * ngs.grad(v)[1] * ngs.dx("magnet")
    c = ngs.Preconditioner(a, "bddc") if dim == "3d" else None
    gfu = ngs.GridFunction(fes)
    with _task_manager():
        a.Assemble()
        f.Assemble()
        inv = (ngs.CGSolver(a.mat, c.mat, tol=1e-10, maxiter=500) if dim == "3d"
               else a.mat.Inverse(fes.FreeDofs(True), inverse="sparsecholesky"))
        fm = f.vec.CreateVector()
        fm.data = f.vec + a.harmonic_extension_trans * f.vec
        gfu.vec.data = inv * fm
        gfu.vec.data += a.harmonic_extension * gfu.vec
        gfu.vec.data += a.inner_solve * f.vec
    if dim == "3d":
        Bcf = -MU0 * ngs.grad(gfu) + mesh.MaterialCF({"magnet": ngs.CF((0, Br, 0))}, default=ngs.CF((0, 0, 0)))

        def evaluate(X):
            return np.array(Bcf(mesh(X[:, 0], X[:, 1], X[:, 2])))
    else:
        Bcf = -MU0 * ngs.grad(gfu) + mesh.MaterialCF({"magnet": ngs.CF((0, Br))}, default=ngs.CF((0, 0)))

        def evaluate(X):  # (B_r, B_y) in the meridian plane -> Cartesian (ball means average vectors)
            r = np.hypot(X[:, 0], X[:, 2])
            B2 = np.array(Bcf(mesh(r, X[:, 1])))
            safe = np.where(r > 0, r, 1.0)
            return np.column_stack([B2[:, 0] * X[:, 0] / safe, B2[:, 1], B2[:, 0] * X[:, 2] / safe])
    B = evaluate(P)
    dt = time.perf_counter() - t
    Bball, dt_ball = None, 0.0
    if rho is not None:  # the same post-processing as magran's probe_field (fairness check)
        from magnetics.fem import ball_quadrature

        t1 = time.perf_counter()
        Q, W = ball_quadrature()
        X = P[:, None, :] + rho[:, None, None] * Q[None]
        Bball = np.einsum("nqc,q->nc", evaluate(X.reshape(-1, 3)).reshape(X.shape), W)
        dt_ball = time.perf_counter() - t1
    return int(fes.ndof), dt, B, sorted(bnd), Bball, dt_ball


def ngs_bead(order, h, hc_rel, R=0.3, mu=700.0, Br=1.32, mur=1.05):
    """NGSolve: axisymmetric force on the 8 mm bead touching the magnet; returns (dofs, s, F)."""
    ngs = _ngs()
    from netgen.occ import Circle, Glue, MoveTo, OCCGeometry, Pnt

    t = time.perf_counter()
    yc = -3e-3
    mag = MoveTo(0, -10e-3).Rectangle(2e-3, 10e-3).Face()
    mag.edges.name = "magnet"
    mag.name = "magnet"
    mag.maxh = h
    bd = Circle((0, 4e-3), 4e-3).Face() * MoveTo(0, -1e-3).Rectangle(5e-3, 10e-3).Face()
    bd.edges.name = "bead"
    bd.name = "bead"
    bd.maxh = h
    disc = Circle((0, yc), R).Face()
    disc.edges.name = "outer"
    box = MoveTo(0, yc - 1.1 * R).Rectangle(1.1 * R, 2.2 * R).Face()
    box.edges.name = "axis"
    air = disc * box - mag - bd
    air.name = "air"
    shape = Glue([air, mag, bd])
    shape.vertices.Nearest(Pnt(0, 0, 0)).maxh = h / hc_rel   # the contact point
    mesh = ngs.Mesh(OCCGeometry(shape, dim=2).GenerateMesh(maxh=R / 5, grading=0.25))
    mesh.Curve(order)
    assert set(mesh.GetBoundaries()) == {"outer", "axis", "magnet", "bead"}, set(mesh.GetBoundaries())
    r = ngs.x
    fes = ngs.H1(mesh, order=order)
    u, w = fes.TnT()
    murcf = mesh.MaterialCF({"magnet": mur, "bead": mu}, default=1.0)
    a = ngs.BilinearForm(fes, symmetric=True, condense=True)
    a += r * murcf * ngs.grad(u) * ngs.grad(w) * ngs.dx + r * 2.0 / R * u * w * ngs.ds("outer")
    f = ngs.LinearForm(fes)
    f += r * (Br / MU0) * ngs.grad(w)[1] * ngs.dx("magnet")
    gfu = ngs.GridFunction(fes)
    a.Assemble()
    f.Assemble()
    inv = a.mat.Inverse(fes.FreeDofs(True), inverse="sparsecholesky")
    fm = f.vec.CreateVector()
    fm.data = f.vec + a.harmonic_extension_trans * f.vec
    gfu.vec.data = inv * fm
    gfu.vec.data += a.harmonic_extension * gfu.vec
    gfu.vec.data += a.inner_solve * f.vec
    fg = ngs.H1(mesh, order=order, dirichlet="bead|magnet|outer", definedon=mesh.Materials("air"))
    gu, gv = fg.TnT()
    ag = ngs.BilinearForm(fg, symmetric=True)
    ag += r * ngs.grad(gu) * ngs.grad(gv) * ngs.dx
    ag.Assemble()
    g = ngs.GridFunction(fg)
    g.Set(1, definedon=mesh.Boundaries("bead"))
    rg = -ag.mat * g.vec
    g.vec.data += ag.mat.Inverse(fg.FreeDofs(), inverse="sparsecholesky") * rg
    B = -MU0 * ngs.grad(gfu)
    gg = ngs.grad(g)
    Fy = -ngs.Integrate(2 * np.pi * r * (B[1] * B[0] * gg[0] + 0.5 * (B[1] ** 2 - B[0] ** 2) * gg[1]) / MU0, mesh,
                        definedon=mesh.Materials("air"), order=2 * order)
    return int(fes.ndof), time.perf_counter() - t, float(-Fy)


def ngs_free_chain(order, h, hc_rel=32, R=0.12, Br=1.37, mur=1.05, mu_i=700.0, Js=1.40, rtol=1e-7, debug=False, curve=True, grading=0.3):
    """NGSolve: F0 of the free chain (quarter model, Newton on the coenergy); returns (dofs, s, F0, newton, valid)."""
    ngs = _ngs()
    from netgen.occ import Box, Cylinder, Glue, OCCGeometry, Pnt, Sphere, X, Y, Z

    t = time.perf_counter()
    Ha = Js / (MU0 * (mu_i - 1))
    xb, yb = D / 2, 10e-3
    yc = 0.5 * (-10e-3 + yb + D / 2)
    ball = Sphere(Pnt(0, yc, 0), R)
    ball.faces.name = "outer"
    box = Box(Pnt(0, yc - 2 * R, 0), Pnt(2 * R, yc + 2 * R, 2 * R))
    box.faces.Min(X).name = "xplane"
    box.faces.Min(Z).name = "zplane"
    cell = ball * box
    bead = Sphere(Pnt(xb, yb, 0), D / 2) * box
    # split through the centre so that the pole on the contact plane x = 0 is a vertex
    upper = bead * Box(Pnt(0, yb, 0), Pnt(2 * R, yc + 2 * R, 2 * R))
    lower = bead - upper
    mag = Cylinder(Pnt(xb, -10e-3, 0), Y, r=2e-3, h=10e-3) * box
    for s_, name in ((upper, "bead"), (lower, "bead"), (mag, "magnet")):
        s_.faces.name = name
        s_.faces.Min(Z).name = "zplane"
        s_.mat(name)
        s_.maxh = h
    air = cell - bead - mag
    air.mat("air")
    shape = Glue([air, upper, lower, mag])
    shape.vertices.Nearest(Pnt(0, yb, 0)).maxh = h / hc_rel
    with _task_manager():
        mesh = ngs.Mesh(OCCGeometry(shape).GenerateMesh(maxh=R / 4, grading=grading))
        if curve:
            mesh.Curve(curve if curve is not True else order)
    assert set(mesh.GetBoundaries()) == {"bead", "magnet", "outer", "xplane", "zplane"}, set(mesh.GetBoundaries())
    fes = ngs.H1(mesh, order=order, dirichlet="xplane|outer")
    u = fes.TrialFunction()
    H = -ngs.grad(u)
    Hn = ngs.sqrt(H * H + 1e-12)
    # coenergy densities / mu0: the field equations are their stationarity (Newton = energy minimisation)
    w = (0.5 * H * H * ngs.dx("air") + (0.5 * mur * H * H + ngs.CF((0, -Br / MU0, 0)) * H) * ngs.dx("magnet")
         + (0.5 * H * H + (Js / MU0) * (Hn - Ha * ngs.log(1 + Hn / Ha))) * ngs.dx("bead"))
    a = ngs.BilinearForm(fes, symmetric=True, condense=True)
    a += ngs.Variation(w)
    gfu = ngs.GridFunction(fes)
    res = gfu.vec.CreateVector()
    du = gfu.vec.CreateVector()
    proj = ngs.Projector(fes.FreeDofs(), True)

    def rnorm():
        rr = res.CreateVector()
        rr.data = proj * res
        return ngs.Norm(rr)

    with _task_manager():
        a.Apply(gfu.vec, res)
        r0 = rnorm()
        for nit in range(1, 40):
            a.AssembleLinearization(gfu.vec)
            inv = a.mat.Inverse(fes.FreeDofs(True), inverse="sparsecholesky")
            rr = res.CreateVector()
            rr.data = res + a.harmonic_extension_trans * res
            du.data = inv * rr
            du.data += a.harmonic_extension * du
            du.data += a.inner_solve * res
            gfu.vec.data -= du
            a.Apply(gfu.vec, res)
            if rnorm() < rtol * r0:
                break
        fg = ngs.H1(mesh, order=order, dirichlet="bead|magnet|outer|xplane", definedon=mesh.Materials("air"))
        gu, gv = fg.TnT()
        ag = ngs.BilinearForm(fg, symmetric=True)
        ag += ngs.grad(gu) * ngs.grad(gv) * ngs.dx
        ag.Assemble()
        g = ngs.GridFunction(fg)
        g.Set(1, definedon=mesh.Boundaries("bead"))
        rg = -ag.mat * g.vec
        g.vec.data += ag.mat.Inverse(fg.FreeDofs(), inverse="sparsecholesky") * rg
        B = -MU0 * ngs.grad(gfu)
        Tx = (B[0] * B - 0.5 * (B * B) * ngs.CF((1, 0, 0))) / MU0
        Fx = -2 * ngs.Integrate(Tx * ngs.grad(g), mesh, definedon=mesh.Materials("air"), order=2 * order)
        # validity check: with a valid mesh the (polynomial) integrand is integrated exactly at
        # order 2p; curved elements inverted in the cusp between the bead and the contact plane
        # make the result depend on the quadrature (seen at grading 0.3 and some sizes)
        Fx2 = -2 * ngs.Integrate(Tx * ngs.grad(g), mesh, definedon=mesh.Materials("air"), order=2 * order + 2)
    dt = time.perf_counter() - t
    valid = bool(abs(Fx2 - Fx) <= 1e-3 * abs(Fx))
    if debug:
        vol = ngs.Integrate(1.0, mesh, definedon=mesh.Materials("bead"))
        print("  debug: bead volume / exact", vol / (2 / 3 * np.pi * (D / 2) ** 3), "nit", nit, "F0 at order 2p+2", -Fx2)
    return int(fes.ndof), dt, float(-Fx), nit, valid


# ============================================================================ magran
def mg_cylinder(order, res, dim, P):
    """magran, one level: what probe_field does per level (ball means on a probe-resolved mesh)."""
    from magnetics.fem import PermanentMagnet
    from magnetics.solve import FieldModel, _extraction_radii, _probe_level, _probe_radius
    from magnetics.symmetry import find_planes
    from meshes import Cylinder

    m = Cylinder("m0", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 6e-3, 3e-3)
    mats = {"m0": PermanentMagnet((0.0, 1.32, 0.0), 1.0)}
    t = time.perf_counter()
    model = FieldModel(dimension=dim, order=order)
    R = _probe_radius([m], P, True, dim)
    planes, _ = find_planes([m], mats, np.zeros(3), dim)
    rho, ball = _extraction_radii([m], mats, P, dim, R)
    sol, B = _probe_level([m], mats, P, dim, model, order, res, np.zeros(3), planes, R, rho, ball, "", 1e-8)
    return int(sol.dofs), time.perf_counter() - t, B


def mg_cylinder_verified(dim, tol, P, order=None):
    from magnetics.accuracy import Accuracy
    from magnetics.fem import PermanentMagnet
    from magnetics.solve import FieldModel, probe_field
    from meshes import Cylinder

    m = Cylinder("m0", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 6e-3, 3e-3)
    t = time.perf_counter()
    fp = probe_field([m], {"m0": PermanentMagnet((0.0, 1.32, 0.0), 1.0)}, P, model=FieldModel(dimension=dim, order=order),
                     accuracy=Accuracy(field_tolerance=tol, accept_unconverged=True, max_dofs=200_000))
    return fp, time.perf_counter() - t


def _single_level(bodies, mats, dim, order, res, contacts=()):
    from magnetics.fem import MU0 as mu0
    from magnetics.solve import FieldModel, _bead_names, _level
    from magnetics.symmetry import find_planes

    planes, _ = find_planes(bodies, mats, np.zeros(3) / mu0, dim)
    t = time.perf_counter()
    lv = _level(bodies, mats, dim, FieldModel(dimension=dim, order=order), order, res, np.zeros(3), list(contacts),
                "volume", _bead_names(bodies, mats), keep=False, planes=planes, nonlinear_tol=1e-6)
    return lv, time.perf_counter() - t


def bead_scene():
    from magnetics.fem import PermanentMagnet, SoftMagnetic
    from meshes import Cylinder, Sphere

    m = Cylinder("m0", (0.0, -5e-3, 0.0), (0.0, 1.0, 0.0), 4e-3, 10e-3)
    b = Sphere("b0", (0.0, 4e-3, 0.0), 8e-3)
    return [m, b], {"m0": PermanentMagnet((0.0, 1.32, 0.0), 1.05), "b0": SoftMagnetic(700.0)}


# ============================================================================ cases
def case_a(quick):
    import magpylib as magpy

    P = cylinder_probes()
    cyl = magpy.magnet.Cylinder(polarization=(0, 0, 1.32), dimension=(6e-3, 3e-3))
    nref = np.linalg.norm(cyl.getB(P[:, [0, 2, 1]]), axis=1)
    from magnetics.fem import PermanentMagnet
    from magnetics.solve import _extraction_radii, _probe_radius
    from meshes import Cylinder

    mag = Cylinder("m0", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 6e-3, 3e-3)
    rho, _ = _extraction_radii([mag], {"m0": PermanentMagnet((0.0, 1.32, 0.0), 1.0)}, P, "3d",
                               _probe_radius([mag], P, True, "3d"))

    def err(B):
        e = np.abs(np.linalg.norm(B, axis=1) / nref - 1)
        return float(e.max()), float(np.median(e))

    rows = []
    runs = {"axisym": {"ngsolve": [(2, 1e-3), (3, 1e-3), (4, 1e-3), (4, 0.5e-3)],
                       "magran": [(2, 1.0), (2, 2.0), (3, 1.0), (4, 1.0)]},
            "3d": {"ngsolve": [(3, 2e-3), (4, 2e-3), (3, 1e-3)] + ([] if quick else [(4, 1.4e-3)]),
                   # P3 tetrahedra (magnetics.elements) on the curved P2 geometry
                   "magran": [(2, 0.5), (2, 1.0), (2, 1.5)] + ([] if quick else [(2, 2.0)])
                   + [(3, 0.5), (3, 0.75)] + ([] if quick else [(3, 1.0)])}}
    for dim in ("axisym", "3d"):
        ng, mg = runs[dim]["ngsolve"], runs[dim]["magran"]
        for k in range(max(len(ng), len(mg))):   # interleaved: both codes see the same load
            if k < len(ng):
                p, h = ng[k]
                n, dt, B, bnd, Bb, dtb = ngs_cylinder(p, h, dim, P=P, rho=rho)
                emax, emed = err(B)
                rows.append({"code": "ngsolve", "model": dim, "order": p, "h": h, "dofs": n, "seconds": dt,
                             "max_error": emax, "median_error": emed, "load": load(), "boundaries": bnd})
                eb, ebm = err(Bb)
                rows.append({"code": "ngsolve + ball means", "model": dim, "order": p, "h": h, "dofs": n,
                             "seconds": dt + dtb, "max_error": eb, "median_error": ebm, "load": load()})
                print("a ngsolve", dim, p, h, n, f"{dt:.2f}s", f"max {emax:.3%}", f"(ball means {eb:.3%})", flush=True)
            if k < len(mg):
                p, res = mg[k]
                n, dt, B = mg_cylinder(p, res, dim, P)
                emax, emed = err(B)
                rows.append({"code": "magran", "model": dim, "order": p, "resolution": res, "dofs": n, "seconds": dt,
                             "max_error": emax, "median_error": emed, "load": load()})
                print("a magran", dim, p, res, n, f"{dt:.2f}s", f"max {emax:.3%}", flush=True)
        # order None = magran's default (3D: P2 at 2 %, P3 below); P2 at 0.5 % for comparison
        for tol, order in (((0.005, None),) if dim == "axisym" else ((0.02, None), (0.005, 2), (0.005, None))):
            fp, dt = mg_cylinder_verified(dim, tol, P, order)
            nB = np.linalg.norm(fp.B, axis=1)
            emax, emed = err(fp.B)
            rows.append({"code": "magran (verified, probe_field)", "model": dim, "tolerance": tol, "dofs": fp.dofs,
                         "element_order": int(fp.solution.info["order"]), "default_order": order is None,
                         "levels": [list(x) for x in fp.levels], "seconds": dt, "max_error": emax, "median_error": emed,
                         "converged": bool(fp.converged), "max_error_bar": float(np.max(fp.error / nB)),
                         "fraction_covered": float(np.mean(np.abs(nB - nref) <= fp.error)), "load": load()})
            print("a magran verified", dim, tol, f"P{fp.solution.info['order']}", fp.levels, f"{dt:.2f}s", f"max {emax:.3%}", fp.converged, flush=True)
    return {"probes": int(len(P)), "reference": "magpylib 6 closed form (mu_r = 1)", "rows": rows}


def case_b(quick):
    rows = []
    ng = [(2, 1e-3, 100), (3, 2e-3, 100), (3, 1e-3, 300), (4, 2e-3, 100), (4, 1e-3, 300), (4, 0.5e-3, 1000)]
    mg = [(2, 1.0), (2, 2.0), (2, 4.0), (3, 1.0), (3, 2.0), (4, 1.0), (4, 2.0)]
    bodies, mats = bead_scene()
    for k in range(max(len(ng), len(mg))):
        if k < len(ng):
            p, h, hc = ng[k]
            try:
                n, dt, F = ngs_bead(p, h, hc)
                rows.append({"code": "ngsolve", "order": p, "h": h, "contact_refinement": hc, "dofs": n, "seconds": dt,
                             "F": F, "error": abs(F / REF_BEAD_8MM - 1), "load": load()})
                print("b ngsolve", p, h, hc, n, f"{dt:.2f}s", F, flush=True)
            except Exception as exc:  # netgen occasionally fails to mesh a setting: record it
                rows.append({"code": "ngsolve", "order": p, "h": h, "contact_refinement": hc, "failed": str(exc)})
        if k < len(mg):
            p, res = mg[k]
            lv, dt = _single_level(bodies, mats, "axisym", p, res)
            F = float(-lv["force"][1, 1])
            rows.append({"code": "magran", "order": p, "resolution": res, "dofs": lv["dofs"], "seconds": dt, "F": F,
                         "error": abs(F / REF_BEAD_8MM - 1), "load": load()})
            print("b magran", p, res, lv["dofs"], f"{dt:.2f}s", F, flush=True)
    from magnetics.accuracy import Accuracy
    from magnetics.solve import solve_forces

    for tol in (0.01, 0.001):
        t = time.perf_counter()
        ft = solve_forces(bodies, mats, accuracy=Accuracy(tolerance=tol, accept_unconverged=True))
        dt = time.perf_counter() - t
        e = ft.supports[0].F
        rows.append({"code": "magran (verified, solve_forces)", "tolerance": tol, "dofs": ft.dofs, "seconds": dt,
                     "F": e.value, "error_bar": e.error, "converged": e.converged,
                     "error": abs(e.value / REF_BEAD_8MM - 1), "load": load()})
        print("b magran verified", tol, e, f"{dt:.2f}s", flush=True)
    return {"reference_N": REF_BEAD_8MM, "rows": rows}


def case_c(quick):
    rows = []
    # (order, h, contact refinement, grading); grading 0.3 (netgen's default) gives inverted
    # curved elements at the contact for some sizes: flagged by the validity check and excluded
    ng = [(2, 4e-3, 16, 0.3), (2, 3e-3, 32, 0.2), (2, 2.5e-3, 32, 0.15), (3, 3e-3, 32, 0.2)] + \
        ([] if quick else [(3, 2e-3, 32, 0.2)])
    mg = [(2, 0.5), (2, 0.75), (2, 1.0), (2, 1.5), (3, 0.5), (3, 0.75)]
    bodies, mats, contacts = free_chain()
    for k in range(max(len(ng), len(mg))):
        if k < len(ng):
            p, h, hc, gr = ng[k]
            n, dt, F0, nit, ok = ngs_free_chain(p, h, hc, grading=gr)
            rows.append({"code": "ngsolve", "order": p, "h": h, "contact_refinement": hc, "grading": gr, "dofs": n,
                         "seconds": dt, "F0": F0, "newton": nit, "valid": ok, "load": load()})
            print("c ngsolve", p, h, hc, gr, n, f"{dt:.2f}s", F0, nit, "valid" if ok else "INVALID", flush=True)
        if k < len(mg):
            p, res = mg[k]
            lv, dt = _single_level(bodies, mats, "3d", p, res, contacts)
            F0 = float(lv["contacts"][0][2])
            rows.append({"code": "magran", "order": p, "resolution": res, "dofs": lv["dofs"], "seconds": dt, "F0": F0,
                         "newton": lv["newton"], "times": lv["times"], "valid": True, "load": load()})
            print("c magran", p, res, lv["dofs"], f"{dt:.2f}s", F0, flush=True)
    # independent reference: the peer's finest valid solve
    p, h, hc, gr = (3, 2e-3, 64, 0.15) if not quick else (3, 2.5e-3, 32, 0.15)
    n, dt, F0ref, nit, ok = ngs_free_chain(p, h, hc, grading=gr)
    ref = {"code": "ngsolve (reference)", "order": p, "h": h, "contact_refinement": hc, "grading": gr, "dofs": n,
           "seconds": dt, "F0": F0ref, "newton": nit, "valid": ok, "load": load()}
    print("c reference", ref, flush=True)
    from magnetics.solve import solve_forces

    t = time.perf_counter()
    ft = solve_forces(bodies, mats, contacts=contacts)
    dt = time.perf_counter() - t
    e = ft.contacts[0].F0
    rows.append({"code": "magran (verified, solve_forces)", "tolerance": 0.01, "dofs": ft.dofs, "seconds": dt,
                 "F0": e.value, "error_bar": e.error, "converged": e.converged, "valid": True, "timings": {
                     k: v for k, v in ft.timings.items() if k != "levels"}, "load": load()})
    print("c magran verified", e, f"{dt:.2f}s", flush=True)
    for r in rows:
        r["error"] = abs(r["F0"] / F0ref - 1)
    return {"reference": ref, "rows": rows}


def _family(r):
    return (r["code"], r.get("model"), r.get("order", r.get("element_order")))


def envelope(rows, err_key):
    """Per run: the worst error of it and of every finer run (more DOFs) of the same family (code,
    model, element order), so that a coarse run that is right by luck in a non-monotone sequence
    does not count as reaching that accuracy."""
    out = {}
    fams = {}
    for k, r in enumerate(rows):
        if "seconds" in r and r.get("valid", True) and err_key in r:
            fams.setdefault(_family(r), []).append(k)
    for ks in fams.values():
        ks = sorted(ks, key=lambda q: rows[q]["dofs"])
        worst = 0.0
        for q in reversed(ks):
            worst = max(worst, rows[q][err_key])
            out[q] = worst
    return out


def ratios(rows, thresholds, err_key="error", model=None):
    """Fastest wall time of each code whose error envelope is <= threshold, and the ratio."""
    env = envelope(rows, err_key)
    out = []
    for thr in thresholds:
        best = {}
        for code in ("magran", "magran (verified", "ngsolve", "ngsolve + ball means"):
            ts = [rows[q]["seconds"] for q, e in env.items() if e <= thr
                  and (rows[q]["code"] == code or (code.endswith("(verified") and rows[q]["code"].startswith(code)))
                  and (model is None or rows[q].get("model") == model)]
            best[code] = min(ts) if ts else None
        ng = best["ngsolve"]
        out.append({"threshold": thr, "magran_single_level_s": best["magran"], "magran_verified_s": best["magran (verified"],
                    "ngsolve_s": ng, "ngsolve_ball_means_s": best["ngsolve + ball means"],
                    "ratio_single_level": (best["magran"] / ng) if best["magran"] and ng else None,
                    "ratio_verified": (best["magran (verified"] / ng) if best["magran (verified"] and ng else None})
    return out


def plot(res, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 4, figsize=(21, 5))
    sty = {"magran": ("-", "C0"), "ngsolve": ("--", "C3"), "ngsolve + ball means": (":", "C1")}
    mark = {1: "x", 2: "o", 3: "D", 4: "v"}  # marker per element order, line style and colour per code
    for a, dim in zip(ax[:2], ("axisym", "3d")):
        if "a" not in res:
            a.set_visible(False)
            continue
        rows = [r for r in res["a"]["rows"] if r.get("model") == dim]
        for code in ("magran", "ngsolve", "ngsolve + ball means"):
            for p in sorted({r["order"] for r in rows if r["code"] == code}):
                rr = sorted([r for r in rows if r["code"] == code and r["order"] == p], key=lambda r: r["seconds"])
                a.loglog([r["seconds"] for r in rr], [r["max_error"] for r in rr], sty[code][0], marker=mark.get(p, "o"),
                         color=sty[code][1], alpha=0.8, label=f"{code} P{p}")
        for r in rows:
            if r["code"].startswith("magran (verified"):
                p = r.get("element_order", 2)
                a.loglog(r["seconds"], r["max_error"], "*" if p == 2 else "P", ms=14, color="C2" if p == 2 else "C4",
                         label=f"magran P{p} verified to {r['tolerance']:.1%}" + ("" if r["converged"] else " (not)"))
        a.axhline(0.02 if dim == "3d" else 0.005, color="k", lw=0.8, ls=":")
        a.set_xlabel("wall time incl. meshing (s)")
        a.set_ylabel("worst relative |B| error over 60 probes (vs magpylib)")
        a.set_title(f"(a) cylinder magnet field, {dim}")
        errs = [r["max_error"] for r in rows if r.get("max_error", 0) > 0]
        if errs:  # room for the large markers of the verified runs at the extremes
            a.set_ylim(0.4 * min(errs), (40.0 if dim == "3d" else 2.5) * max(errs))  # 3D: legend above the data
        a.legend(fontsize=7, loc="upper left" if dim == "3d" else "best", ncol=2 if dim == "3d" else 1)
    a = ax[2]
    rows = res["b"]["rows"] if "b" in res else []
    for code in ("magran", "ngsolve"):
        for p in sorted({r["order"] for r in rows if r["code"] == code and "dofs" in r}):
            rr = sorted([r for r in rows if r["code"] == code and r.get("order") == p and "seconds" in r],
                        key=lambda r: r["seconds"])
            a.loglog([r["seconds"] for r in rr], [max(r["error"], 1e-6) for r in rr], sty[code][0], marker=mark.get(p, "o"),
                     color=sty[code][1], alpha=0.8, label=f"{code} P{p}")
    for r in rows:
        if r["code"].startswith("magran (verified"):
            a.loglog(r["seconds"], max(r["error"], 1e-6), "*", ms=14, color="C2", label=f"magran verified {r['tolerance']:.1%}")
    a.set_xlabel("wall time incl. meshing (s)")
    a.set_ylabel("|F / 4.6955 N - 1|")
    a.set_title("(b) 8 mm bead on magnet, axisym force")
    a.legend(fontsize=7)
    a = ax[3]
    rows = res["c"]["rows"] if "c" in res else []
    for code in ("magran", "ngsolve"):
        for p in sorted({r["order"] for r in rows if r["code"] == code}):
            rr = sorted([r for r in rows if r["code"] == code and r["order"] == p and r.get("valid", True)],
                        key=lambda r: r["seconds"])
            a.loglog([r["seconds"] for r in rr], [max(r["error"], 1e-5) for r in rr], sty[code][0], marker=mark.get(p, "o"),
                     color=sty[code][1], alpha=0.8, label=f"{code} P{p}")
    bad = [r for r in rows if not r.get("valid", True)]
    if bad:
        a.loglog([r["seconds"] for r in bad], [max(r["error"], 1e-5) for r in bad], "x", color="C3", ms=9,
                 label="ngsolve, invalid mesh (excluded)")
    for r in rows:
        if r["code"].startswith("magran (verified"):
            a.loglog(r["seconds"], max(r["error"], 1e-5), "*", ms=14, color="C2", label="magran verified 1 %")
    a.set_xlabel("wall time incl. meshing (s)")
    a.set_ylabel("|F0 / F0_ref - 1| (ref: NGSolve finest)")
    if "c" in res:
        a.set_title(f"(c) free chain F0, 3D, 440C (ref: NGSolve {res['c']['reference']['F0']:.4f} N)")
    a.legend(fontsize=7)
    from matplotlib.ticker import FuncFormatter

    def _label_2_5(v, _pos):  # minor ticks: label only 2 and 5 x 10^n (no overlapping labels)
        m = v / 10 ** np.floor(np.log10(v) + 1e-9)
        return f"{v:g}" if round(m) in (2, 5) and abs(m - round(m)) < 1e-6 else ""

    for a in ax:
        a.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        a.xaxis.set_minor_formatter(FuncFormatter(_label_2_5))
    fig.suptitle(f"magran vs NGSolve {res.get('ngsolve_version', '')} ({res.get('ngsolve_threads', 2)} thread(s)), same "
                 f"machine and run (load average {res['load_start']}-{res['load_end']} on 2 cores)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--replot", action="store_true")
    ap.add_argument("--cases", default="abc")
    ap.add_argument("--ngsolve-threads", type=int, default=2, help="NGSolve TaskManager threads (1: none)")
    ap.add_argument("--out", default="peer_fem", help="result file stem in benchmarks/results/")
    args = ap.parse_args(argv)
    NGS_THREADS[0] = args.ngsolve_threads
    path = OUT / f"{args.out}.json"
    if args.replot:
        plot(json.loads(path.read_text()), OUT / f"{args.out}.png")
        return
    import ngsolve  # noqa: F401  (import times excluded from both codes)
    import magnetics.solve  # noqa: F401
    import skfem  # noqa: F401

    res = json.loads(path.read_text()) if path.exists() and args.cases != "abc" else {}
    res["load_start"] = load()
    res["ngsolve_version"] = ngsolve.__version__
    res["ngsolve_threads"] = args.ngsolve_threads
    for c, fn in (("a", case_a), ("b", case_b), ("c", case_c)):
        if c in args.cases:
            res[c] = fn(args.quick)
            path.write_text(json.dumps(res, indent=1, default=float))
    res["load_end"] = load()
    res["ratios"] = {}
    if "a" in res:
        res["ratios"]["a_axisym_max_error"] = ratios(res["a"]["rows"], [0.02, 0.01, 0.005, 0.002], "max_error", "axisym")
        res["ratios"]["a_3d_max_error"] = ratios(res["a"]["rows"], [0.02, 0.01, 0.005, 0.002, 0.001, 0.0005],
                                                 "max_error", "3d")
    if "b" in res:
        res["ratios"]["b_force"] = ratios(res["b"]["rows"], [0.01, 0.005, 0.002, 0.001, 0.0005])
    if "c" in res:
        res["ratios"]["c_F0"] = ratios(res["c"]["rows"], [0.02, 0.01, 0.005, 0.002])
    path.write_text(json.dumps(res, indent=1, default=float))
    plot(res, OUT / f"{args.out}.png")
    print(json.dumps(res["ratios"], indent=1))


if __name__ == "__main__":
    main()

"""gmsh scene meshes: region measures, conformal contacts, gap grading, Kelvin ball, bad input.

References are exact geometric measures (pi R^2, 4/3 pi R^3, 2 pi int r dA = body volume in
axisym); straight-sided elements inscribed in curved surfaces lose O((h/R)^2) of area/volume,
hence the 1-2 % tolerances.
"""
import numpy as np
import pytest

from meshes import Cuboid, Cylinder, MeshError, Rectangle, Sphere, build_mesh

MAG = Cylinder("magnet", (0.0, -5e-3, 0.0), (0.0, 1.0, 0.0), 4e-3, 10e-3)
BEAD = Sphere("bead", (0.0, 4e-3, 0.0), 8e-3)


def measures(sm, weight_r=False):
    m = sm.mesh
    dim = m.p.shape[0]
    out = {}
    for k, el in sm.regions.items():
        vol = np.abs(m.mapping().detDF(np.full((dim, 1), 1.0 / (dim + 1)), el))[:, 0] / (2 if dim == 2 else 6)
        if weight_r:
            rc = m.p[0, m.t[:, el]].mean(axis=0)  # exact for the linear weight r on a triangle
            vol = 2 * np.pi * rc * vol
        out[k] = vol.sum()
    return out


def test_planar_areas_and_contact():
    sm = build_mesh([MAG, BEAD], "planar", resolution=1)
    a = measures(sm)
    assert a["magnet"] == pytest.approx(4e-3 * 10e-3, rel=1e-12)
    assert a["bead"] == pytest.approx(np.pi * 4e-3**2, rel=1e-2)
    assert sm.contacts and np.allclose(sm.contacts[0][2], 0.0, atol=1e-12)
    assert sm.boundaries["outer"].size > 0 and not sm.kelvin


def test_axisym_volumes_by_pappus():
    """2 pi int r dA over each region equals the 3D body volume (Pappus)."""
    sm = build_mesh([MAG, BEAD], "axisym", resolution=2)
    v = measures(sm, weight_r=True)
    assert v["magnet"] == pytest.approx(np.pi * 2e-3**2 * 10e-3, rel=1e-12)
    assert v["bead"] == pytest.approx(4 / 3 * np.pi * 4e-3**3, rel=1e-2)
    assert np.all(sm.mesh.p[0] >= -1e-15)
    assert sm.boundaries["axis"].size > 0


def _contact_is_conformal(sm, point):
    m = sm.mesh
    d = np.linalg.norm(m.p - np.asarray(point)[:, None], axis=0)
    node = int(np.argmin(d))
    assert d[node] < 1e-12, "the contact point must be a mesh node"
    touching = {k for k, el in sm.regions.items() if np.any(m.t[:, el] == node)}
    return touching


def test_axisym_contact_node_shared():
    sm = build_mesh([MAG, BEAD], "axisym", resolution=1)
    assert {"magnet", "bead"} <= _contact_is_conformal(sm, [0.0, 0.0])


def test_3d_touching_chain_conformal_and_volumes():
    """Two beads touching along x, each resting on a magnet: contacts are shared mesh nodes."""
    R = 4e-3
    bodies = [Sphere("b0", (0, R, 0), 2 * R), Sphere("b1", (2 * R, R, 0), 2 * R),
              Cylinder("m0", (0, -5e-3, 0), (0, 1, 0), 4e-3, 10e-3)]
    sm = build_mesh(bodies, "3d", resolution=0.6)
    pairs = {tuple(sorted(c[:2])) for c in sm.contacts}
    assert pairs == {("b0", "b1"), ("b0", "m0")}
    assert {"b0", "b1"} <= _contact_is_conformal(sm, [R, R, 0.0])
    assert {"b0", "m0"} <= _contact_is_conformal(sm, [0.0, 0.0, 0.0])
    v = measures(sm)
    assert v["b0"] == pytest.approx(4 / 3 * np.pi * R**3, rel=3e-2)  # coarse: ~12 facets per great circle
    assert v["m0"] == pytest.approx(np.pi * 2e-3**2 * 10e-3, rel=3e-2)


def test_gap_detected_and_graded():
    """A 50 um gap is reported and the elements at its midpoint are no larger than a few gap widths."""
    gap = 50e-6
    bead = Sphere("bead", (0.0, 4e-3 + gap, 0.0), 8e-3)
    sm = build_mesh([MAG, bead], "axisym", resolution=1)
    assert not sm.contacts and len(sm.gaps) == 1
    assert sm.gaps[0][2] == pytest.approx(gap, rel=1e-6)
    m = sm.mesh
    mid = np.array([0.0, gap / 2])
    cen = m.p[:, m.t].mean(axis=1)
    near = np.argsort(np.linalg.norm(cen - mid[:, None], axis=0))[:5]
    edge = max(np.linalg.norm(m.p[:, m.t[i, k]] - m.p[:, m.t[j, k]]) for k in near for i in range(3) for j in range(i))
    assert edge < 4 * max(gap, sm.sizes["h_contact"])


@pytest.mark.parametrize("model", ["planar", "axisym", "3d"])
def test_kelvin_ball_closes_the_mesh(model):
    """With the Kelvin ball the mesh has no outer boundary: every outer-surface facet is shared."""
    sm = build_mesh([MAG], model, resolution=0.5, kelvin=True)
    assert sm.kelvin and sm.boundaries["outer"].size == 0
    bf = sm.mesh.boundary_facets()
    if model == "axisym":
        assert np.setdiff1d(bf, sm.boundaries["axis"]).size == 0
    else:
        assert bf.size == 0
    c = sm.mesh.p[:, sm.kelvin_center_node]
    assert np.allclose(c, sm.center, atol=1e-12)
    assert sm.physical_elements.size == sm.mesh.t.shape[1] - sm.regions["kelvin"].size


def test_meshio_export_physical_part(tmp_path):
    sm = build_mesh([MAG, BEAD], "axisym", resolution=1, kelvin=True)
    m = sm.to_meshio()
    assert m.cells[0].data.shape[0] == sm.physical_elements.size
    m.write(tmp_path / "scene.vtu")
    assert (tmp_path / "scene.vtu").stat().st_size > 0


def test_overlap_rejected_naming_bodies():
    bead = Sphere("bead", (0.0, 3e-3, 0.0), 8e-3)  # sinks 1 mm into the magnet
    for model in ("axisym", "planar"):
        with pytest.raises(ValueError, match="overlap") as ei:
            build_mesh([MAG, bead], model)
        assert "magnet" in str(ei.value) and "bead" in str(ei.value)


def test_sub_micron_gap_rejected():
    """OCC merges gaps below ~0.5 um into a contact node (measured); the builder refuses them."""
    for gap in (5e-7, 1e-9):
        with pytest.raises(ValueError, match="apart"):
            build_mesh([MAG, Sphere("bead", (0.0, 4e-3 + gap, 0.0), 8e-3)], "axisym")
    sm = build_mesh([MAG, Sphere("bead", (0.0, 4e-3 + 1e-6, 0.0), 8e-3)], "axisym", resolution=0.5)
    nb, nm = (set(np.unique(sm.mesh.t[:, sm.regions[k]])) for k in ("bead", "magnet"))
    assert not nb & nm and sm.gaps[0][2] == pytest.approx(1e-6, rel=1e-6)


def test_model_shape_checks():
    with pytest.raises(ValueError, match="axis"):
        build_mesh([MAG, Sphere("bead", (1e-3, 4e-3, 0.0), 8e-3)], "axisym")
    with pytest.raises(ValueError, match="not axisymmetric"):
        build_mesh([Cuboid("c", (0, 0, 0), (1e-3, 1e-3, 1e-3))], "axisym")
    with pytest.raises(ValueError, match="planar only"):
        build_mesh([Rectangle("r", (0, 0), (1e-3, 1e-3))], "3d")
    with pytest.raises(ValueError, match="model"):
        build_mesh([MAG], "2d")
    with pytest.raises(ValueError, match="unique"):
        build_mesh([MAG, MAG], "axisym")
    with pytest.raises(ValueError, match="outer_radius"):
        build_mesh([MAG], "axisym", outer_radius=1e-3)
    with pytest.raises(ValueError, match="resolution"):
        build_mesh([MAG], "axisym", resolution=0)
    assert issubclass(MeshError, ValueError)


@pytest.mark.parametrize("kw", [dict(diameter=0.0), dict(height=-1e-3), dict(diameter=float("nan"))])
def test_bad_sizes_rejected(kw):
    args = dict(name="m", center=(0, 0, 0), axis=(0, 1, 0), diameter=4e-3, height=10e-3)
    args.update(kw)
    with pytest.raises(ValueError, match="m"):
        Cylinder(**args)


def test_bad_geometry_values():
    with pytest.raises(ValueError, match="zero vector"):
        Cylinder("m", (0, 0, 0), (0, 0, 0), 4e-3, 10e-3)
    with pytest.raises(ValueError, match="size_y"):
        Cuboid("c", (0, 0, 0), (1e-3, 0.0, 1e-3))
    with pytest.raises(ValueError, match="reserved"):
        Sphere("air", (0, 0, 0), 1e-3)
    with pytest.raises(ValueError, match="3"):
        Sphere("s", (0, 0), 1e-3)
    c = Cylinder("m", (0, 0, 0), (0, 2, 0), 4e-3, 10e-3)
    assert c.axis == (0.0, 1.0, 0.0)


def test_meshing_works_outside_the_main_thread():
    """Sweeps mesh inside dask worker threads: gmsh must not install its SIGINT handler there."""
    import threading

    from meshes.builders import build_mesh
    from meshes.geometry import Sphere

    out = {}

    def work():
        try:
            out["mesh"] = build_mesh([Sphere(center=(0, 0, 0), diameter=0.01, name="b")], "axisym", resolution=0.5)
        except Exception as exc:  # reported below
            out["error"] = exc

    t = threading.Thread(target=work)
    t.start()
    t.join()
    assert "error" not in out, out.get("error")
    assert out["mesh"].mesh.t.shape[1] > 10


def test_curved_mesh_represents_the_sphere():
    """Second-order (isoparametric) elements: a coarse sphere's volume is within 0.2 % of 4/3 pi a^3
    where the straight-sided mesh of the same vertices is several % small."""
    from skfem import Basis, ElementTetP1

    a = 1e-3
    err = {}
    for curved in (False, True):
        sm = build_mesh([Sphere("s", (0, 0, 0), 2 * a)], "3d", resolution=0.5, kelvin=True, curved=curved)
        b = Basis(sm.mesh, ElementTetP1(), elements=sm.regions["s"], intorder=4)
        err[curved] = abs(b.dx.sum() / (4 / 3 * np.pi * a ** 3) - 1)
    assert err[True] < 2e-3 < 0.02 < err[False], err


def test_mirror_planes_cut_the_mesh():
    """planes = ('x', 'z'): only x >= 0, z >= 0 is meshed; bodies entirely beyond are absent, the
    plane facets are tagged and no vertex lies beyond a plane."""
    R = 4e-3
    bodies = [Sphere("b0", (-R, 0, 0), 2 * R), Sphere("b1", (R, 0, 0), 2 * R)]
    sm = build_mesh(bodies, "3d", resolution=0.5, kelvin=True, planes=("x", "z"))
    assert sm.absent == ("b0",) and [b.name for b in sm.bodies] == ["b1"]
    assert sm.boundaries["plane_x"].size > 0 and sm.boundaries["plane_z"].size > 0
    assert sm.mesh.p[0].min() >= -1e-12 and sm.mesh.p[2].min() >= -1e-12
    assert sm.contacts and np.allclose(sm.contacts[0][2], 0, atol=1e-12)
    with pytest.raises(ValueError, match="mirror plane"):
        build_mesh([Sphere("b", (0, 0, 0), 2 * R)], "axisym", planes=("x",))


def test_surface_distance_against_sampled_surfaces():
    """meshes.geometry.surface_distance (used to size the probes' averaging balls) against the
    minimum distance to dense samples of each surface (cylinder: lateral + caps; box; sphere)."""
    from meshes.geometry import surface_distance

    rng = np.random.default_rng(1)
    P = rng.uniform(-6e-3, 6e-3, (40, 3))
    u, v = rng.uniform(0, 1, (2, 20000))
    cyl = Cylinder("c", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 4e-3, 3e-3)
    th = 2 * np.pi * u
    lat = np.column_stack([2e-3 * np.cos(th), -1.5e-3 + 3e-3 * v, 2e-3 * np.sin(th)])
    rr = 2e-3 * np.sqrt(v)
    caps = np.vstack([np.column_stack([rr * np.cos(th), np.full_like(rr, s), rr * np.sin(th)]) for s in (-1.5e-3, 1.5e-3)])
    box = Cuboid("b", (0.0, 0.0, 0.0), (4e-3, 2e-3, 3e-3))
    faces = []
    for a in range(3):
        for sgn in (-1, 1):
            f = rng.uniform(-0.5, 0.5, (8000, 3)) * np.array(box.size)
            f[:, a] = sgn * box.size[a] / 2
            faces.append(f)
    sph = Sphere("s", (1e-3, 0.0, 0.0), 5e-3)
    d = rng.normal(size=(20000, 3))
    sp_pts = np.array(sph.center) + sph.radius * d / np.linalg.norm(d, axis=1, keepdims=True)
    for body, S in ((cyl, np.vstack([lat, caps])), (box, np.vstack(faces)), (sph, sp_pts)):
        dist, _ = surface_distance(body, P)
        brute = np.min(np.linalg.norm(P[:, None, :] - S[None], axis=2), axis=1)
        assert np.all(dist <= brute + 1e-9) and np.all(brute - dist < 1.5e-4), (body.name, np.max(brute - dist))


def test_curved_mesh_bases_equal_those_of_the_plain_mapping():
    """The curved meshes remember the last Jacobian (one computation per basis instead of one per
    basis function): the basis gradients and weights equal those of scikit-fem's own mapping."""
    from skfem import Basis, ElementTetP2
    from skfem.mapping import MappingIsoparametric

    sm = build_mesh([Sphere("s", (0.0, 0.0, 0.0), 2e-3)], "3d", resolution=0.5, curved=True)
    mesh = sm.mesh
    plain = MappingIsoparametric(mesh, mesh.elem(), mesh.bndelem)
    b1 = Basis(mesh, ElementTetP2(), intorder=4)
    b2 = Basis(mesh, ElementTetP2(), mapping=plain, intorder=4)
    assert np.array_equal(b1.dx, b2.dx)
    for f1, f2 in zip(b1.basis, b2.basis):
        assert np.array_equal(f1[0].grad, f2[0].grad)

"""The ``[layout]`` scene section: regular bead/magnet arrangements expanded into explicit bodies.

A layout is a short description of the experimental structures of SPEC §2 (straight chains and
the Gamma structure, one magnet under each bead) that expands into the explicit ``[[magnets]]``
and ``[[beads]]`` tables of the geometry format read by :mod:`pipelines.geometry_scene`.

Coordinates follow the thesis: x along the chain, y vertical (up, normal to the substrate),
z transverse. The magnets' top faces lie in the plane ``y = 0``; bead centres are at
``y = magnet_gap``. A chain is centred on ``x = 0`` (a single bead sits on the y axis, so the
automatic model choice can use the axisymmetric solver); the Gamma structure has its corner
bead at the origin, arm 1 along -x and arm 2 along +z.

Scene syntax
------------
.. code-block:: toml

    [layout]
    kind = "chain"              # chain | gamma
    count = 2                   # number of beads (gamma: total, corner counted once)
    arms = [5, 5]               # gamma only: beads per arm including the corner (optional)
    diameter = "15.875 mm"      # bead diameter
    polarity = "alternating"    # alternating | aligned (magnet polarisation +y / -y)
    magnet_gap = "contact"      # bead centre to magnet top face, or "contact" (= bead radius)
    bead_gap = 0.0              # surface-to-surface gap between neighbouring beads (default 0: touching)
    [layout.magnet]
    shape = "cylinder"          # cylinder (diameter, height) | cuboid (size) | rectangle (size, planar)
    diameter = "4 mm"
    height = "10 mm"
    remanence = "1.32 T"
    mu_r = 1.05
    [layout.bead]
    mu_r = 700                  # linear, or bh = "440C" | "table.csv" (nonlinear)
    material = "440C"           # elastic constants for later stages (optional)
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from .quantities import parse_quantity
from .scene_io import check_keys, choice, require

LAYOUT_KEYS = ("kind", "count", "arms", "diameter", "polarity", "magnet_gap", "bead_gap", "magnet", "bead")
MAGNET_KEYS = ("shape", "diameter", "height", "size", "remanence", "mu_r", "material")
BEAD_KEYS = ("mu_r", "bh", "material", "diameter")


@dataclass(frozen=True)
class Layout:
    """An expanded layout: explicit bodies plus the bead-contact graph.

    Attributes
    ----------
    kind : str
        ``"chain"`` or ``"gamma"``.
    magnets, beads : tuple of dict
        Tables in the geometry format of :mod:`pipelines.geometry_scene` (SI numbers).
    contacts : tuple of (int, int)
        Neighbouring bead pairs ``(i, j)`` (bead indices), ordered so that ``j`` lies on the far
        side from bead 0 (the driven end).
    pitch : float
        Centre-to-centre distance of neighbouring beads, m.
    """

    kind: str
    magnets: tuple
    beads: tuple
    contacts: tuple
    pitch: float
    polarity: str
    magnet_gap: float
    bead_gap: float
    meta: dict = field(default_factory=dict)


def _length(value, key: str, *, allow_zero: bool = False) -> float:
    """Parse a length (SI or with units); reject non-finite, negative and (unless allowed) zero values."""
    x = parse_quantity(value, "length", key=key)
    ok = math.isfinite(x) and (x >= 0 if allow_zero else x > 0)
    if not ok:
        raise ValueError(f"{key} = {value!r}: must be a length {'>= 0' if allow_zero else '> 0'}")
    return x


def _magnet_template(tpl: Mapping[str, Any]) -> dict:
    check_keys(tpl, MAGNET_KEYS, "layout.magnet")
    shape = choice(tpl.get("shape", "cylinder"), ("cylinder", "cuboid", "rectangle"), "layout.magnet.shape")
    out: dict[str, Any] = {"shape": shape}
    if shape == "cylinder":
        out["diameter"] = _length(require(tpl, "diameter", "layout.magnet"), "layout.magnet.diameter")
        out["height"] = _length(require(tpl, "height", "layout.magnet"), "layout.magnet.height")
        width, height = out["diameter"], out["height"]
    else:
        size = require(tpl, "size", "layout.magnet")
        n = 3 if shape == "cuboid" else 2
        if not isinstance(size, (list, tuple)) or len(size) != n:
            raise ValueError(f"layout.magnet.size = {size!r}: a {shape} needs {n} lengths")
        out["size"] = [_length(s, f"layout.magnet.size[{k}]") for k, s in enumerate(size)]
        width, height = out["size"][0], out["size"][1]
    out["remanence"] = parse_quantity(tpl.get("remanence", 1.32), "field", key="layout.magnet.remanence")
    if not out["remanence"] > 0:
        raise ValueError(f"layout.magnet.remanence = {tpl.get('remanence')!r}: must be > 0 T")
    out["mu_r"] = float(tpl.get("mu_r", 1.05))
    if not out["mu_r"] > 0:
        raise ValueError(f"layout.magnet.mu_r = {out['mu_r']!r}: must be > 0")
    if "material" in tpl:
        out["material"] = tpl["material"]
    return out, width, height


def _bead_template(tpl: Mapping[str, Any]) -> dict:
    check_keys(tpl, BEAD_KEYS, "layout.bead")
    out: dict[str, Any] = {}
    if "mu_r" in tpl and "bh" in tpl:
        raise ValueError("layout.bead: give either mu_r (linear) or bh (nonlinear curve), not both")
    if "bh" in tpl:
        out["bh"] = tpl["bh"]
    else:
        mu = float(tpl.get("mu_r", 700.0))
        if not mu > 0:
            raise ValueError(f"layout.bead.mu_r = {tpl.get('mu_r')!r}: must be > 0")
        out["mu_r"] = mu
    if "material" in tpl:
        out["material"] = tpl["material"]
    return out


def expand_layout(section: Mapping[str, Any]) -> Layout:
    """Expand a ``[layout]`` table into explicit magnets and beads.

    Parameters
    ----------
    section : mapping
        The ``[layout]`` table (numbers in SI or strings with units).

    Returns
    -------
    Layout

    Raises
    ------
    ValueError
        Unknown key, ``count < 1``, non-positive sizes, a bead overlapping its magnet
        (``magnet_gap`` below the bead radius), neighbouring magnets overlapping (magnet wider
        than the bead pitch), negative ``bead_gap``; the message names the key and value.
    """
    check_keys(section, LAYOUT_KEYS, "layout")
    kind = choice(section.get("kind", "chain"), ("chain", "gamma"), "layout.kind")
    count = require(section, "count", "layout")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"layout.count = {count!r}: must be an integer >= 1")
    diameter = _length(require(section, "diameter", "layout"), "layout.diameter")
    radius = 0.5 * diameter
    polarity = choice(section.get("polarity", "alternating"), ("alternating", "aligned"), "layout.polarity")
    gap_raw = section.get("magnet_gap", "contact")
    if isinstance(gap_raw, str) and gap_raw.strip().lower() == "contact":
        magnet_gap = radius
    else:
        magnet_gap = parse_quantity(gap_raw, "length", key="layout.magnet_gap")
        if magnet_gap < radius * (1.0 - 1e-12):
            raise ValueError(f"layout.magnet_gap = {gap_raw!r}: the bead centre must be at least one bead radius "
                             f"({radius:.6g} m) above the magnet top face, else the bead overlaps its magnet; "
                             "use \"contact\" for beads resting on the magnets")
        magnet_gap = max(magnet_gap, radius)
    bead_gap = parse_quantity(section.get("bead_gap", 0.0), "length", key="layout.bead_gap")
    if not (bead_gap >= 0 and math.isfinite(bead_gap)):
        raise ValueError(f"layout.bead_gap = {section.get('bead_gap')!r}: must be >= 0 (0 = touching beads)")
    pitch = diameter + bead_gap

    magnet_tpl, width, height = _magnet_template(section.get("magnet", {}))
    if width > pitch * (1.0 + 1e-12):
        raise ValueError(f"layout.magnet width {width:.6g} m exceeds the bead pitch {pitch:.6g} m: "
                         "neighbouring magnets would overlap")
    bead_tpl = _bead_template(section.get("bead", {}))
    if "diameter" in section.get("bead", {}):
        raise ValueError("layout.bead.diameter: give the bead diameter as layout.diameter")

    # grid positions (ix, iz) of each bead; bead 0 is the driven end
    if kind == "chain":
        grid = [(i - 0.5 * (count - 1), 0.0) for i in range(count)]
        parity = list(range(count))
        contacts = tuple((i, i + 1) for i in range(count - 1))
        arms = (count,)
    else:
        arms_raw = section.get("arms")
        if arms_raw is None:
            if count % 2 == 0 or count < 3:
                raise ValueError(f"layout.count = {count}: a gamma with equal arms needs an odd count >= 3 "
                                 "(or give layout.arms = [n1, n2])")
            arms = ((count + 1) // 2, (count + 1) // 2)
        else:
            if (not isinstance(arms_raw, (list, tuple)) or len(arms_raw) != 2
                    or not all(isinstance(a, int) and not isinstance(a, bool) and a >= 2 for a in arms_raw)):
                raise ValueError(f"layout.arms = {arms_raw!r}: expected two integers >= 2 (beads per arm, corner included)")
            arms = tuple(arms_raw)
            if arms[0] + arms[1] - 1 != count:
                raise ValueError(f"layout.arms = {list(arms)} holds {arms[0] + arms[1] - 1} beads but layout.count = {count}")
        n1, n2 = arms
        grid = [(-(n1 - 1 - i), 0.0) for i in range(n1)] + [(0.0, float(j)) for j in range(1, n2)]
        parity = [n1 - 1 - i for i in range(n1)] + list(range(1, n2))
        contacts = tuple((i, i + 1) for i in range(n1 - 1)) + ((n1 - 1, n1),) + tuple((n1 + k, n1 + k + 1) for k in range(n2 - 2))

    magnets, beads = [], []
    for k, ((gx, gz), par) in enumerate(zip(grid, parity)):
        x, z = gx * pitch, gz * pitch
        sign = (-1.0) ** par if polarity == "alternating" else 1.0
        m = dict(magnet_tpl)
        m["center"] = [x, -0.5 * height, z]
        m["axis"] = [0.0, sign, 0.0]
        magnets.append(m)
        b = dict(bead_tpl)
        b["center"] = [x, magnet_gap, z]
        b["diameter"] = diameter
        beads.append(b)
    return Layout(kind=kind, magnets=tuple(magnets), beads=tuple(beads), contacts=contacts, pitch=pitch,
                  polarity=polarity, magnet_gap=magnet_gap, bead_gap=bead_gap, meta={"arms": arms})


def apply_layout(scene: Mapping[str, Any]) -> tuple[dict, Layout | None]:
    """Return a copy of ``scene`` with ``[layout]`` replaced by explicit ``magnets``/``beads``.

    Explicit ``[[magnets]]``/``[[beads]]`` given next to a layout are kept and appended after the
    layout's bodies (e.g. an extra magnet). Returns ``(scene_dict, layout or None)``.
    """
    out = {k: v for k, v in scene.items() if k != "layout"}
    if "layout" not in scene:
        return out, None
    lay = expand_layout(scene["layout"])
    out["magnets"] = [dict(m) for m in lay.magnets] + [dict(m) for m in scene.get("magnets", [])]
    out["beads"] = [dict(b) for b in lay.beads] + [dict(b) for b in scene.get("beads", [])]
    return out, lay

"""``[layout]`` expansion: positions, polarities and contact graph of chains and Gamma structures.

References: the geometry of SPEC §2 (beads touching, one magnet under each bead, magnet top
faces at y = 0, bead centre ``magnet_gap`` above) -- checked by distances between bodies,
which are exact (tolerance: round-off 1e-12 m).
"""
import math

import numpy as np
import pytest

from pipelines.layout import apply_layout, expand_layout

BASE = {"kind": "chain", "count": 4, "diameter": "15.875 mm", "polarity": "alternating", "magnet_gap": "contact",
        "magnet": {"shape": "cylinder", "diameter": "4 mm", "height": "10 mm", "remanence": "1.32 T", "mu_r": 1.05},
        "bead": {"mu_r": 700}}


def _lay(**kw):
    d = dict(BASE)
    d.update(kw)
    return expand_layout(d)


def test_chain_beads_touch_and_rest_on_magnets():
    lay = _lay()
    R = 15.875e-3 / 2
    c = np.array([b["center"] for b in lay.beads])
    assert np.allclose(np.diff(c[:, 0]), 2 * R, atol=1e-12)       # touching neighbours
    assert np.allclose(c[:, 1], R, atol=1e-12)                     # resting on top faces (y = 0)
    assert abs(c[:, 0].mean()) < 1e-12                             # centred chain
    for m, b in zip(lay.magnets, lay.beads):
        top = m["center"][1] + m["height"] / 2
        assert top == pytest.approx(0.0, abs=1e-15)
        assert m["center"][0] == b["center"][0] and m["center"][2] == b["center"][2]
    assert [m["axis"][1] for m in lay.magnets] == [1.0, -1.0, 1.0, -1.0]
    assert lay.contacts == ((0, 1), (1, 2), (2, 3))


def test_aligned_polarity_and_gaps():
    lay = _lay(polarity="aligned", magnet_gap="10 mm", bead_gap="1 mm")
    assert all(m["axis"] == [0.0, 1.0, 0.0] for m in lay.magnets)
    c = np.array([b["center"] for b in lay.beads])
    assert np.allclose(np.diff(c[:, 0]), 15.875e-3 + 1e-3)
    assert np.allclose(c[:, 1], 10e-3)


def test_single_bead_on_axis():
    lay = _lay(count=1, diameter=8e-3)
    assert lay.beads[0]["center"] == [0.0, 4e-3, 0.0]
    assert lay.contacts == ()


def test_gamma_two_perpendicular_arms_share_corner():
    lay = expand_layout(dict(BASE, kind="gamma", count=9))
    c = np.array([b["center"] for b in lay.beads])
    assert len(c) == 9
    corner = c[4]
    assert np.allclose(corner, [0.0, 15.875e-3 / 2, 0.0])
    arm1, arm2 = c[:5] - corner, c[4:] - corner
    assert np.allclose(arm1[:, 2], 0) and np.allclose(arm2[:, 0], 0)  # perpendicular arms
    d = np.linalg.norm(c[:, None, :] - c[None, :, :], axis=-1)
    for i, j in lay.contacts:
        assert d[i, j] == pytest.approx(15.875e-3)
    d[np.eye(9, dtype=bool)] = np.inf
    assert d.min() >= 15.875e-3 * (1 - 1e-12)                       # no overlap anywhere
    assert len(lay.contacts) == 8
    # alternating along both arms: neighbours have opposite polarisation
    for i, j in lay.contacts:
        assert lay.magnets[i]["axis"][1] == -lay.magnets[j]["axis"][1]
    assert expand_layout(dict(BASE, kind="gamma", count=7, arms=[5, 3])).meta["arms"] == (5, 3)


def test_apply_layout_merges_explicit_bodies():
    scene = {"layout": dict(BASE, count=2), "beads": [{"center": [0, 0.05, 0], "diameter": 0.01, "mu_r": 100}]}
    out, lay = apply_layout(scene)
    assert "layout" not in out and len(out["beads"]) == 3 and len(out["magnets"]) == 2
    assert apply_layout({"beads": []})[1] is None


@pytest.mark.parametrize("bad, match", [
    ({"count": 0}, "count"),
    ({"count": 2.5}, "count"),
    ({"diameter": "-1 mm"}, "diameter"),
    ({"magnet_gap": "3 mm"}, "magnet_gap"),
    ({"polarity": "random"}, "polarity"),
    ({"kind": "ring"}, "kind"),
    ({"bead_gap": "-1 um"}, "bead_gap"),
    ({"colour": "red"}, "colour"),
    ({"magnet": dict(BASE["magnet"], diameter="20 mm")}, "overlap"),
    ({"bead": {"mu_r": 700, "bh": "440C"}}, "not both"),
    ({"kind": "gamma", "count": 8}, "odd"),
    ({"kind": "gamma", "count": 9, "arms": [5, 3]}, "arms"),
])
def test_bad_layouts_name_the_key(bad, match):
    with pytest.raises(ValueError, match=match):
        _lay(**bad)

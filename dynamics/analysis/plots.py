"""Matplotlib figures of the dispersion and of the wave analyses.

Every function draws on a given Axes or on a new standalone :class:`matplotlib.figure.Figure`
(never on pyplot's state, and never switching matplotlib's backend, so a notebook keeps its own)
and returns the Figure; nothing is shown or saved. Polarisation colours come from the one table
of :mod:`dynamics.style`.
"""
from __future__ import annotations

import numpy as np

from ..style import COMPONENT_LABEL, component_name, component_rgb, polarisation_rgb

__all__ = ["plot_space_time", "plot_dispersion_map", "plot_harmonics", "plot_group_velocity",
           "plot_spectrum", "plot_spectrogram", "plot_complex_k", "plot_band_structure", "plot_chain_dispersion",
           "polarisation_colours", "new_figure"]


def new_figure(figsize=(6.4, 4.8), dpi: float = 100):
    """A standalone Figure (Agg canvas for saving; pyplot knows nothing of it, so nothing leaks)."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, dpi=dpi)


def _figure_axes(ax, figsize):
    """(figure, axes): the given axes and its figure, or a new standalone figure with one axes."""
    if ax is not None:
        return ax.figure, ax
    fig = new_figure(figsize)
    return fig, fig.add_subplot(111)


def polarisation_colours(fractions: np.ndarray, components=("ux", "uy", "phiz")) -> np.ndarray:
    """Mix the components' colours by the polarisation fractions (..., 3) -> RGB (..., 3).

    See :func:`dynamics.style.polarisation_rgb` (the one colour table).
    """
    return polarisation_rgb(fractions, components)


def plot_band_structure(pd, ax=None, *, title: str | None = None, f_unit: float = 1e3, legend: bool = True):
    """Branches of one :class:`dynamics.dispersion.PlaneDispersion`, coloured by polarisation.

    Each segment mixes its plane's component colours (:mod:`dynamics.style`) in proportion to the
    polarisation fractions; complete gaps are shaded grey, ZGV points circled. Returns the Axes.

    Parameters
    ----------
    pd : PlaneDispersion
    ax : matplotlib Axes, optional
        Drawn on a new standalone Figure when absent.
    f_unit : float
        Frequency unit of the axis, Hz (1e3: kHz).
    """
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    _, ax = _figure_axes(ax, (5.2, 4.6))
    x = pd.k * pd.a / np.pi
    colours = component_rgb(pd.components)
    for b in range(pd.f_hz.shape[1]):
        pts = np.column_stack([x, pd.f_hz[:, b] / f_unit])
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        pol = 0.5 * (pd.polarisation[:-1, b] + pd.polarisation[1:, b])
        ax.add_collection(LineCollection(segs, colors=polarisation_rgb(pol, pd.components), linewidths=2.2))
    for lo, hi in pd.gaps_hz:
        ax.axhspan(lo / f_unit, hi / f_unit, color="0.85", zorder=0)
    for z in pd.zgv:
        ax.plot(z["k"], z["f_hz"] / f_unit, "o", mfc="none", mec="k", ms=8)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.05 * max(float(pd.f_hz.max()), 1e-12) / f_unit)
    ax.set_xlabel(r"wavenumber $k$ ($\pi/a$)")
    ax.set_ylabel({1e3: "frequency (kHz)", 1.0: "frequency (Hz)"}.get(f_unit, f"frequency (x{f_unit:g} Hz)"))
    if legend:
        handles = [Line2D([], [], color=colours[i], lw=2.2, label=COMPONENT_LABEL.get(c, c))
                   for i, c in enumerate(pd.components)]
        if pd.gaps_hz:
            handles.append(Patch(color="0.85", label="complete gap"))
        if pd.zgv:
            handles.append(Line2D([], [], ls="none", marker="o", mfc="none", mec="k", label="ZGV"))
        ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    ax.set_title(title or f"{pd.plane} plane")
    ax.grid(alpha=0.3)
    return ax


def chain_title(disp) -> str:
    """One-line description of a chain's loads (free or coupled)."""
    st = disp.stiffness
    return (f"{'coupled' if st.coupled else 'free'} chain, F0 = {st.F0:.3g} N"
            + (f", F = {st.F:.3g} N, K~_S = {st.Kt_S:.3g} N/m" if st.coupled else ""))


def plot_chain_dispersion(disp, axes=None, *, title: str | None = None, f_unit: float = 1e3):
    """One panel per plane of a :class:`dynamics.dispersion.ChainDispersion`; returns the Figure.

    ``axes``: a sequence of one Axes per plane (default: a new standalone Figure).
    """
    names = list(disp.planes)
    if axes is None:
        fig = new_figure((5.2 * len(names), 4.6))
        axes = np.atleast_1d(fig.subplots(1, len(names), squeeze=False)[0])
        own = True
    else:
        axes = list(np.atleast_1d(axes))
        if len(axes) != len(names):
            raise ValueError(f"axes: {len(axes)} given, the dispersion has {len(names)} planes ({', '.join(names)})")
        fig, own = axes[0].figure, False
    for ax, name in zip(axes, names):
        plot_band_structure(disp.planes[name], ax, f_unit=f_unit)
    if own:
        fig.suptitle(title or chain_title(disp))
        fig.tight_layout()
    return fig


def plot_space_time(fld, *, title: str | None = None, ax=None, t_unit: float = 1e-3):
    """Bead index versus time map of the field (thesis Fig. 3.2 style)."""
    fig, ax = _figure_axes(ax, (7, 4))
    v = fld.values
    # robust colour limit: the driven bead moves far more than the rest and would wash the map out
    lim = float(np.nanpercentile(np.abs(v), 99.5)) or float(np.nanmax(np.abs(v))) or 1.0
    im = ax.imshow(v.T, aspect="auto", origin="lower", cmap="RdBu_r", vmin=-lim, vmax=lim,
                   extent=[fld.time_s[0] / t_unit, fld.time_s[-1] / t_unit, fld.sites[0] - 0.5, fld.sites[-1] + 0.5],
                   interpolation="nearest")
    ax.set_xlabel("time (ms)" if t_unit == 1e-3 else f"time (x{t_unit:g} s)")
    ax.set_ylabel("bead index")
    fig.colorbar(im, ax=ax, label=f"{fld.quantity} ({fld.unit})" if fld.unit else fld.quantity)
    ax.set_title(title or f"space-time map: {fld.quantity}")
    return fig


def _branch_sets(branches):
    """Normalise ``branches`` to a list of (k (n_k,), f (n_k, n_b), polarisation or None, components)."""
    if branches is None:
        return []
    if hasattr(branches, "f_hz"):
        branches = [branches]  # one PlaneDispersion
    out = []
    for br in branches:
        if hasattr(br, "f_hz"):  # a PlaneDispersion
            out.append((br.k, br.f_hz, br.polarisation, tuple(br.components)))
        else:
            out.append((br[0], br[1], br[2] if len(br) > 2 else None, None))
    return out


def plot_dispersion_map(dmap, *, branches=None, f_max_hz: float | None = None, db_range: float = 40.0,
                        title: str | None = None, ax=None, k_normalised: bool = True, label_components=None,
                        components=None):
    """2D-FFT map in dB with analytic branches on top, coloured by polarisation.

    Parameters
    ----------
    dmap : DispersionMap
    branches : PlaneDispersion, or list of PlaneDispersion or of tuples
        (k_rad_m (n_k,), f_hz (n_k, n_branch), polarisation (n_k, n_branch, 3) or None):
        analytic curves for k in [0, pi/a], drawn for +k and -k (forward and backward).
        Several entries (e.g. F0 - spread, F0, F0 + spread) are drawn thin-thick-thin.
    components : sequence of 3 str, optional
        Component names of the polarisation columns (default: those of a PlaneDispersion given
        as branch, else read from ``label_components``, else the sagittal ux, uy, phiz).
    label_components : sequence of 3 str
        Legend names of the components (default: from ``components``).
    """
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    fig, ax = _figure_axes(ax, (7.5, 5))
    a = dmap.spacing_m
    kscale = a / np.pi if k_normalised else 1.0
    f = dmap.frequency_hz
    fm = f <= (f_max_hz if f_max_hz is not None else f[-1])
    amp = dmap.amplitude[fm]
    db = 20 * np.log10(np.maximum(amp, np.finfo(float).tiny) / max(float(amp.max()), np.finfo(float).tiny))
    im = ax.pcolormesh(dmap.wavenumber_rad_m * kscale, f[fm] / 1e3, db, shading="auto", cmap="magma",
                       vmin=-db_range, vmax=0, rasterized=True)
    fig.colorbar(im, ax=ax, label="|U(f, k)| (dB re max)")
    sets = _branch_sets(branches)
    if sets:
        comps = components or next((s[3] for s in sets if s[3]), None)
        if comps is None and label_components is not None:
            comps = [component_name(c) for c in label_components]
        comps = tuple(comps or ("ux", "uy", "phiz"))
        for bi, (kk, ff, pol, _) in enumerate(sets):
            ff = np.asarray(ff).reshape(len(kk), -1)
            lw = 2.0 if len(sets) == 1 else (1.0 + 1.2 * (bi == len(sets) // 2))
            ls = "-" if (len(sets) == 1 or bi == len(sets) // 2) else "--"
            for j in range(ff.shape[1]):
                for sgn in (1, -1):
                    pts = np.column_stack([sgn * np.asarray(kk) * kscale, ff[:, j] / 1e3])
                    segs = np.stack([pts[:-1], pts[1:]], axis=1)
                    if pol is not None:
                        c = polarisation_rgb(0.5 * (np.asarray(pol)[:-1, j] + np.asarray(pol)[1:, j]), comps)
                    else:
                        c = "w"
                    ax.add_collection(LineCollection(segs, colors=c, linewidths=lw, linestyles=ls, alpha=0.9))
        names = label_components or [COMPONENT_LABEL.get(c, c) for c in comps]
        rgb = component_rgb(comps)
        handles = [Line2D([], [], color=rgb[i], lw=2, label=f"analytic, {names[i]}") for i in range(len(comps))]
        ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.7)
    ax.set_xlim(dmap.wavenumber_rad_m[0] * kscale, -dmap.wavenumber_rad_m[0] * kscale)
    ax.set_ylim(0, f[fm][-1] / 1e3)
    ax.set_xlabel(r"wavenumber $k a/\pi$ (>0 forward, <0 backward)" if k_normalised else "k (rad/m)")
    ax.set_ylabel("frequency (kHz)")
    ax.set_title(title or "2D-FFT dispersion map")
    return fig


def plot_harmonics(res, *, predicted_sites=None, measured_minima=None, title: str | None = None, ax=None,
                   normalise: bool = True):
    """Fundamental / 2nd / 3rd harmonic amplitude per bead (thesis Fig. 3.14), predicted nodes dashed."""
    fig, ax = _figure_axes(ax, (7.5, 4))
    amp = res.normalised() if normalise else res.amplitude
    marks = ["o", "s", "^", "v", "d"]
    colours = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown"]
    for j, h in enumerate(res.harmonic_orders):
        name = "fundamental" if h == 1 else f"harmonic {h}"
        ax.plot(res.sites, amp[:, j], marks[j % 5] + "-", ms=3, lw=0.8, color=colours[j % 5],
                label=f"{name} ({h * res.drive_hz / 1e3:g} kHz)")
    bad = ~res.reflection_free
    if bad.any():
        s = res.sites[bad]
        ax.axvspan(s.min() - 0.5, s.max() + 0.5, color="0.85", zorder=0, label="window holds reflections / wave not established")
    if predicted_sites is not None and len(predicted_sites):
        for i, n in enumerate(predicted_sites):
            ax.axvline(n, color="green", ls="--", lw=1, label="predicted H2 nodes $2l\\pi/\\Delta k$" if i == 0 else None)
    if measured_minima:
        a2 = amp[:, list(res.harmonic_orders).index(2)] if 2 in res.harmonic_orders else None
        if a2 is not None:
            idx = [int(np.flatnonzero(res.sites == s)[0]) for s in measured_minima]
            ax.plot(res.sites[idx], a2[idx], "kx", ms=8, mew=2, label="measured H2 minima")
    ax.set_xlabel("bead index")
    ax.set_ylabel("amplitude / max fundamental" if normalise else "amplitude")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(title or f"harmonics of a {res.drive_hz / 1e3:g} kHz drive")
    return fig


def plot_group_velocity(carriers_hz, measured_m_s, *, analytic=None, errors=None, title: str | None = None, ax=None):
    """Measured envelope speeds (markers) against analytic |v_g(f)| curves.

    analytic : list of (f_hz (n,), v_m_s (n,) or (n, n_branch), label)
    """
    fig, ax = _figure_axes(ax, (6.5, 4))
    for f, v, lab in (analytic or []):
        v = np.abs(np.asarray(v))
        ax.plot(np.asarray(f) / 1e3, v, "-", lw=1.5, label=lab)
    ax.errorbar(np.asarray(carriers_hz) / 1e3, measured_m_s, yerr=errors, fmt="ko", ms=5, capsize=3,
                label="Hilbert-envelope time of flight")
    ax.set_xlabel("carrier frequency (kHz)")
    ax.set_ylabel("group velocity |v_g| (m/s)")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    ax.set_title(title or "group velocity")
    return fig


def plot_spectrum(spec, *, title: str | None = None, ax=None, db: bool = True, f_max_hz: float | None = None,
                  marks_hz=None):
    """Amplitude spectrum of one bead (dB re its maximum by default)."""
    fig, ax = _figure_axes(ax, (6.5, 3.8))
    if f_max_hz is None:  # up to where the dB plot shows something (and the marks), not to Nyquist
        f_max_hz = min(spec.frequency_hz[-1], 1.2 * max([spec.band_edge_hz()] + list(marks_hz or [])))
    m = spec.frequency_hz <= f_max_hz
    y = spec.amplitude_db() if db else spec.amplitude
    ax.plot(spec.frequency_hz[m] / 1e3, y[m], lw=1)
    for fm in (marks_hz or []):
        ax.axvline(fm / 1e3, color="0.6", ls=":", lw=1)
    ax.set_xlabel("frequency (kHz)")
    ax.set_ylabel("amplitude (dB re max)" if db else "amplitude")
    if db:
        ax.set_ylim(max(np.nanmin(y[m]), -100), 5)
    ax.set_title(title or f"spectrum at bead {spec.site}")
    ax.grid(alpha=0.3)
    return fig


def plot_spectrogram(sg, *, title: str | None = None, ax=None, f_max_hz: float | None = None, db_range: float = 60):
    """Spectrogram in dB re its maximum (thesis Fig. 3.21)."""
    fig, ax = _figure_axes(ax, (6.5, 3.8))
    m = sg.frequency_hz <= (f_max_hz or sg.frequency_hz[-1])
    a = sg.amplitude[m]
    db = 20 * np.log10(np.maximum(a, np.finfo(float).tiny) / a.max())
    im = ax.pcolormesh(sg.time_s * 1e3, sg.frequency_hz[m] / 1e3, db, shading="auto", cmap="viridis",
                       vmin=-db_range, vmax=0, rasterized=True)
    fig.colorbar(im, ax=ax, label="amplitude (dB re max)")
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("frequency (kHz)")
    ax.set_title(title or f"spectrogram at bead {sg.site}")
    return fig


def plot_complex_k(ck, *, spacing_m: float, reference=None, title: str | None = None):
    """Re k a / pi and attenuation per site (Np) of the forward wave against a reference curve.

    reference : (f_hz (n,), kappa_rad_m complex (n,), label)
    """
    fig = new_figure((9, 3.8))
    a1, a2 = fig.subplots(1, 2)
    f = ck.frequency_hz / 1e3
    kf = ck.forward_rad_m
    a1.plot(f, np.abs(np.real(kf)) * spacing_m / np.pi, "ko", ms=4, label="matrix pencil")
    a2.plot(f, -np.imag(kf) * spacing_m, "ko", ms=4, label="matrix pencil")
    if reference is not None:
        fr, kr, lab = reference
        a1.plot(np.asarray(fr) / 1e3, np.abs(np.real(kr)) * spacing_m / np.pi, "r-", lw=1.2, label=lab)
        a2.plot(np.asarray(fr) / 1e3, -np.imag(kr) * spacing_m, "r-", lw=1.2, label=lab)
    a1.set_xlabel("frequency (kHz)")
    a1.set_ylabel(r"Re $k\,a/\pi$")
    a2.set_xlabel("frequency (kHz)")
    a2.set_ylabel(r"attenuation $-\mathrm{Im}\,k\,a$ (Np per bead)")
    a2.set_yscale("log")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title or "complex wavenumber of the forward wave")
    fig.tight_layout()
    return fig

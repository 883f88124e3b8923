"""Matplotlib figures shared by the commands (dispersion branches, tuning curves)."""
from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use(os.environ.get("MPLBACKEND", "Agg"))
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

# one colour per component slot of a plane: first translation, second translation, rotation
COMPONENT_COLOURS = np.array([[0.85, 0.1, 0.1], [0.1, 0.55, 0.1], [0.1, 0.2, 0.9]])
LATEX = {"ux": "$u_x$", "uy": "$u_y$", "uz": "$u_z$", "phix": r"$R\phi_x$", "phiy": r"$R\phi_y$", "phiz": r"$R\phi_z$"}


def plot_plane(ax, pd, title: str | None = None, f_unit: float = 1e3):
    """Branches of one :class:`dynamics.dispersion.PlaneDispersion`, coloured by polarisation.

    The colour of each segment mixes red/green/blue in proportion to the fractions of the
    plane's three components; complete gaps are shaded grey.
    """
    x = pd.k * pd.a / np.pi
    ncomp = len(pd.components)
    colours = COMPONENT_COLOURS[:ncomp] if ncomp <= 3 else plt.cm.tab10(np.arange(ncomp))[:, :3]
    for b in range(pd.f_hz.shape[1]):
        y = pd.f_hz[:, b] / f_unit
        pts = np.column_stack([x, y])
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        pol = 0.5 * (pd.polarisation[:-1, b] + pd.polarisation[1:, b])
        rgb = np.clip(pol @ colours, 0, 1)
        ax.add_collection(LineCollection(segs, colors=rgb, linewidths=2.2))
    for lo, hi in pd.gaps_hz:
        ax.axhspan(lo / f_unit, hi / f_unit, color="0.85", zorder=0)
    for z in pd.zgv:
        ax.plot(z["k"], z["f_hz"] / f_unit, "o", mfc="none", mec="k", ms=8)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.05 * pd.f_hz.max() / f_unit)
    ax.set_xlabel(r"wavenumber $k$ ($\pi/a$)")
    ax.set_ylabel("frequency (kHz)" if f_unit == 1e3 else "frequency (Hz)")
    handles = [Line2D([], [], color=colours[i], lw=2.2, label=LATEX.get(c, c)) for i, c in enumerate(pd.components)]
    handles.append(matplotlib.patches.Patch(color="0.85", label="complete gap"))
    if pd.zgv:
        handles.append(Line2D([], [], ls="none", marker="o", mfc="none", mec="k", label="ZGV"))
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    ax.set_title(title or f"{pd.plane} plane")
    ax.grid(alpha=0.3)


def save_figure(fig, path) -> Path:
    """Save atomically (temporary name, then rename) so a failed run leaves no complete-looking PNG."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    fig.savefig(tmp, dpi=130, bbox_inches="tight", format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
    os.replace(tmp, path)
    return path


def plot_dispersion(disp, path, title: str | None = None) -> Path:
    """One panel per plane of a :class:`dynamics.dispersion.ChainDispersion`."""
    names = list(disp.planes)
    fig, axes = plt.subplots(1, len(names), figsize=(5.2 * len(names), 4.6), squeeze=False)
    for ax, name in zip(axes[0], names):
        plot_plane(ax, disp.planes[name])
    st = disp.stiffness
    head = title or (f"{'coupled' if st.coupled else 'free'} chain, F0 = {st.F0:.3g} N"
                     + (f", F = {st.F:.3g} N, K~_S = {st.Kt_S:.3g} N/m" if st.coupled else ""))
    fig.suptitle(head)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_tuning(result: dict, path, title: str = "band edges versus bead-bead load") -> Path:
    """Band-edge-versus-F0 curves (output of :func:`dynamics.dispersion.band_edges_versus_load`)."""
    names = list(result["planes"])
    fig, axes = plt.subplots(1, len(names), figsize=(5.2 * len(names), 4.4), squeeze=False)
    F0 = result["F0"]
    for ax, name in zip(axes[0], names):
        edges = result["planes"][name]["edges"]  # (nF, nb, 2)
        for b in range(edges.shape[1]):
            dom = result["planes"][name]["dominant"][0][b]
            line, = ax.plot(F0, edges[:, b, 0] / 1e3, lw=1.8, label=f"branch {b} ({LATEX.get(dom, dom)})")
            ax.plot(F0, edges[:, b, 1] / 1e3, lw=1.8, color=line.get_color(), ls="--")
            ax.fill_between(F0, edges[:, b, 0] / 1e3, edges[:, b, 1] / 1e3, color=line.get_color(), alpha=0.15)
        ax.set_xlabel("bead-bead load $F_0$ (N)")
        ax.set_ylabel("band edges (kHz): solid lower, dashed upper")
        ax.set_title(f"{name} plane")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path)

"""Inverse fits: contact loads, damping and substrate stiffness from measured chain responses.

Two problems, both on the one bead/contact model (:mod:`dynamics.lattice`):

1. **Bead-bead load F0 and on-site damping time tau** from a spatio-temporal record (bead
   displacements or velocities versus time, e.g. the output of :func:`dynamics.timedomain.simulate`
   or a laser-vibrometer scan):

   * a fast first guess (:func:`time_of_flight_guess`): the envelope of a narrow band of the
     record travels at the group velocity v_g(f) -> the dispersion relation gives K_N -> Hertz gives
     F0; the packet energy integral int v^2 dt decays along the chain as exp(-gamma x / v_g) with
     gamma = 1/tau (times the translational share of the mode's kinetic energy) -> tau;
   * a least-squares refinement (:func:`fit_load_and_damping`) of the time-domain model against
     the record, with the covariance s^2 (J^T J)^-1 of the estimates from the Jacobian.

2. **Substrate shear stiffness K~_S** (or the roughness length lambda = F / K~_S) from a measured
   band edge of the coupled chain (:func:`fit_substrate_shear_stiffness`), by root finding on
   the Bloch dispersion, with the uncertainty propagated through d f_edge / d K~_S.

Errors: ill-posed input raises :class:`IllPosedFitError` (a ``ValueError``) naming the
parameter and why; a fit that does not converge or whose Jacobian is singular raises
:class:`FitConvergenceError` (an ``ArithmeticError``).

Notes
-----
Monatomic free chain with on-site damping (thesis (1.22), (2.42)): with u_n ~ exp(i(k x_n - w t)),
w^2 + i w gamma = w_c^2 sin^2(k a / 2), w_c^2 = 4 K_N / m, a = 2R. Lossless group velocity
v_g = (a/2) sqrt(w_c^2 - w^2), hence w_c^2 = (2 v_g / a)^2 + w^2 (exact for the free chain). For
weak damping Im k = gamma / (2 v_g) (first order in gamma: dk = i w gamma / (d w^2/dk) with
d w^2/dk = 2 w v_g), so the amplitude falls as exp(-x / (2 tau v_g)). For a general branch
(coupled chain) only the translations are damped (thesis convention), so gamma is weighted by
the translational share of the mode's kinetic energy (first-order perturbation theory).
Hertz, identical spheres: K_N = 2 E* a_c, a_c = (3 R* F0 / (4 E*))^(1/3), so
F0 = 4 E* a_c^3 / (3 R*) with a_c = K_N / (2 E*).
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy import fft as sfft
from scipy.optimize import brentq, least_squares, minimize_scalar
from scipy.signal import hilbert

from . import contact as hm
from . import drives as dr
from . import timedomain as td
from .dispersion import plane_dofs, plane_dispersion
from .lattice import bloch_components, mass_vector
from .structures import ChainStiffness, ball_mass_inertia, hertz_chain, periodic_chain_cell

QUANTITIES = ("displacement", "velocity")


class IllPosedFitError(ValueError):
    """The data cannot determine the requested parameters (the message names them and says why)."""


class FitConvergenceError(ArithmeticError):
    """The optimiser failed, or the Jacobian at the solution is singular."""


# ---------------------------------------------------------------------------------------------
# inputs
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ChainRecord:
    """A measured (or simulated) spatio-temporal record of one motion component along a chain.

    Parameters
    ----------
    values : (n_time, n_bead) array
        Displacement (m) or velocity (m/s) of the beads ``beads`` at times t0 + j / fs.
    sampling_rate_hz : float
        fs, Hz (uniform sampling).
    beads : (n_bead,) int array
        Chain index of each column (0 = the driven bead), increasing.
    spacing_m : float
        Centre-to-centre bead distance a = 2R, m.
    quantity : {"displacement", "velocity"}
    t0_s : float
        Time of the first sample, s, on the clock of the drive (drive starts at its ``start``).
    component : str
        Name of the component (e.g. "ux"), for labels.
    engine : dict, optional
        How a simulated record was made (``integrator``, ``dt``, ``record_every`` from the
        engine's attributes); lets the fit reproduce that run exactly (``integrator="auto"``).
    """

    values: np.ndarray
    sampling_rate_hz: float
    beads: np.ndarray
    spacing_m: float
    quantity: str = "displacement"
    t0_s: float = 0.0
    component: str = "ux"
    engine: dict | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        v = np.asarray(self.values, dtype=float)
        if v.ndim != 2:
            raise IllPosedFitError(f"data: expected a 2-D array (n_time, n_bead), got shape {v.shape}")
        if not np.all(np.isfinite(v)):
            raise IllPosedFitError("data: the record contains NaN or inf samples; remove or interpolate them first")
        b = np.asarray(self.beads, dtype=np.int64).reshape(-1)
        if b.shape != (v.shape[1],):
            raise IllPosedFitError(f"beads: {b.size} indices for {v.shape[1]} data columns")
        if b.size > 1 and np.any(np.diff(b) <= 0):
            raise IllPosedFitError(f"beads = {b.tolist()}: bead indices must increase strictly along the chain")
        if b.size and b.min() < 0:
            raise IllPosedFitError(f"beads = {b.tolist()}: bead indices must be >= 0")
        for name in ("sampling_rate_hz", "spacing_m"):
            x = getattr(self, name)
            if not (np.isfinite(x) and x > 0):
                raise IllPosedFitError(f"{name} = {x!r} is not allowed; must be > 0 and finite")
        if self.quantity not in QUANTITIES:
            raise IllPosedFitError(f"quantity = {self.quantity!r} is not allowed; choose one of: {', '.join(QUANTITIES)}")
        if not (np.isfinite(self.t0_s) and self.t0_s >= 0):
            raise IllPosedFitError(f"t0_s = {self.t0_s!r} is not allowed; the record must start at t >= 0 on the drive's clock")
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "beads", b)

    @property
    def n_time(self) -> int:
        return self.values.shape[0]

    @property
    def time_s(self) -> np.ndarray:
        """Sample times, s, shape (n_time,)."""
        return self.t0_s + np.arange(self.n_time) / self.sampling_rate_hz

    @property
    def position_m(self) -> np.ndarray:
        """Bead positions along the chain from the driven bead, m, shape (n_bead,)."""
        return self.beads * self.spacing_m

    def velocity(self) -> np.ndarray:
        """Velocity (m/s), differentiated (second-order central differences) if the record is displacement."""
        if self.quantity == "velocity":
            return self.values
        return np.gradient(self.values, 1.0 / self.sampling_rate_hz, axis=0, edge_order=2)

    def select(self, beads=None, t_max_s: float | None = None) -> "ChainRecord":
        """Sub-record with the given chain beads and samples t <= ``t_max_s``."""
        rec = self
        if beads is not None:
            beads = np.asarray(beads, dtype=np.int64)
            col = {int(b): j for j, b in enumerate(self.beads)}
            missing = [int(b) for b in beads if int(b) not in col]
            if missing:
                raise IllPosedFitError(f"beads: bead {missing[0]} is not in the record (recorded beads {self.beads.tolist()})")
            rec = replace(rec, values=rec.values[:, [col[int(b)] for b in beads]], beads=beads)
        if t_max_s is not None:
            n = int(np.searchsorted(rec.time_s, t_max_s * (1 + 1e-12), side="right"))
            if n < 8:
                raise IllPosedFitError(f"t_max = {t_max_s!r} s keeps {n} samples; need at least 8")
            rec = replace(rec, values=rec.values[:n])
        return rec

    @classmethod
    def from_dataset(cls, ds, *, variable: str | None = None, component: str = "ux",
                     spacing_m: float | None = None) -> "ChainRecord":
        """Record from an xarray Dataset with ``time`` and ``bead`` coordinates (engine output).

        ``variable`` defaults to ``displacement`` (else ``velocity``); ``component`` selects the
        ``dof`` entry. ``spacing_m`` defaults to the distance of the recorded bead positions per
        index step (``bead_position``) or to 2 x the ``bead_radius`` in the attributes.
        """
        if variable is None:
            variable = next((v for v in QUANTITIES if v in ds.data_vars), None)
            if variable is None:
                raise IllPosedFitError(f"data: no 'displacement' or 'velocity' variable; found {', '.join(map(str, ds.data_vars))}")
        if variable not in ds.data_vars:
            raise IllPosedFitError(f"variable = {variable!r} is not in the data; found {', '.join(map(str, ds.data_vars))}")
        da = ds[variable]
        if "time" not in da.dims or "bead" not in da.dims:
            raise IllPosedFitError(f"variable {variable!r} has dims {da.dims}; expected 'time' and 'bead'")
        if "dof" in da.dims:
            dofs = [str(x) for x in da["dof"].values]
            if component not in dofs:
                raise IllPosedFitError(f"component = {component!r} is not in the data; recorded: {', '.join(dofs)}")
            da = da.sel(dof=component)
        da = da.transpose("time", "bead")
        t = np.asarray(da["time"].values, dtype=float)
        if t.size < 8:
            raise IllPosedFitError(f"data: {t.size} time samples; need at least 8")
        dt = np.diff(t)
        if not np.allclose(dt, dt[0], rtol=1e-6, atol=0):
            raise IllPosedFitError("data: the time axis is not uniformly sampled; resample it first")
        beads = np.asarray(da["bead"].values, dtype=np.int64)
        if spacing_m is None:
            spacing_m = _spacing_from_dataset(ds, beads)
        quantity = variable if variable in QUANTITIES else "displacement"
        engine = None
        if all(k in ds.attrs for k in ("integrator", "dt", "record_every")):
            engine = {"integrator": str(ds.attrs["integrator"]), "dt": float(ds.attrs["dt"]),
                      "record_every": int(ds.attrs["record_every"])}
        return cls(np.asarray(da.values, dtype=float), 1.0 / dt[0], beads, spacing_m, quantity, float(t[0]), component,
                   engine)


def as_chain_record(data, *, sampling_rate_hz: float | None = None, spacing_m: float | None = None,
                    beads=None, quantity: str = "displacement", t0_s: float = 0.0, component: str = "ux",
                    variable: str | None = None) -> ChainRecord:
    """A :class:`ChainRecord` from a record, an xarray Dataset (engine output) or an array.

    Parameters
    ----------
    data : ChainRecord | xarray.Dataset | (n_time, n_bead) array
        For an array, ``sampling_rate_hz`` (Hz) and ``spacing_m`` (m) are required; columns
        are beads 0, 1, ... unless ``beads`` says otherwise.
    quantity, t0_s, component
        For arrays: what the columns hold, the time of the first sample (s), the component.
    variable
        For datasets: ``displacement`` (default) or ``velocity``.
    """
    if isinstance(data, ChainRecord):
        return data
    try:
        import xarray as xr
        if isinstance(data, xr.Dataset):
            rec = ChainRecord.from_dataset(data, variable=variable, component=component, spacing_m=spacing_m)
            return rec if beads is None else rec.select(beads)
    except ImportError:  # pragma: no cover - xarray is a dependency
        pass
    arr = np.asarray(data, dtype=float)
    if sampling_rate_hz is None or spacing_m is None:
        raise IllPosedFitError("data: an array record needs sampling_rate_hz (Hz) and spacing_m (m)")
    if arr.ndim != 2:
        raise IllPosedFitError(f"data: expected a 2-D array (n_time, n_bead), got shape {arr.shape}")
    b = np.arange(arr.shape[1]) if beads is None else np.asarray(beads)
    return ChainRecord(arr, float(sampling_rate_hz), b, float(spacing_m), quantity, float(t0_s), component)


def _spacing_from_dataset(ds, beads) -> float:
    if "bead_position" in ds.data_vars and beads.size >= 2:
        pos = np.asarray(ds["bead_position"].values, dtype=float)
        d = np.linalg.norm(pos[-1] - pos[0]) / (beads[-1] - beads[0])
        if d > 0:
            return float(d)
    import json
    try:
        par = json.loads(ds.attrs.get("parameters", "{}"))
        r = par.get("bead_radius")
        if r:
            return 2.0 * float(r[0])
    except (TypeError, ValueError):
        pass
    raise IllPosedFitError("spacing: the bead spacing is not in the data; give spacing_m (m) or the bead diameter")


@dataclass(frozen=True)
class ChainSetup:
    """Known parameters of a straight chain whose F0 and tau are fitted.

    Parameters
    ----------
    n_beads : int
        Beads in the chain (the far end matters through its reflection).
    radius, E, nu, rho : float
        Bead radius (m), Young's modulus (Pa), Poisson ratio, density (kg/m^3).
    F : float, optional
        Bead-substrate load, N (None: free chain on a soft support).
    E_substrate, nu_substrate : float, optional
        Substrate constants (default: the bead's).
    roughness : float, optional
        lambda, m: substrate shear stiffness F / lambda instead of Mindlin.
    torsion : {"lubkin", "thesis"}
    driver : dynamics.timedomain.Driver
        Actuator coupling of bead 0 (thesis (2.39)).
    far_end : {"free", "fixed"}
    drive_direction : str
        Direction of the actuator displacement ("x": longitudinal drive).
    model : {"linear", "nonlinear", "fpu"}
        Time-domain model of the refinement (linear: exact propagator).
    """

    n_beads: int
    radius: float
    E: float
    nu: float
    rho: float
    F: float | None = None
    E_substrate: float | None = None
    nu_substrate: float | None = None
    roughness: float | None = None
    torsion: str = "lubkin"
    driver: td.Driver = field(default_factory=td.Driver)
    far_end: str = "free"
    drive_direction: str = "x"
    model: str = "linear"

    def __post_init__(self):
        if int(self.n_beads) != self.n_beads or self.n_beads < 2:
            raise IllPosedFitError(f"n_beads = {self.n_beads!r} is not allowed; a chain needs at least 2 beads")
        for name in ("radius", "E", "rho"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise IllPosedFitError(f"{name} = {v!r} is not allowed; must be > 0 and finite")
        if self.F is not None and not (np.isfinite(self.F) and self.F > 0):
            raise IllPosedFitError(f"F = {self.F!r} N is not allowed; the bead-substrate load must be > 0 (None: free chain)")
        if self.model not in td.MODELS:
            raise IllPosedFitError(f"model = {self.model!r} is not allowed; choose one of: {', '.join(td.MODELS)}")

    @property
    def mass(self) -> float:
        return ball_mass_inertia(self.radius, self.rho)[0]

    @property
    def inertia(self) -> float:
        return ball_mass_inertia(self.radius, self.rho)[1]

    @property
    def spacing(self) -> float:
        return 2.0 * self.radius

    @property
    def coupled(self) -> bool:
        return self.F is not None

    def stiffness(self, F0: float) -> ChainStiffness:
        """Hertz-Mindlin stiffnesses of the chain at bead-bead load F0 (N)."""
        return ChainStiffness.from_loads(F0, self.radius, self.E, self.nu, F=self.F, E_substrate=self.E_substrate,
                                         nu_substrate=self.nu_substrate, torsion=self.torsion, roughness=self.roughness)

    def network(self, F0: float, first_bead: int = 0):
        """The finite chain (beads ``first_bead`` .. n_beads - 1) at bead-bead load F0 (N)."""
        return hertz_chain(self.n_beads - first_bead, self.radius, self.E, self.nu, self.rho, F0, F=self.F,
                           E_substrate=self.E_substrate, nu_substrate=self.nu_substrate, torsion=self.torsion,
                           roughness=self.roughness)

    def load_from_normal_stiffness(self, K_N: float) -> float:
        """Invert Hertz for identical spheres: F0 (N) giving the bead-bead stiffness K_N (N/m)."""
        if not (np.isfinite(K_N) and K_N > 0):
            raise IllPosedFitError(f"K_N = {K_N!r} N/m: cannot invert Hertz for F0 (needs a positive stiffness)")
        Es = float(hm.effective_modulus(self.E, self.nu, self.E, self.nu))
        Rs = float(hm.effective_radius(self.radius, self.radius))
        a_c = K_N / (2.0 * Es)
        return 4.0 * Es * a_c**3 / (3.0 * Rs)


# ---------------------------------------------------------------------------------------------
# first guess: time of flight and decay
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FirstGuess:
    """Time-of-flight / decay estimates (SI units).

    ``F0`` (N), ``tau`` (s, inf when no decay is measurable), ``K_N`` (N/m), ``group_velocity``
    and its standard error (m/s) at ``carrier_hz``, the energy decay rate along the chain
    ``decay_np_m`` (1/m, of int v^2 dt), the beads and arrival times used, and ``notes``.
    """

    F0: float
    tau: float
    K_N: float
    carrier_hz: float
    bandwidth_hz: float
    group_velocity: float
    group_velocity_sigma: float
    decay_np_m: float
    decay_sigma_np_m: float
    translational_share: float
    beads: np.ndarray
    arrival_s: np.ndarray
    energy: np.ndarray
    notes: tuple = ()

    def as_dict(self) -> dict:
        return {"F0": self.F0, "tau": self.tau if math.isfinite(self.tau) else None, "K_N": self.K_N,
                "carrier_hz": self.carrier_hz, "bandwidth_hz": self.bandwidth_hz,
                "group_velocity": self.group_velocity, "group_velocity_sigma": self.group_velocity_sigma,
                "decay_np_m": self.decay_np_m, "decay_sigma_np_m": self.decay_sigma_np_m, "translational_share": self.translational_share,
                "beads": self.beads.tolist(), "arrival_s": self.arrival_s.tolist(), "notes": list(self.notes)}


def _bandpass(values: np.ndarray, fs: float, carrier: float, sigma_f: float, whiten: bool = True) -> np.ndarray:
    """Zero-phase Gaussian band-pass (std ``sigma_f``, Hz) along axis 0, zero-padded (no wrap-around).

    ``whiten`` divides the band by the rms magnitude spectrum over all columns (one real factor
    for every bead, so arrival-time differences and decay ratios are untouched): without it the
    slope of the source spectrum across the band moves the packet's effective centre frequency
    away from ``carrier`` and biases v_g(carrier).
    """
    n = values.shape[0]
    nf = sfft.next_fast_len(2 * n, real=True)
    spec = sfft.rfft(values, n=nf, axis=0)
    f = sfft.rfftfreq(nf, d=1.0 / fs)
    gauss = np.exp(-0.5 * ((f - carrier) / sigma_f) ** 2)
    if whiten:
        ref = np.sqrt(np.mean(np.abs(spec) ** 2, axis=1))
        band = gauss > 1e-3
        top = ref[band].max() if np.any(band) else 0.0
        if top > 0:
            gauss = gauss * top / np.maximum(ref, 1e-2 * top)
    spec *= gauss[:, None]
    return sfft.irfft(spec, n=nf, axis=0)[:n]


def _first_peak_time(env: np.ndarray, t: np.ndarray, half_width: int, rel_level: float = 0.5) -> float:
    """Time of the incident packet: the first sample that is the maximum of ``env`` over
    +-``half_width`` samples and reaches ``rel_level`` of the record's maximum (a later
    superposition with reflections may be higher), refined by a parabola through log(env).

    Noise in the band makes small ripples on the envelope; demanding a maximum over a window
    of the packet's own width skips them."""
    top = env.max()
    if not top > 0:
        return math.nan
    w = max(int(half_width), 1)
    from scipy.ndimage import maximum_filter1d
    loc = maximum_filter1d(env, size=2 * w + 1, mode="nearest")
    cand = np.flatnonzero((env >= loc) & (env >= rel_level * top))
    if cand.size == 0:
        return math.nan
    i = int(cand[0])
    if 0 < i < env.size - 1:
        y0, y1, y2 = np.log(np.maximum(env[i - 1:i + 2], np.finfo(float).tiny))
        den = y0 - 2 * y1 + y2
        if den < 0:
            return float(t[i] + np.clip(0.5 * (y0 - y2) / den, -1, 1) * (t[1] - t[0]))
    return float(t[i])


def _robust_line(x: np.ndarray, y: np.ndarray, n_min: int):
    """Least-squares line y = c0 + c1 x with iterative rejection of > 3.5 MAD outliers.

    Returns (c0, c1, sigma_c1, keep mask, r2)."""
    keep = np.ones(x.size, dtype=bool)
    for _ in range(5):
        A = np.vstack([np.ones(keep.sum()), x[keep]]).T
        c, *_ = np.linalg.lstsq(A, y[keep], rcond=None)
        r = y - (c[0] + c[1] * x)
        mad = np.median(np.abs(r[keep] - np.median(r[keep]))) * 1.4826
        new = np.abs(r) <= max(3.5 * mad, 1e-12 * max(np.abs(y).max(), 1e-300))
        if new.sum() < n_min or np.array_equal(new, keep):
            break
        keep = new
    A = np.vstack([np.ones(keep.sum()), x[keep]]).T
    c, *_ = np.linalg.lstsq(A, y[keep], rcond=None)
    r = y[keep] - A @ c
    n = keep.sum()
    s2 = r @ r / max(n - 2, 1)
    sxx = np.sum((x[keep] - x[keep].mean()) ** 2)
    sig = math.sqrt(s2 / sxx) if sxx > 0 else math.inf
    sst = np.sum((y[keep] - y[keep].mean()) ** 2)
    r2 = 1.0 - (r @ r) / sst if sst > 0 else 0.0
    return float(c[0]), float(c[1]), sig, keep, float(r2)


def _mode_at_frequency(setup: ChainSetup, F0: float, f_hz: float, component: str = "ux"):
    """(v_g m/s, translational share) of the branch at ``f_hz`` with most ``component`` content.

    Free chain: closed form of the monatomic L branch (share 1). Coupled chain: tracked
    branches of the sagittal Bloch problem (:func:`dynamics.dispersion.plane_dispersion`).
    Returns (nan, nan) if no branch of that polarisation reaches f_hz.
    """
    st = setup.stiffness(F0)
    if not setup.coupled and component == "ux":
        wc2 = 4.0 * st.K_N / setup.mass
        w2 = (2 * np.pi * f_hz) ** 2
        if w2 >= wc2:
            return math.nan, math.nan
        return 0.5 * setup.spacing * math.sqrt(wc2 - w2), 1.0
    cell = periodic_chain_cell(setup.radius, setup.mass, setup.inertia, st)
    plane = "sagittal" if component in ("ux", "uy", "phiz") else "horizontal"
    pd = plane_dispersion(cell, plane, n_k=401)
    ci = pd.components.index(component)
    best = (math.nan, math.nan, -1.0)
    nd = pd.modes.shape[1]
    trans = np.array([not c.startswith("phi") for c in pd.components] * (nd // len(pd.components)))
    for b in range(pd.f_hz.shape[1]):
        fb = pd.f_hz[:, b]
        idx = np.nonzero((fb[:-1] - f_hz) * (fb[1:] - f_hz) <= 0)[0]
        for n in idx:
            w = (f_hz - fb[n]) / (fb[n + 1] - fb[n]) if fb[n + 1] != fb[n] else 0.0
            pol = (1 - w) * pd.polarisation[n, b, ci] + w * pd.polarisation[n + 1, b, ci]
            if pol > best[2]:
                vg = (1 - w) * pd.group_velocity[n, b] + w * pd.group_velocity[n + 1, b]
                y = pd.modes[n, :, b]
                # mass-normalised eigenvector of M^-1/2 K M^-1/2: |y|^2 is the kinetic-energy share
                ke = np.abs(y) ** 2
                share = float(ke[trans].sum() / ke.sum())
                best = (abs(float(vg)), share, pol)
    return best[0], best[1]


def _load_from_group_velocity(setup: ChainSetup, f_hz: float, v_g: float, component: str = "ux") -> float:
    """F0 (N) such that the model's group velocity at f_hz equals v_g (m/s)."""
    m = setup.mass
    if not setup.coupled and component == "ux":
        K_N = 0.25 * m * ((2.0 * v_g / setup.spacing) ** 2 + (2 * np.pi * f_hz) ** 2)
        return setup.load_from_normal_stiffness(K_N)
    grid = np.geomspace(1e-3, 1e3, 31)
    vals = np.array([_mode_at_frequency(setup, F, f_hz, component)[0] - v_g for F in grid])
    ok = np.isfinite(vals)
    roots = [i for i in range(grid.size - 1) if ok[i] and ok[i + 1] and vals[i] * vals[i + 1] <= 0]
    if not roots:
        raise IllPosedFitError(f"group velocity {v_g:.4g} m/s at {f_hz:.4g} Hz is not reached by the model for any "
                               f"F0 in [1e-3, 1e3] N: check the bead size/material, the substrate load F, or the data")
    i = roots[0]
    return float(brentq(lambda F: _mode_at_frequency(setup, F, f_hz, component)[0] - v_g, grid[i], grid[i + 1],
                        xtol=1e-6 * grid[i], rtol=1e-8))


def time_of_flight_guess(record, setup: ChainSetup, *, carrier_hz: float | None = None,
                         relative_bandwidth: float = 0.25, min_beads: int = 3,
                         sampling_rate_hz: float | None = None, spacing_m: float | None = None) -> FirstGuess:
    """First guess of F0 and tau from the time of flight and the decay of a narrow-band packet.

    Parameters
    ----------
    record : ChainRecord, xarray.Dataset or (n_time, n_bead) array
        Recorded chain response (displacement or velocity along the drive); an array needs
        ``sampling_rate_hz`` (its columns are beads 0, 1, ..., spacing 2R of ``setup``).
    setup : ChainSetup
        Known bead geometry, material and substrate.
    carrier_hz : float, optional
        Centre of the analysed band, Hz. Default: 0.4 x the peak of the velocity spectrum at the
        recorded bead one third down the chain (well inside the pass band, where the packet
        keeps its shape).
    relative_bandwidth : float
        Standard deviation of the Gaussian band-pass as a fraction of the carrier.
    min_beads : int
        Fewest beads whose packet must be resolved (>= 3).

    Returns
    -------
    FirstGuess

    Raises
    ------
    IllPosedFitError
        Too few beads, no packet travelling along the chain (no detectable arrival), or a
        velocity no load can explain.

    Notes
    -----
    Arrival: maximum of the Hilbert envelope of the band-passed velocity (thesis §3.2); only
    beads whose incident packet is separated from the far-end reflection and from the start
    of the record (by 2.5 packet widths) are used, and outliers beyond 3.5 MAD are rejected.
    The group velocity is the inverse slope of arrival time versus position. Decay: the
    packet energy E_n = int v_n^2 dt over the incident window is unaffected by dispersion and
    decays as exp(-gamma s x / v_g), s = translational kinetic-energy share of the mode.
    """
    record = as_chain_record(record, sampling_rate_hz=sampling_rate_hz,
                             spacing_m=setup.spacing if spacing_m is None else spacing_m)
    min_beads = max(int(min_beads), 3)
    beads_all = record.beads[record.beads >= 1]  # the driven bead has its own coupling and damping
    if beads_all.size < min_beads:
        raise IllPosedFitError(f"data: {beads_all.size} bead(s) beyond the driven bead; the time of flight needs at "
                               f"least {min_beads} (recorded beads {record.beads.tolist()})")
    if beads_all.max() >= setup.n_beads:
        raise IllPosedFitError(f"beads: the record holds bead {int(beads_all.max())} but the chain has only "
                               f"n_beads = {setup.n_beads}")
    rec = record.select(beads_all)
    fs = rec.sampling_rate_hz
    # no mean removal (it would put a step at t = 0); a half-Hann taper over the last 10 % of
    # the record keeps the cut at its end out of the band
    vel = rec.velocity().copy()
    nt = max(2, rec.n_time // 10)
    vel[-nt:] *= 0.5 * (1 + np.cos(np.pi * np.arange(1, nt + 1) / nt))[:, None]
    if carrier_hz is not None:
        return _tof_at_carrier(rec, setup, vel, float(carrier_hz), relative_bandwidth, min_beads, [])
    # cross-power of neighbouring beads: the travelling wave adds up coherently over the pairs,
    # uncorrelated sensor noise does not (a single bead's spectrum is dominated by differentiated
    # noise at high frequency). Candidate carriers at quantiles of its distribution, low side
    # first (weaker dispersion); the one with the smallest relative velocity error wins.
    w = np.hanning(rec.n_time)[:, None]
    spec = np.fft.rfft(vel * w, axis=0)
    f = np.fft.rfftfreq(rec.n_time, 1.0 / fs)
    # sums over the pairs and over +-2 frequency bins (the wave's pair phase exp(-i k a) varies
    # slowly with f, the noise's is random)
    box = np.ones(5)
    csum = np.sum(spec[:, :-1] * np.conj(spec[:, 1:]), axis=1)
    cross = np.abs(np.convolve(csum, box, mode="same"))
    norm = np.convolve(np.sum(np.abs(spec[:, :-1]) * np.abs(spec[:, 1:]), axis=1), box, mode="same")
    cross[0] = 0.0
    if not np.any(cross > 0):
        raise IllPosedFitError("data: the record is constant in time; there is no wave to time")
    # usable band: where the coherent cross-power exceeds 5 % of its maximum; carriers in the
    # lower part of it, where the branch is least dispersive (a packet near the cut-off spreads
    # and its envelope no longer travels at v_g(carrier))
    # noise has a random phase from pair to pair: its normalised cross-power (coherence across
    # the chain) is ~ 1/sqrt(pairs), a travelling wave's is ~ 1
    coher = cross / np.maximum(norm, np.finfo(float).tiny)
    # the contiguous band around the cross-power peak (isolated noise bins elsewhere may pass)
    coherent = coher >= 0.5
    if not np.any(coherent[1:]):
        raise IllPosedFitError("data: no detectable arrival: no frequency where neighbouring beads move coherently "
                               f"(largest coherence {coher[1:].max():.2f} < 0.5; the record looks like noise)")
    # weighting by coherence^2 suppresses noise bins (coherence ~ 1/sqrt(pairs)) that can carry
    # more cross-power than the wave once the noise is differentiated into velocity
    wcross = cross * coher**2
    i_pk = int(np.argmax(np.where(coherent, wcross, 0.0)))
    ok = (wcross >= 0.05 * wcross[i_pk]) & (coher >= 0.3)
    lo_i = hi_i = i_pk
    while lo_i > 1 and ok[lo_i - 1]:
        lo_i -= 1
    while hi_i < f.size - 1 and ok[hi_i + 1]:
        hi_i += 1
    f_lo, f_hi = float(f[lo_i]), float(f[hi_i])
    found, last_err = [], None
    for qn in (0.1, 0.2, 0.3, 0.4):
        fc = f_lo + qn * (f_hi - f_lo)
        if not (0 < fc < fs / 2) or any(abs(fc - g.carrier_hz) < 1e-9 for g in found):
            continue
        try:
            found.append(_tof_at_carrier(rec, setup, vel, fc, relative_bandwidth, min_beads,
                                         [f"carrier at {qn:.1f} of the band {f_lo:.4g}..{f_hi:.4g} Hz where the neighbouring-bead velocity cross-power exceeds 5 % of its peak"]))
        except IllPosedFitError as exc:
            last_err = exc
    if not found:
        raise last_err if last_err is not None else IllPosedFitError("data: no usable carrier frequency below fs/2")
    # median over the carriers: one band can be spoilt by noise, a reflection or dispersion
    F0s = np.array([g.F0 for g in found])
    taus = np.array([g.tau for g in found])
    best = found[int(np.argmin(np.abs(np.log(F0s / np.median(F0s)))))]
    # damping rate: inverse-variance mean over the carriers (a low, narrow band holds few
    # independent samples and a noisy decay), a lossless band counting as gamma = 0
    gam = np.array([g.decay_np_m * g.group_velocity / g.translational_share for g in found])
    gsig = np.array([g.decay_sigma_np_m * g.group_velocity / g.translational_share for g in found])
    wts = np.where(np.isfinite(gsig) & (gsig > 0), 1.0 / np.maximum(gsig, 1e-300) ** 2, 0.0)
    gamma_med = float(np.sum(wts * gam) / np.sum(wts)) if np.sum(wts) > 0 else float(np.median(np.maximum(gam, 0)))
    tau_med = 1.0 / gamma_med if gamma_med > 0 else math.inf
    notes = list(best.notes) + [f"median over {len(found)} carriers "
                                f"({', '.join(f'{g.carrier_hz:.4g}' for g in found)} Hz): F0 "
                                f"{', '.join(f'{x:.3g}' for x in F0s)} N, tau {', '.join(f'{x:.3g}' for x in taus)} s"]
    return replace(best, F0=float(np.median(F0s)), tau=tau_med, notes=tuple(notes))


def _tof_at_carrier(rec: ChainRecord, setup: ChainSetup, vel: np.ndarray, carrier_hz: float,
                    relative_bandwidth: float, min_beads: int, notes: list) -> FirstGuess:
    """Time of flight and energy decay of the band around ``carrier_hz`` (see time_of_flight_guess)."""
    fs = rec.sampling_rate_hz
    if not (0 < carrier_hz < fs / 2):
        raise IllPosedFitError(f"carrier_hz = {carrier_hz!r} Hz is not allowed; must lie in (0, fs/2 = {fs / 2:.4g} Hz)")
    T = rec.n_time / fs
    sigma_f = max(relative_bandwidth * carrier_hz, 2.5 / T)
    sigma_t = 1.0 / (2 * np.pi * sigma_f)
    filt = _bandpass(vel, fs, carrier_hz, sigma_f)
    env = np.abs(hilbert(filt, axis=0))
    t = rec.time_s
    x = rec.position_m
    # incident-packet arrival at every bead (first envelope maximum over +-1 packet width)
    arr = np.array([_first_peak_time(env[:, j], t, int(round(sigma_t * fs))) for j in range(x.size)])
    # far-end reflection point: half a spacing beyond the last bead (free end) or the wall
    x_end = (setup.n_beads - 1) * setup.spacing + 0.5 * setup.spacing
    # iterate: bead selection depends on the velocity through the reflection delay
    v_est = None
    use = (arr > t[0] + 1.5 * sigma_t) & (arr < t[-1] - 2.5 * sigma_t)
    for _ in range(3):
        if v_est is not None:
            sep = 2.0 * (x_end - x) / v_est
            use = (arr > t[0] + 1.5 * sigma_t) & (sep > 5.0 * sigma_t) & (arr < t[-1] - 2.5 * sigma_t)
        if use.sum() < min_beads:
            raise IllPosedFitError(
                f"data: only {int(use.sum())} bead(s) show a packet at {carrier_hz:.4g} Hz separated from the record start "
                f"and the far-end reflection (need {min_beads}); record a longer chain or a longer time, or give carrier_hz")
        _, slow, sig_slow, keep, r2 = _robust_line(x[use], arr[use], min_beads)
        if not (slow > 0) or r2 < 0.9:
            raise IllPosedFitError(
                f"data: no detectable arrival: the envelope maxima at {carrier_hz:.4g} Hz do not advance along the chain "
                f"(slope {slow:.3g} s/m, R^2 = {r2:.2f} over beads {rec.beads[use].tolist()}); the record may be noise, "
                f"the band may lie outside the pass band, or the packet may be longer than the chain (incident and "
                f"reflected waves overlap): give F0_guess and tau_guess, or carrier_hz")
        v_new = 1.0 / slow
        if v_est is not None and abs(v_new - v_est) < 1e-3 * v_est:
            v_est = v_new
            break
        v_est = v_new
    sel = np.nonzero(use)[0][keep]
    v_g = v_est
    v_sig = sig_slow / slow**2
    # dispersion -> K_N -> F0
    F0 = _load_from_group_velocity(setup, carrier_hz, v_g)
    st = setup.stiffness(F0)
    _, share = _mode_at_frequency(setup, F0, carrier_hz)
    # packet energy in the incident window (before the midpoint of incident and reflected
    # arrival), as the cross-energy of neighbouring used beads with the travel delay removed:
    # E_(n,n') = int v_n(t) v_n'(t + (x_n' - x_n) / v_g) dt ~ sqrt(E_n E_n') for the packet,
    # while uncorrelated noise averages out of it (the plain int v_n^2 dt would carry the same
    # noise energy at every bead and flatten the decay)
    xs, E = [], []
    for j, jn in zip(sel[:-1], sel[1:]):
        t_cut = arr[j] + (x_end - x[jn]) / v_g
        m = t <= t_cut
        shifted = np.interp(t[m] + (x[jn] - x[j]) / v_g, t, filt[:, jn], right=0.0)
        E.append(float(np.sum(filt[m, j] * shifted)) / fs)
        xs.append(0.5 * (x[j] + x[jn]))
    xs, E = np.array(xs), np.array(E)
    good = E > 0
    if good.sum() < 2:
        raise IllPosedFitError("data: the packet energy along the chain is not measurable (neighbouring beads do not correlate)")
    _, slope, slope_sig, _, _ = _robust_line(xs[good], np.log(E[good]), min(2, int(good.sum())))
    gamma = -slope * v_g / share if share > 0 else 0.0
    if gamma > 0:
        tau = 1.0 / gamma
    else:
        tau = math.inf
        notes.append("no measurable decay of the packet energy along the chain: tau first guess = inf")
    return FirstGuess(F0=float(F0), tau=float(tau), K_N=float(st.K_N), carrier_hz=float(carrier_hz),
                      bandwidth_hz=float(sigma_f), group_velocity=float(v_g), group_velocity_sigma=float(v_sig),
                      decay_np_m=float(-slope), decay_sigma_np_m=float(slope_sig), translational_share=float(share), beads=rec.beads[sel],
                      arrival_s=arr[sel], energy=E, notes=tuple(notes))


# ---------------------------------------------------------------------------------------------
# least-squares refinement on the time-domain model
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LoadDampingFit:
    """Result of :func:`fit_load_and_damping` (SI units).

    Attributes
    ----------
    F0, F0_sigma : float
        Bead-bead load and its standard deviation, N.
    tau, tau_sigma : float
        On-site damping time and its standard deviation, s (``inf`` / ``nan`` if no damping is
        detectable: then ``gamma`` = 1/tau and ``gamma_sigma`` are the meaningful numbers).
    gamma, gamma_sigma : float
        Damping rate 1/tau and its standard deviation, 1/s.
    scale, scale_sigma : float or None
        Fitted amplitude factor of the drive (None when the drive amplitude was taken as known).
    correlation : (p, p) array
        Correlation matrix of (ln F0, gamma[, scale]).
    residual : float
        rms(model - data) / rms(data) over the fitted samples.
    noise_rms : float
        Residual standard deviation s, in data units (estimate of the measurement noise).
    n_samples, n_parameters, n_evaluations : int
    first_guess : FirstGuess or None
    fitted : (n_time, n_bead) array
        Model response at the solution for every recorded bead (same units as the data).
    seconds : float
    """

    F0: float
    F0_sigma: float
    tau: float
    tau_sigma: float
    gamma: float
    gamma_sigma: float
    scale: float | None
    scale_sigma: float | None
    correlation: np.ndarray
    residual: float
    noise_rms: float
    n_samples: int
    n_parameters: int
    n_evaluations: int
    first_guess: FirstGuess | None
    fitted: np.ndarray = field(repr=False)
    method: str = ""
    seconds: float = 0.0
    stages: tuple = ()

    def as_dict(self) -> dict:
        fin = lambda v: None if v is None or not math.isfinite(v) else float(v)  # noqa: E731
        return {"F0": fin(self.F0), "F0_sigma": fin(self.F0_sigma), "tau": fin(self.tau), "tau_sigma": fin(self.tau_sigma),
                "gamma": fin(self.gamma), "gamma_sigma": fin(self.gamma_sigma), "scale": fin(self.scale),
                "scale_sigma": fin(self.scale_sigma), "correlation": np.round(self.correlation, 6).tolist(),
                "residual": fin(self.residual), "noise_rms": fin(self.noise_rms), "n_samples": self.n_samples,
                "n_parameters": self.n_parameters, "n_evaluations": self.n_evaluations, "method": self.method,
                "seconds": self.seconds, "stages": list(self.stages),
                "first_guess": None if self.first_guess is None else self.first_guess.as_dict()}


class _Forward:
    """Time-domain model sampled like the record: one call = one run of the engine."""

    def __init__(self, record: ChainRecord, setup: ChainSetup, drive, integrator: str):
        self.record, self.setup = record, setup
        fs = record.sampling_rate_hz
        k0 = record.t0_s * fs
        if abs(k0 - round(k0)) > 1e-6:
            raise IllPosedFitError(f"t0 = {record.t0_s!r} s: the first sample must fall on the sampling grid "
                                   f"(a multiple of 1/fs = {1 / fs:.6g} s) of the drive's clock")
        self.k0 = int(round(k0))
        self.first_bead_drive = isinstance(drive, str)
        if self.first_bead_drive:
            if drive != "first-bead":
                raise IllPosedFitError(f"drive = {drive!r} is not allowed; give a drive object or 'first-bead'")
            if setup.coupled or setup.drive_direction.strip().lstrip("+-").lower() != "x":
                raise IllPosedFitError("drive = 'first-bead' needs a free chain driven along x (longitudinal DOFs only)")
            if record.quantity != "displacement":
                raise IllPosedFitError("drive = 'first-bead' needs displacement data (the first bead's motion is imposed)")
            b0 = int(record.beads[0])
            if record.beads.size < 2:
                raise IllPosedFitError("drive = 'first-bead': need at least one more bead than the imposed one")
            self.offset = b0 + 1
            t = record.time_s
            u0 = record.values[:, 0]
            if record.t0_s > 0:  # at rest before the record
                t, u0 = np.concatenate([[0.0], t]), np.concatenate([[u0[0]], u0])
            self.drive = dr.SampledSignal(t, u0, source="first recorded bead")
            self.cols = np.arange(1, record.beads.size)
        else:
            if drive is None:
                raise IllPosedFitError("drive: the actuator signal is unknown; give the drive, or drive='first-bead' "
                                       "to impose the first recorded bead's displacement")
            self.offset = 0
            self.drive = drive
            self.cols = np.arange(record.beads.size)
        if record.beads.max() >= setup.n_beads:
            raise IllPosedFitError(f"beads: the record holds bead {int(record.beads.max())} but n_beads = {setup.n_beads}")
        self.sim_beads = record.beads[self.cols] - self.offset
        f_max = float(self.drive.max_frequency)
        n_dof_est = (setup.n_beads - self.offset) * (1 if not setup.coupled else 3)
        eng = record.engine if not self.first_bead_drive else None
        self.matched = False
        if (integrator == "auto" and eng and eng.get("integrator") in ("verlet", "rk4")
                and abs(eng["dt"] * eng["record_every"] * fs - 1.0) < 1e-9):
            # a simulated record: rerun the engine as it was run (same scheme and step), so the
            # fit recovers its parameters without the scheme's own phase error
            integrator = eng["integrator"]
            self.matched = True
        if integrator == "auto":
            integrator = "exact" if (setup.model == "linear" and n_dof_est <= 600) else "verlet"
        if integrator not in ("exact", "verlet", "rk4"):
            raise IllPosedFitError(f"integrator = {integrator!r} is not allowed; choose auto, exact, verlet or rk4")
        if integrator == "exact" and setup.model != "linear":
            raise IllPosedFitError(f"integrator = 'exact' needs model = 'linear' (got {setup.model!r})")
        # sub-steps per sample: the exact propagator integrates a piecewise cubic through the
        # drive at dt/3, so 4 steps per period of the drive's fastest content make its input
        # error negligible (2 and 8 change F0 by < 1e-7, tau by < 3e-5 relative on the 38-bead
        # benchmark); an explicit scheme needs ~20 for its own phase error (< 1e-4)
        per_period = 4.0 if integrator == "exact" else 20.0
        self.r = max(1, int(math.ceil(per_period * f_max / fs))) if f_max > 0 else 1
        if self.matched:
            self.r = int(eng["record_every"])
        self.dt = 1.0 / (fs * self.r)
        self.n_steps = (self.k0 + record.n_time - 1) * self.r
        self.integrator = integrator
        self.evaluations = 0
        # record at the data's rate when the engine accepts it (its aliasing check wants the
        # recorded Nyquist above the drive's content); otherwise every step, decimated here
        self.record_every = self.r if 2.0 * f_max <= fs else 1
        if integrator in ("verlet", "rk4") and not self.matched:
            sysm = td.build_system(setup.network(1.0, self.offset), model=setup.model,
                                   drive_direction=setup.drive_direction, driver=self._driver(1.0, 1.0))
            # stiffness grows like F0^(1/3): keep a margin for loads up to 100x
            w, lim, _ = td.stability_limit(sysm, integrator, 2 * abs(float(self.drive.amplitude)))
            lim /= 100 ** (1 / 6)
            while self.dt > 0.5 * lim:
                self.r *= 2
                self.dt = 1.0 / (fs * self.r)
            self.n_steps = (self.k0 + record.n_time - 1) * self.r
            self.record_every = self.r if 2.0 * f_max <= fs else 1

    def _driver(self, F0, tau):
        if not self.first_bead_drive:
            return self.setup.driver
        K_N = float(hm.normal_stiffness(F0, self.setup.radius, self.setup.E, self.setup.nu, self.setup.radius))
        return td.Driver(bead=0, K_g=K_N, tau_g=tau, K_g_shear=0.0, tau_g_shear=tau)

    def __call__(self, F0: float, tau: float | None) -> np.ndarray:
        """Model response (n_time, n_col) at the record's samples for the columns ``cols``."""
        setup = self.setup
        net = setup.network(F0, self.offset)
        duration = self.n_steps * self.dt
        if duration <= 0:
            raise IllPosedFitError("data: the record holds a single instant; nothing to fit")
        res = td.simulate(net, self.drive, duration=duration, model=setup.model, dt=self.dt,
                          integrator=self.integrator, drive_direction=setup.drive_direction,
                          driver=self._driver(F0, tau), damping_tau=tau, far_end=setup.far_end,
                          record_every=self.record_every, record_beads=self.sim_beads, energy_tolerance=0.5)
        self.evaluations += 1
        ds = res.dataset
        dofs = [str(d) for d in ds.dof.values]
        comp = self.record.component if self.record.component in dofs else dofs[0]
        var = "displacement" if self.record.quantity == "displacement" else "velocity"
        y = np.asarray(ds[var].sel(dof=comp).values, dtype=float)  # (n_steps / record_every + 1, n_col)
        idx = (self.k0 + np.arange(self.record.n_time)) * (self.r // self.record_every)
        return y[idx]


def fit_load_and_damping(record: ChainRecord, setup: ChainSetup, drive, *, guess: FirstGuess | None = None,
                         F0_guess: float | None = None, tau_guess: float | None = None, fit_scale: bool = False,
                         beads=None, t_max_s: float | None = None, integrator: str = "auto",
                         staged: bool = True, carrier_hz: float | None = None, max_evaluations: int = 200,
                         sampling_rate_hz: float | None = None, spacing_m: float | None = None,
                         ) -> LoadDampingFit:
    """Bead-bead load F0 and damping time tau by least squares on the time-domain model.

    Parameters
    ----------
    record : ChainRecord, xarray.Dataset or (n_time, n_bead) array
        Measured response; the component along the drive. An array needs ``sampling_rate_hz``
        (Hz; columns = beads 0, 1, ..., spacing 2R of ``setup`` unless ``spacing_m``), its first
        sample at t = 0 of the drive's clock.
    setup : ChainSetup
        Known chain parameters (geometry, material, substrate, driver, far end, model).
    drive : dynamics.drives drive, or "first-bead"
        Actuator signal u_act(t) (m) on the record's clock; ``"first-bead"`` imposes the first
        recorded bead's displacement on the rest of the chain instead (free chain; needs no
        actuator model, but bead b0's measurement noise enters as input).
    guess : FirstGuess, optional
        Starting point; default :func:`time_of_flight_guess` (unless F0_guess/tau_guess given).
    F0_guess, tau_guess : float, optional
        Explicit starting values, N and s.
    fit_scale : bool
        Also fit an amplitude factor of the drive (linear model only): for records whose
        actuator amplitude or sensor calibration is unknown.
    beads : sequence of int, optional
        Chain beads entering the misfit (default: all recorded).
    t_max_s : float, optional
        Use samples up to this time only.
    integrator : {"auto", "exact", "verlet", "rk4"}
        "auto": a record that says how the engine made it (``ChainRecord.engine``, from a
        Dataset's attributes) is refitted with the same scheme and step; otherwise the exact
        matrix-exponential propagator for linear models up to 600 DOFs (Verlet beyond).
    staged : bool
        First fit the samples before the front returns from the far end (a narrower basin of
        attraction is needed once the reflections enter), then the whole record.
    max_evaluations : int
        Cap on model runs per stage.

    Returns
    -------
    LoadDampingFit

    Raises
    ------
    IllPosedFitError, FitConvergenceError

    Notes
    -----
    Parameters p = (ln F0, gamma T_ref[, scale]) with gamma = 1/tau >= 0 (so a lossless
    record is an interior-or-bound point, not tau -> inf) and T_ref the record length.
    Residuals r = y_model - y_data over all selected samples; ``scipy.optimize.least_squares``
    (trust-region reflective, Jacobian by finite differences of the model runs). Covariance at
    the solution cov = s^2 (J^T J)^-1, s^2 = |r|^2 / (n - p), J by central differences: valid
    for independent noise of equal variance and a correct model; systematic model errors
    (end conditions, actuator coupling, disorder of F0) are not in it (see docs/fitting.md).
    """
    t_start = _time.perf_counter()
    record = as_chain_record(record, sampling_rate_hz=sampling_rate_hz,
                             spacing_m=setup.spacing if spacing_m is None else spacing_m)
    rec = record.select(beads, t_max_s) if (beads is not None or t_max_s is not None) else record
    if rec.beads.size < 2 and not isinstance(drive, str):
        raise IllPosedFitError(f"data: {rec.beads.size} bead(s); F0 and tau need the response of at least 2 beads "
                               f"(propagation and decay along the chain)")
    if fit_scale and setup.model != "linear":
        raise IllPosedFitError("fit_scale = True needs model = 'linear' (the response must be proportional to the drive)")
    fwd = _Forward(rec, setup, drive, integrator)
    data = rec.values[:, fwd.cols]
    data_rms = float(np.sqrt(np.mean(data**2)))
    if not data_rms > 0:
        raise IllPosedFitError("data: the record is zero everywhere; nothing to fit")
    if guess is None and (F0_guess is None or tau_guess is None):
        guess = time_of_flight_guess(rec, setup, carrier_hz=carrier_hz)
    F0_start = F0_guess if F0_guess is not None else guess.F0
    tau_start = tau_guess if tau_guess is not None else guess.tau
    if not (np.isfinite(F0_start) and F0_start > 0):
        raise IllPosedFitError(f"F0_guess = {F0_start!r} N is not allowed; must be > 0")
    if not (tau_start > 0):
        raise IllPosedFitError(f"tau_guess = {tau_start!r} s is not allowed; must be > 0 (inf: lossless)")
    T_ref = rec.n_time / rec.sampling_rate_hz
    F_ref = float(F0_start)
    g0 = 0.0 if math.isinf(tau_start) else 1.0 / tau_start

    def unpack(p):
        F0 = F_ref * math.exp(p[0])
        g = max(p[1], 0.0) / T_ref
        return F0, (None if g == 0 else 1.0 / g), (p[2] if fit_scale else 1.0)

    cache = {}

    def model(p):
        key = tuple(np.round(p, 14))
        if key not in cache:
            F0, tau, sc = unpack(p)
            if not (1e-9 < F0 < 1e9):
                raise FitConvergenceError(f"F0 wandered to {F0:.3g} N during the fit: the data do not constrain the load")
            cache[key] = sc * fwd(F0, tau)
            if len(cache) > 64:
                cache.pop(next(iter(cache)))
        return cache[key]

    n_time_all = rec.n_time
    stages = []
    windows = [n_time_all]
    if staged:
        # front travel to the far end and back to the last recorded bead, at the guessed speed
        v_front = guess.group_velocity if guess is not None else None
        if v_front is None:
            st0 = setup.stiffness(F0_start)
            v_front = setup.spacing * math.sqrt(st0.K_N / setup.mass)
        x_end = (setup.n_beads - 0.5) * setup.spacing
        x_last = float(rec.position_m[-1])
        t_back = (2 * x_end - x_last) / v_front
        n1 = int(np.searchsorted(rec.time_s, t_back))
        if 16 <= n1 < 0.8 * n_time_all:
            windows = [n1, n_time_all]

    # a start exactly on the gamma = 0 bound stalls the reflective trust region: start from a
    # damping time of 20 record lengths instead (indistinguishable from lossless at first)
    p = np.array([0.0, max(g0 * T_ref, 0.05)] + ([1.0] if fit_scale else []))
    lower = np.array([-np.inf, 0.0] + ([-np.inf] if fit_scale else []))
    upper = np.full(p.size, np.inf)
    res = None
    for nw in windows:
        def resid(q, nw=nw):
            return (model(q)[:nw] - data[:nw]).ravel() / data_rms
        p = np.clip(p, lower, upper)
        res = least_squares(resid, p, bounds=(lower, upper), method="trf", x_scale=np.array([0.05, 0.2] + ([0.05] if fit_scale else [])),
                            diff_step=1e-6, max_nfev=max_evaluations, xtol=1e-8, ftol=1e-9, gtol=1e-10)
        if res.status <= 0 or not np.all(np.isfinite(res.x)):
            raise FitConvergenceError(f"least squares did not converge on the first {nw} samples ({res.message})")
        p = res.x
        F0s, taus, scs = unpack(p)
        stages.append({"samples": int(nw), "t_max_s": float(rec.time_s[nw - 1]), "F0": F0s,
                       "tau": taus if taus is not None else None, "cost": float(res.cost), "nfev": int(res.nfev)})
    # covariance from a central-difference Jacobian at the solution (whole record)
    r0 = (model(p) - data).ravel() / data_rms
    steps = np.array([1e-4, max(1e-4 * abs(p[1]), 1e-4)] + ([1e-4 * max(abs(p[2]), 1.0)] if fit_scale else []))
    J = np.empty((r0.size, p.size))
    for i in range(p.size):
        dp = np.zeros_like(p)
        dp[i] = steps[i]
        if i == 1 and p[1] - steps[1] < 0:  # one-sided at the gamma = 0 bound
            J[:, i] = ((model(p + dp) - data).ravel() / data_rms - r0) / steps[i]
        else:
            J[:, i] = ((model(p + dp) - model(p - dp)).ravel() / data_rms) / (2 * steps[i])
    n, k = r0.size, p.size
    if n <= k:
        raise IllPosedFitError(f"data: {n} samples cannot determine {k} parameters")
    s2 = float(r0 @ r0) / (n - k)
    JTJ = J.T @ J
    names = ["F0", "tau", "scale"][:k]
    sv = np.linalg.svd(J, compute_uv=False)
    if not (sv[-1] > 1e-10 * sv[0]):
        _, _, vt = np.linalg.svd(J)
        worst = names[int(np.argmax(np.abs(vt[-1])))]
        raise FitConvergenceError(f"the Jacobian is singular at the solution: {worst} is not identifiable from these data "
                                  f"(singular values {sv.tolist()})")
    cov = s2 * np.linalg.inv(JTJ)
    sig = np.sqrt(np.diag(cov))
    corr = cov / np.outer(sig, sig)
    F0, tau, sc = unpack(p)
    F0_sigma = F0 * sig[0]  # d F0 = F0 d(ln F0)
    gamma = max(p[1], 0.0) / T_ref
    gamma_sigma = sig[1] / T_ref
    tau_v = math.inf if gamma == 0 else 1.0 / gamma
    tau_sigma = math.nan if gamma == 0 else gamma_sigma / gamma**2
    fitted_cols = model(p)
    fitted = np.full(rec.values.shape, np.nan)
    fitted[:, fwd.cols] = fitted_cols
    resid_rel = float(np.sqrt(np.mean((fitted_cols - data) ** 2)) / data_rms)
    method = (f"time of flight + energy decay first guess, then least squares (scipy trf) on the {setup.model} time-domain "
              f"model ({fwd.integrator} integrator{' at the step of the run that made the record' if fwd.matched else ''}, "
              f"{'first recorded bead imposed' if fwd.first_bead_drive else 'known drive'}"
              f"{', amplitude factor fitted' if fit_scale else ''}); covariance s^2 (J^T J)^-1")
    return LoadDampingFit(F0=F0, F0_sigma=float(F0_sigma), tau=tau_v, tau_sigma=float(tau_sigma), gamma=float(gamma),
                          gamma_sigma=float(gamma_sigma), scale=float(sc) if fit_scale else None,
                          scale_sigma=float(sig[2]) if fit_scale else None, correlation=corr, residual=resid_rel,
                          noise_rms=float(math.sqrt(s2) * data_rms), n_samples=int(n), n_parameters=int(k),
                          n_evaluations=fwd.evaluations, first_guess=guess, fitted=fitted, method=method,
                          seconds=_time.perf_counter() - t_start, stages=tuple(stages))


# ---------------------------------------------------------------------------------------------
# substrate shear stiffness from a band edge
# ---------------------------------------------------------------------------------------------
EDGE_SIDES = ("min", "max")


def band_edge_frequency(stiffness: ChainStiffness, radius: float, mass: float, inertia: float, *,
                        plane: str = "sagittal", band: int = 0, side: str = "min", n_k: int = 129) -> float:
    """Band edge (Hz) of the infinite straight chain: min or max over k of the ``band``-th lowest branch.

    Bands are counted in frequency order at each k (band 0 = the lowest eigenfrequency), which
    is how band gaps are bounded; the extremum is located on a k-grid over [0, pi/a] and refined
    by bounded scalar optimisation (it may sit at k = 0, at pi/a or inside the zone).
    """
    if side not in EDGE_SIDES:
        raise IllPosedFitError(f"edge side = {side!r} is not allowed; choose 'min' (lower edge) or 'max' (upper edge)")
    cell = periodic_chain_cell(radius, mass, inertia, stiffness)
    dofs = plane_dofs(cell, plane)
    if not (0 <= band < dofs.size):
        raise IllPosedFitError(f"band = {band!r} is not allowed; the {plane} plane has bands 0..{dofs.size - 1}")
    a = 2.0 * radius
    # K(k) = sum_s K_s exp(i s k a): assemble the shift blocks once, evaluate many k cheaply
    comps = {sh: Ks[np.ix_(dofs, dofs)] for sh, Ks in bloch_components(cell).items()}
    s = 1.0 / np.sqrt(mass_vector(cell)[dofs])
    scale = s[:, None] * s[None, :]

    def freqs(k):
        k = np.atleast_1d(np.asarray(k, dtype=float))
        D = sum(np.exp(1j * sh * k * a)[:, None, None] * Ks for sh, Ks in comps.items()) * scale
        w2 = np.linalg.eigvalsh(D)[:, band]
        return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)

    k = np.linspace(0.0, np.pi / a, n_k)
    f = freqs(k)
    sign = 1.0 if side == "min" else -1.0
    i = int(np.argmin(sign * f))
    lo, hi = k[max(i - 1, 0)], k[min(i + 1, n_k - 1)]
    # the extremum may sit at k = 0, at pi/a or inside the zone: refine around the grid optimum
    r = minimize_scalar(lambda kk: sign * freqs(kk)[0], bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-8 * np.pi / a})
    return float(sign * min(r.fun, sign * f[i]))


@dataclass(frozen=True)
class SubstrateFit:
    """Result of :func:`fit_substrate_shear_stiffness` (SI units).

    ``Kt_S`` (N/m) and ``Kt_S_sigma``; ``roughness`` lambda = F / K~_S (m) and its sigma;
    ``Kt_S_hertz`` (Mindlin's smooth-contact value at F) and ``edge_hertz_hz`` (the edge it
    would give); ``dedge_dKt_S`` (Hz per N/m) at the solution; ``reachable_hz`` the edge range
    spanned by K~_S over ``Kt_S_range``; ``edge_model_hz`` the edge at the solution.
    """

    Kt_S: float
    Kt_S_sigma: float
    roughness: float
    roughness_sigma: float
    band_edge_hz: float
    band_edge_sigma_hz: float
    edge_model_hz: float
    dedge_dKt_S: float
    Kt_S_hertz: float
    edge_hertz_hz: float
    reachable_hz: tuple
    Kt_S_range: tuple
    F0: float
    F: float
    plane: str
    band: int
    side: str
    sigma_contributions: dict
    curve_Kt_S: np.ndarray = field(repr=False)
    curve_edge_hz: np.ndarray = field(repr=False)
    method: str = ""
    seconds: float = 0.0

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("Kt_S", "Kt_S_sigma", "roughness", "roughness_sigma", "band_edge_hz",
                                             "band_edge_sigma_hz", "edge_model_hz", "dedge_dKt_S", "Kt_S_hertz",
                                             "edge_hertz_hz", "F0", "F", "plane", "band", "side", "method", "seconds")}
        d["reachable_hz"] = list(self.reachable_hz)
        d["Kt_S_range"] = list(self.Kt_S_range)
        d["sigma_contributions"] = dict(self.sigma_contributions)
        return {k: (float(v) if isinstance(v, (np.floating,)) else v) for k, v in d.items()}


def fit_substrate_shear_stiffness(band_edge_hz: float, *, F0: float, F: float, radius: float, E: float, nu: float,
                                  rho: float, band_edge_sigma_hz: float = 0.0, F0_sigma: float = 0.0,
                                  F_sigma: float = 0.0, E_substrate: float | None = None,
                                  nu_substrate: float | None = None, torsion: str = "lubkin",
                                  plane: str = "sagittal", band: int = 0, side: str = "min",
                                  Kt_S_range: tuple | None = None, n_k: int = 129) -> SubstrateFit:
    """Substrate shear stiffness K~_S (and roughness lambda = F / K~_S) from a measured band edge.

    Parameters
    ----------
    band_edge_hz : float
        Measured band edge, Hz (e.g. the lowest sagittal edge of the coupled chain, ~1870 Hz for
        F0 = 4 N, F = 10 N, K~_S = 2.36e6 N/m, thesis §2.3.3).
    F0, F : float
        Bead-bead and bead-substrate loads, N (all other stiffnesses from Hertz-Mindlin).
    radius, E, nu, rho : float
        Bead radius (m), Young's modulus (Pa), Poisson ratio, density (kg/m^3).
    band_edge_sigma_hz, F0_sigma, F_sigma : float
        Standard deviations of the inputs (Hz, N, N) propagated to K~_S to first order.
    E_substrate, nu_substrate : float, optional
        Substrate (magnet) constants, default the bead's.
    plane, band, side
        Which edge: ``side`` ("min"/"max") of the ``band``-th lowest branch of ``plane``
        (default: the lowest sagittal edge).
    Kt_S_range : (float, float), optional
        Search interval for K~_S, N/m (default 1e-4 .. 1e2 x the Mindlin value at F).

    Returns
    -------
    SubstrateFit

    Raises
    ------
    IllPosedFitError
        The edge does not depend on K~_S, lies outside the range reachable by K~_S, or is
        reached at several K~_S.

    Notes
    -----
    Solves f_edge(K~_S) = f_measured by Brent's method in ln K~_S on the Bloch dispersion
    (the same lattice model as everywhere); the edge is monotonic over the default range for
    the lowest sagittal edge (checked on a scan; several roots are refused). First-order
    propagation: sigma_K^2 = (sigma_f / f_K)^2 + (f_F0 sigma_F0 / f_K)^2 + (f_F sigma_F / f_K)^2,
    f_X = d f_edge / d X by central differences (implicit-function theorem).
    """
    t_start = _time.perf_counter()
    for name, v in (("band_edge", band_edge_hz), ("F0", F0), ("F", F), ("radius", radius), ("E", E), ("rho", rho)):
        if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v > 0):
            raise IllPosedFitError(f"{name} = {v!r} is not allowed; must be > 0 and finite")
    for name, v in (("band_edge_sigma", band_edge_sigma_hz), ("F0_sigma", F0_sigma), ("F_sigma", F_sigma)):
        if not (np.isfinite(v) and v >= 0):
            raise IllPosedFitError(f"{name} = {v!r} is not allowed; a standard deviation must be >= 0")
    if plane not in ("sagittal", "horizontal"):
        raise IllPosedFitError(f"plane = {plane!r} is not allowed; choose 'sagittal' or 'horizontal'")
    m, I = ball_mass_inertia(radius, rho)
    kw = dict(E_substrate=E_substrate, nu_substrate=nu_substrate, torsion=torsion)
    hertz = ChainStiffness.from_loads(F0, radius, E, nu, F=F, **kw)
    if Kt_S_range is None:
        Kt_S_range = (1e-4 * hertz.Kt_S, 1e2 * hertz.Kt_S)
    lo, hi = (float(x) for x in Kt_S_range)
    if not (0 < lo < hi and np.isfinite(hi)):
        raise IllPosedFitError(f"Kt_S_range = {Kt_S_range!r} is not allowed; need 0 < low < high (N/m)")

    def edge(Kt_S, F0_=F0, F_=F):
        st = ChainStiffness.from_loads(F0_, radius, E, nu, F=F_, Kt_S=Kt_S, **kw)
        return band_edge_frequency(st, radius, m, I, plane=plane, band=band, side=side, n_k=n_k)

    grid = np.geomspace(lo, hi, 25)
    curve = np.array([edge(k) for k in grid])
    span = float(curve.max() - curve.min())
    if span < 1e-6 * max(abs(curve).max(), 1.0):
        raise IllPosedFitError(f"band edge ({plane}, band {band}, {side}) = {curve[0]:.6g} Hz does not depend on K~_S "
                               f"over {lo:.3g}..{hi:.3g} N/m: K~_S cannot be fitted from it; choose an edge of a branch "
                               f"that involves the substrate shear spring (e.g. the lowest sagittal edge)")
    reach = (float(curve.min()), float(curve.max()))
    if not (reach[0] <= band_edge_hz <= reach[1]):
        raise IllPosedFitError(
            f"band_edge = {band_edge_hz:.6g} Hz is outside the range reachable by K~_S in {lo:.3g}..{hi:.3g} N/m: "
            f"{reach[0]:.6g}..{reach[1]:.6g} Hz for F0 = {F0:g} N, F = {F:g} N ({plane}, band {band}, {side}); "
            f"check the loads, the edge chosen, or widen Kt_S_range")
    d = curve - band_edge_hz
    brackets = [i for i in range(grid.size - 1) if d[i] == 0 or d[i] * d[i + 1] < 0]
    if d[-1] == 0:
        brackets.append(grid.size - 2)
    brackets = sorted(set(brackets))
    if len(brackets) > 1:
        roots_hint = ", ".join(f"{grid[i]:.3g}..{grid[i + 1]:.3g}" for i in brackets)
        raise IllPosedFitError(f"band_edge = {band_edge_hz:.6g} Hz is reached at several K~_S (intervals {roots_hint} N/m): "
                               f"the edge is not monotonic in K~_S; narrow Kt_S_range or use another edge")
    i = brackets[0]
    g = lambda lk: edge(math.exp(lk)) - band_edge_hz  # noqa: E731
    if d[i] == 0:
        lk = math.log(grid[i])
    else:
        lk = brentq(g, math.log(grid[i]), math.log(grid[i + 1]), xtol=1e-12, rtol=1e-12)
    Kt_S = math.exp(lk)
    h = 1e-4
    dfdK = (edge(Kt_S * (1 + h)) - edge(Kt_S * (1 - h))) / (2 * h * Kt_S)
    if not (abs(dfdK) > 0):
        raise FitConvergenceError(f"d f_edge / d K~_S = 0 at K~_S = {Kt_S:.4g} N/m: the edge is stationary, no uncertainty can be propagated")
    # implicit function theorem: dK = (df - f_F0 dF0 - f_F dF) / f_K
    dK = {"band_edge": 1.0 / dfdK}
    sigmas = {"band_edge": band_edge_sigma_hz, "F0": F0_sigma, "F": F_sigma}
    if F0_sigma > 0:
        dfdF0 = (edge(Kt_S, F0_=F0 * (1 + h)) - edge(Kt_S, F0_=F0 * (1 - h))) / (2 * h * F0)
        dK["F0"] = -dfdF0 / dfdK
    if F_sigma > 0:
        dfdF = (edge(Kt_S, F_=F * (1 + h)) - edge(Kt_S, F_=F * (1 - h))) / (2 * h * F)
        dK["F"] = -dfdF / dfdK
    contrib = {name: abs(dK[name]) * sigmas[name] for name in dK}
    sig = math.sqrt(sum(v**2 for v in contrib.values()))
    lam = F / Kt_S
    # lambda = F / K~_S: d lambda = dF / K - (lambda / K) dK
    dlam = {name: -(lam / Kt_S) * dK[name] for name in dK}
    dlam["F"] = 1.0 / Kt_S + dlam.get("F", 0.0)
    lam_sig = math.sqrt(sum((dlam[name] * sigmas[name]) ** 2 for name in dlam))
    method = (f"Brent root of f_edge(K~_S) = measured on the Bloch dispersion ({plane} plane, band {band} {side} over k), "
              f"first-order propagation of the input uncertainties")
    return SubstrateFit(Kt_S=float(Kt_S), Kt_S_sigma=float(sig), roughness=float(lam), roughness_sigma=float(lam_sig),
                        band_edge_hz=float(band_edge_hz), band_edge_sigma_hz=float(band_edge_sigma_hz),
                        edge_model_hz=float(edge(Kt_S)), dedge_dKt_S=float(dfdK), Kt_S_hertz=float(hertz.Kt_S),
                        edge_hertz_hz=float(edge(hertz.Kt_S)), reachable_hz=reach, Kt_S_range=(lo, hi), F0=float(F0),
                        F=float(F), plane=plane, band=int(band), side=side, sigma_contributions=contrib,
                        curve_Kt_S=grid, curve_edge_hz=curve, method=method, seconds=_time.perf_counter() - t_start)

"""Directional wave estimate from a vertical and two horizontal channels (dissertation ch. VII).

Steps (ch. VII.V, in order): spectral matrix of (vertical, east, north) (:mod:`spectra`);
Fourier moments a1, b1, a2, b2 per frequency; mean direction and circular spread per
frequency (Kuik et al. 1988); cosine-2s fit (Longuet-Higgins et al. 1963) and the maximum
entropy distribution (Lygre & Krogstad 1986); Doppler correction of the encounter
frequencies for the vehicle's mean velocity; energy-weighted bulk moments -> one bulk
direction and spread; significant wave height and peak period.

Channels: ``kind="velocity"``: water velocity [m/s] in the Earth frame at ``depth`` (up,
east, north components); ``kind="displacement"``: a buoy's displacements [m] (z up,
x east, y north). Horizontal motion and vertical motion of a surface particle are in
quadrature either way (velocity = d/dt displacement, the same factor i omega on all three,
cancelling in the cross-spectra), so one set of formulas serves both
(wave-formulas.md sec. 4, scipy's csd convention):

    a1 = -Im S_re / sqrt(S_rr (S_ee + S_nn)),  b1 = -Im S_rn / sqrt(S_rr (S_ee + S_nn)),
    a2 = (S_ee - S_nn) / (S_ee + S_nn),        b2 = 2 Re S_en / (S_ee + S_nn),

moments of D(theta) with theta the PROPAGATION direction anticlockwise from east. The
normalisation cancels the depth transfer (cosh for horizontal, sinh for vertical), so
velocity moments are those of the surface. Every direction returned is converted to
nautical "from", degrees true: from = (270 - theta) mod 360.

Elevation spectrum: a displacement record's S_zz; from velocities
E(f) = (S_rr + S_ee + S_nn) / (omega^2 (Fc^2 + Fs^2)) (:func:`waves.velocity_gain2`), only
in bins where the velocity at the sensor is at least ``min_attenuation`` of the surface's
(below that the estimate is mostly sensor noise amplified by the inverse transfer).

Doppler (ch. VII.V): a sensor moving over the ground at V (north, east) meets a component
of absolute frequency omega travelling toward unit vector d at omega_e = omega - k(omega)
(V . d). One encounter bin therefore holds waves of DIFFERENT true frequencies from
different directions, and at depth their velocity transfer differs strongly (e^{-kd}), so
the correction is made cell by cell: each encounter bin's velocity variance is spread over
direction by its MEM distribution; for each (bin, direction) cell the true frequency is found
by iterating omega <- omega_e + k(omega) U, U = V . d, until the frequencies converge (a
contraction while U < c_g; cells where it does not - a following sea outrunning its group
speed, ambiguous - are dropped and their share of the variance reported); the cell's
velocity variance is divided by the transfer at its TRUE frequency and summed onto the same
frequency grid; the moments per true frequency and in bulk are then those of the regridded
cells, and the MEM is refitted to them. Skipping the correction takes the encounter
frequencies as true: the transfer, the bulk weights and the period are then evaluated at the
wrong frequencies - that is the bias reported. The vehicle velocity is over the ground (DVL
bottom track), so the corrected spectrum is the one a fixed buoy would report.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import find_peaks

from firmware_sim.seaway import waves
from firmware_sim.seaway.spectra import DEFAULT_MIN_DOF, CrossSpectra, cross_spectra

DEFAULT_RESOLUTION_HZ = 0.01
DEFAULT_BAND_HZ = (0.04, 0.4)
DEFAULT_MIN_ATTENUATION = 0.05
DEFAULT_N_DIR = 360
MEM_KERNEL = (float(np.exp(-0.5 * np.deg2rad(1.0) ** 2)),
              float(np.exp(-2.0 * np.deg2rad(1.0) ** 2)))
"""First and second circular moments of a wrapped normal of 1 deg std (applied to c1, c2)."""
DOPPLER_TOL = 1e-10
DOPPLER_MAX_ITER = 200


@dataclass(frozen=True)
class Moments:
    """Directional Fourier moments (cartesian, x east, y north, "toward"), per frequency or bulk."""

    a1: NDArray[np.float64]
    b1: NDArray[np.float64]
    a2: NDArray[np.float64]
    b2: NDArray[np.float64]

    @property
    def theta1(self) -> NDArray[np.float64]:
        """Mean propagation direction [rad, cartesian toward] atan2(b1, a1)."""
        return np.arctan2(self.b1, self.a1)

    @property
    def m1(self) -> NDArray[np.float64]:
        return np.hypot(self.a1, self.b1)

    @property
    def mean_from_deg(self) -> NDArray[np.float64]:
        """Mean direction, nautical "from", degrees true [0, 360)."""
        return toward_rad_to_from_deg(self.theta1)

    @property
    def spread_deg(self) -> NDArray[np.float64]:
        """Circular (Kuik) spread sigma1 = sqrt(2 (1 - m1)) [deg]."""
        return np.rad2deg(np.sqrt(2.0 * np.clip(1.0 - self.m1, 0.0, None)))


def toward_rad_to_from_deg(theta: ArrayLike) -> NDArray[np.float64]:
    """Cartesian propagation angle [rad, anticlockwise from east] -> nautical from [deg]."""
    return np.mod(270.0 - np.rad2deg(theta), 360.0)


def from_deg_to_toward_rad(from_deg: ArrayLike) -> NDArray[np.float64]:
    """Nautical from [deg true] -> cartesian propagation angle [rad, anticlockwise from east]."""
    return np.deg2rad(np.mod(270.0 - np.asarray(from_deg, dtype=float), 360.0))


def fourier_moments(cs: CrossSpectra) -> Moments:
    """a1, b1, a2, b2 per frequency bin from the spectral matrix (module docstring)."""
    hh = cs.ee + cs.nn
    tiny = np.finfo(float).tiny
    norm1 = np.sqrt(np.maximum(cs.rr * hh, tiny))
    hh_ = np.maximum(hh, tiny)
    return Moments(-cs.re.imag / norm1, -cs.rn.imag / norm1,
                   (cs.ee - cs.nn) / hh_, 2.0 * cs.en.real / hh_)


def bulk_moments(m: Moments, weights: ArrayLike) -> Moments:
    """Energy-weighted bulk moments sum(w a1)/sum(w) ... (ch. VII.W); ``weights`` = the
    elevation variance of each bin [m^2] (zero where a bin is not used)."""
    w = np.asarray(weights, dtype=float)
    tot = float(np.sum(w))
    if not tot > 0:
        raise ValueError("weights: no wave energy in the analysis band")
    return Moments(*(np.asarray(np.sum(w * getattr(m, c)) / tot) for c in ("a1", "b1", "a2", "b2")))


def cos2s_fit(m: Moments) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cosine-2s fit to the first moments: (theta0 [rad, toward] = theta1,
    s = m1 / (1 - m1)) (Longuet-Higgins et al. 1963: m1 = s / (s + 1))."""
    m1 = np.clip(m.m1, 0.0, 1.0 - 1e-9)
    return m.theta1, m1 / (1.0 - m1)


def _theta_grid(n_dir: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(from_deg bin centres 0, 360/n, ..., cartesian toward angles [rad]) of the grid."""
    from_deg = np.arange(n_dir) * (360.0 / n_dir)
    return from_deg, from_deg_to_toward_rad(from_deg)


def cos2s_distribution(m: Moments, from_deg: ArrayLike) -> NDArray[np.float64]:
    """The fitted cos-2s D on the nautical grid ``from_deg`` [1/rad], shape (..., n_dir),
    normalised numerically on the (uniform, full-circle) grid."""
    theta0, s = cos2s_fit(m)
    th = from_deg_to_toward_rad(from_deg)
    half = 0.5 * (th - np.asarray(theta0)[..., None])
    logd = np.asarray(s)[..., None] * np.log(np.maximum(np.cos(half) ** 2, 1e-300))
    d = np.exp(logd - np.max(logd, axis=-1, keepdims=True))
    dth = 2.0 * np.pi / np.shape(th)[-1]
    return d / (np.sum(d, axis=-1, keepdims=True) * dth)


def mem_distribution(m: Moments, from_deg: ArrayLike) -> NDArray[np.float64]:
    """Lygre & Krogstad (1986) maximum-entropy D on the nautical grid ``from_deg`` [1/rad].

    c1 = a1 + i b1, c2 = a2 + i b2, phi1 = (c1 - c2 conj(c1)) / (1 - |c1|^2),
    phi2 = c2 - c1 phi1, D(theta) = (1/2pi) Re(1 - phi1 conj(c1) - phi2 conj(c2)) /
    |1 - phi1 e^{-i theta} - phi2 e^{-2i theta}|^2 (theta: cartesian toward; both
    exponentials negative, wave-formulas.md sec. 6). Reproduces the four moments, after
    they are multiplied by :data:`MEM_KERNEL` (a 1-deg wrapped-normal smoothing, the grid's
    resolution): noise-free long-crested input sits on the edge of the realisable moments
    (|c1| = 1), where the MEM's algebra degenerates into two mirror peaks.
    """
    c1 = np.asarray(m.a1 + 1j * m.b1)[..., None] * MEM_KERNEL[0]
    c2 = np.asarray(m.a2 + 1j * m.b2)[..., None] * MEM_KERNEL[1]
    c1c = np.conj(c1)
    den1 = np.maximum(1.0 - np.abs(c1) ** 2, 1e-9)
    phi1 = (c1 - c2 * c1c) / den1
    phi2 = c2 - c1 * phi1
    th = from_deg_to_toward_rad(from_deg)
    z = np.exp(-1j * th)
    num = np.real(1.0 - phi1 * c1c - phi2 * np.conj(c2))
    shape = 1.0 / np.maximum(np.abs(1.0 - phi1 * z - phi2 * z**2) ** 2, 1e-300)
    d = num * shape / (2.0 * np.pi)
    # a near-delta distribution (|c1| -> 1, a long-crested sea): the prediction-error
    # variance num underflows; keep the shape 1/den, normalised numerically on the grid
    degenerate = (num <= 1e-9)[..., 0]
    if np.any(degenerate):
        dth = 2.0 * np.pi / np.shape(th)[-1]
        sd = shape[degenerate] if shape.ndim > 1 else shape
        d_deg = sd / (np.sum(sd, axis=-1, keepdims=True) * dth)
        if d.ndim > 1:
            d[degenerate] = d_deg
        else:
            d = d_deg
    return d


def peaks_from_deg(d: ArrayLike, from_deg: ArrayLike, min_rel: float = 0.1
                   ) -> list[tuple[float, float]]:
    """Local maxima of a circular distribution on a uniform grid: [(from_deg, height)],
    strongest first; peaks below ``min_rel`` of the highest are left out."""
    d = np.asarray(d, dtype=float)
    from_deg = np.asarray(from_deg, dtype=float)
    n = d.size
    ext = np.concatenate([d[-2:], d, d[:2]])  # wrap the circle
    idx, _ = find_peaks(ext)
    idx = idx - 2
    idx = np.unique(idx[(idx >= 0) & (idx < n)])
    if idx.size == 0:
        return []
    top = float(d.max())
    out = [(float(from_deg[i]), float(d[i])) for i in idx if d[i] >= min_rel * top]
    return sorted(out, key=lambda p: -p[1])


def doppler_true_frequency(f_enc: ArrayLike, theta_toward: ArrayLike, velocity_ne: ArrayLike,
                           water_depth: float) -> tuple[NDArray, NDArray, NDArray, int]:
    """Absolute frequencies [Hz] of encounter frequencies ``f_enc`` [Hz] whose waves travel
    toward ``theta_toward`` [rad, cartesian], for a sensor moving at ``velocity_ne`` =
    (north, east) [m/s] over the ground: iterate omega <- omega_e + k(omega) U.

    Returns (f_true, jacobian d f_e / d f = 1 - U / c_g, converged mask, iterations used).
    """
    we = 2.0 * np.pi * np.asarray(f_enc, dtype=float)
    vn, ve = (float(v) for v in velocity_ne)
    th = np.asarray(theta_toward, dtype=float)
    u = ve * np.cos(th) + vn * np.sin(th)  # V . d (x east, y north)
    w = we.copy()
    active = np.ones(w.shape, dtype=bool)
    failed = np.zeros(w.shape, dtype=bool)
    it = 0
    while np.any(active) and it < DOPPLER_MAX_ITER:
        it += 1
        wa = w[active]
        w_new = we[active] + waves.wavenumber(wa, water_depth) * u[active]
        bad = (w_new <= 0.05 * we[active]) | (u[active] >= waves.group_speed(
            np.maximum(w_new, 1e-6), water_depth))  # past the turning point: ambiguous
        done = np.abs(w_new - wa) <= DOPPLER_TOL * np.abs(w_new)
        w[active] = np.where(bad, wa, w_new)
        idx = np.flatnonzero(active)
        failed[idx[bad]] = True
        active[idx[bad | done]] = False
    failed |= active  # not converged within DOPPLER_MAX_ITER
    cg = waves.group_speed(w, water_depth)
    jac = 1.0 - u / cg
    ok = ~failed & (jac > 0.05)
    return w / (2.0 * np.pi), jac, ok, it


@dataclass(frozen=True)
class SeawayEstimate:
    """Result of :func:`estimate`. Per-frequency arrays share the encounter bins.

    f_encounter, f [Hz]: the frequency grid (encounter bins of the Welch estimate; with the
    Doppler correction the energy is moved onto the same grid at its TRUE frequencies);
    encounter_density [m^2/Hz] the uncorrected elevation spectrum (transfer at the
    encounter frequency); used: bins in the analysis; variance [m^2] elevation variance
    per bin; density [m^2/Hz] E(f); moments per bin; mean_from_deg, spread_deg per bin
    (nautical from, deg true / deg); bulk moments and bulk_from_deg, bulk_spread_deg,
    bulk_cos2s_s; grid_from_deg (direction grid, nautical from, deg true); mem (bins x
    grid) [1/rad] (normalised on the grid: sharp peaks keep unit mass); hs_m, tp_s; dof,
    nperseg, resolution_hz; doppler applied, velocity_ne [m/s], iterations, the fraction of
    in-band velocity variance dropped as Doppler-ambiguous.
    """

    f_encounter: NDArray[np.float64]
    f: NDArray[np.float64]
    used: NDArray[np.bool_]
    variance: NDArray[np.float64]
    density: NDArray[np.float64]
    moments: Moments
    bulk: Moments
    grid_from_deg: NDArray[np.float64]
    mem: NDArray[np.float64]
    hs_m: float
    tp_s: float
    dof: float
    nperseg: int
    resolution_hz: float
    doppler: bool
    velocity_ne: tuple[float, float]
    doppler_iterations: int
    doppler_dropped_fraction: float
    kind: str
    encounter_density: NDArray[np.float64]
    extra: dict = field(default_factory=dict)

    @property
    def mean_from_deg(self) -> NDArray[np.float64]:
        return self.moments.mean_from_deg

    @property
    def spread_deg(self) -> NDArray[np.float64]:
        return self.moments.spread_deg

    @property
    def bulk_from_deg(self) -> float:
        return float(self.bulk.mean_from_deg)

    @property
    def bulk_spread_deg(self) -> float:
        return float(self.bulk.spread_deg)

    @property
    def bulk_cos2s_s(self) -> float:
        return float(cos2s_fit(self.bulk)[1])

    def bulk_mem(self) -> NDArray[np.float64]:
        """MEM D on the grid from the bulk moments [1/rad]."""
        return mem_distribution(self.bulk, self.grid_from_deg)

    def bulk_cos2s(self) -> NDArray[np.float64]:
        """Cos-2s D on the grid fitted to the bulk moments [1/rad]."""
        return cos2s_distribution(self.bulk, self.grid_from_deg)

    def directional_spectrum(self) -> NDArray[np.float64]:
        """E(f, theta) = E(f) D_MEM(f, theta) [m^2/Hz/rad] (zero outside the used bins)."""
        return np.where(self.used[:, None], self.density[:, None] * self.mem, 0.0)

    def direction_energy(self) -> NDArray[np.float64]:
        """Frequency-integrated MEM distribution sum_f e_f D(f, theta) / m0 [1/rad]."""
        w = np.where(self.used, self.variance, 0.0)
        return (w[:, None] * self.mem).sum(axis=0) / max(float(w.sum()), 1e-300)

    def summary(self) -> dict:
        """JSON-ready summary (directions nautical from, degrees true)."""
        peaks = peaks_from_deg(self.direction_energy(), self.grid_from_deg)
        bulk_peaks = peaks_from_deg(self.bulk_mem(), self.grid_from_deg)
        u = self.used
        return {
            "direction_convention": "nautical, direction waves come FROM, degrees true",
            "kind": self.kind,
            "hs_m": self.hs_m,
            "tp_s": self.tp_s,
            "bulk_mean_from_deg": self.bulk_from_deg,
            "bulk_spread_deg": self.bulk_spread_deg,
            "bulk_cos2s_s": self.bulk_cos2s_s,
            "bulk_moments": {c: float(getattr(self.bulk, c)) for c in ("a1", "b1", "a2", "b2")},
            "mem_peaks_from_deg": [p[0] for p in peaks],
            "bulk_mem_peaks_from_deg": [p[0] for p in bulk_peaks],
            "spectral": {"resolution_hz": self.resolution_hz, "nperseg": self.nperseg,
                         "window": "hann, 50% overlap, linear detrend per segment",
                         "dof": self.dof},
            "doppler": {"applied": self.doppler, "velocity_ne_mps": list(self.velocity_ne),
                        "iterations": self.doppler_iterations,
                        "ambiguous_variance_fraction": self.doppler_dropped_fraction},
            "per_frequency": {
                "f_hz": self.f[u],
                "density_m2_per_hz": self.density[u], "mean_from_deg": self.mean_from_deg[u],
                "spread_deg": self.spread_deg[u],
                "a1": self.moments.a1[u], "b1": self.moments.b1[u],
                "a2": self.moments.a2[u], "b2": self.moments.b2[u],
                "cos2s_s": cos2s_fit(self.moments)[1][u],
            },
            **self.extra,
        }


def _regrid_doppler(cs: CrossSpectra, m_enc: Moments, grid_from: NDArray, velocity_ne,
                    water_depth: float, depth: float, band: tuple[float, float],
                    min_attenuation: float) -> tuple[NDArray, NDArray, int, float]:
    """Doppler correction cell by cell: the encounter bins' velocity variance is spread over
    direction by their MEM distribution; each (bin, direction) cell is moved to the true
    frequency of waves from that direction (:func:`doppler_true_frequency`, iterated to
    convergence), divided by the velocity transfer THERE, and summed onto the same frequency
    grid. Returns (elevation variance per (true bin, direction) [m^2], used cells mask of
    the encounter grid, iterations, fraction of the in-band velocity variance dropped as
    ambiguous)."""
    th = from_deg_to_toward_rad(grid_from)
    dth = 2.0 * np.pi / th.size
    lo, hi = band
    rows = cs.f <= 2.0 * hi  # encounter bins that can hold in-band waves at AUV speeds
    m_rows = Moments(*(getattr(m_enc, c)[rows] for c in ("a1", "b1", "a2", "b2")))
    d_enc = mem_distribution(m_rows, grid_from)  # (bins, dirs) [1/rad]
    power = ((cs.rr + cs.ee + cs.nn) * cs.df)[rows]  # velocity variance per encounter bin
    f_enc = np.broadcast_to(cs.f[rows, None], d_enc.shape)
    thb = np.broadcast_to(th[None, :], d_enc.shape)
    f_true, _, ok, iters = doppler_true_frequency(f_enc.ravel(), thb.ravel(), velocity_ne,
                                                  water_depth)
    f_true, ok = f_true.reshape(d_enc.shape), ok.reshape(d_enc.shape)
    w = 2.0 * np.pi * np.where(ok, f_true, f_enc)
    keep = ok & (f_true >= lo) & (f_true <= hi)
    keep &= waves.depth_attenuation(w, water_depth, depth) >= min_attenuation
    cell_vel = power[:, None] * d_enc * dth
    cell = np.where(keep, cell_vel / waves.velocity_gain2(w, water_depth, depth), 0.0)
    j = np.clip(np.rint(f_true / cs.df).astype(int) - 1, 0, cs.f.size - 1)
    out = np.zeros((cs.f.size, th.size))
    cols = np.broadcast_to(np.arange(th.size)[None, :], cell.shape)
    np.add.at(out, (j[keep], cols[keep]), cell[keep])
    in_band = (f_enc >= lo) & (f_enc <= hi)
    tot = float(np.sum(cell_vel[in_band]))
    dropped = float(np.sum(cell_vel[in_band & ~ok])) / tot if tot > 0 else 0.0
    return out, keep, iters, dropped


def _moments_of_cells(cells: NDArray, grid_from: NDArray) -> Moments:
    """Moments a1..b2 of per-bin directional variance ``cells`` (bins, dirs)."""
    th = from_deg_to_toward_rad(grid_from)
    tot = np.maximum(cells.sum(axis=1), np.finfo(float).tiny)
    return Moments(*((cells * f(th)).sum(axis=1) / tot for f in
                     (np.cos, np.sin, lambda x: np.cos(2 * x), lambda x: np.sin(2 * x))))


def estimate(vertical: ArrayLike, east: ArrayLike, north: ArrayLike, fs: float, *,
             kind: str = "velocity", depth: float = 0.0, water_depth: float = np.inf,
             velocity_ne: ArrayLike = (0.0, 0.0), doppler: bool = True,
             resolution_hz: float = DEFAULT_RESOLUTION_HZ,
             band_hz: tuple[float, float] = DEFAULT_BAND_HZ,
             min_dof: float = DEFAULT_MIN_DOF,
             min_attenuation: float = DEFAULT_MIN_ATTENUATION,
             n_dir: int = DEFAULT_N_DIR) -> SeawayEstimate:
    """The whole chapter-VII estimate from three Earth-frame channels sampled at ``fs`` [Hz].

    ``kind``: "velocity" (water velocity [m/s]: up, east, north at ``depth`` [m] in
    ``water_depth`` [m] of water) or "displacement" (buoy z up, x east, y north [m]).
    ``velocity_ne``: the sensor's mean velocity over the ground (north, east) [m/s];
    ``doppler`` False skips the correction (the encounter frequencies are taken as true).
    ``band_hz``: (low, high) true frequencies kept.
    """
    if kind not in ("velocity", "displacement"):
        raise ValueError(f"kind: {kind!r} is not 'velocity' or 'displacement'")
    lo, hi = (float(b) for b in band_hz)
    if not 0 <= lo < hi:
        raise ValueError(f"band_hz: need 0 <= low < high, got {band_hz!r}")
    cs = cross_spectra(vertical, east, north, fs, resolution_hz, min_dof)
    m_enc = fourier_moments(cs)
    vne = tuple(float(v) for v in velocity_ne)
    grid, _ = _theta_grid(int(n_dir))
    f = cs.f
    in_band = (f >= lo) & (f <= hi)
    if kind == "velocity":
        w = 2.0 * np.pi * f
        in_band &= waves.depth_attenuation(w, water_depth, depth) >= min_attenuation
        raw = np.where(in_band, (cs.rr + cs.ee + cs.nn) * cs.df
                       / waves.velocity_gain2(w, water_depth, depth), 0.0)
    else:
        raw = np.where(in_band, cs.rr * cs.df, 0.0)
    moving = doppler and kind == "velocity" and np.hypot(*vne) > 0
    iters, dropped = 0, 0.0
    if moving:
        cells, _, iters, dropped = _regrid_doppler(cs, m_enc, grid, vne, water_depth, depth,
                                                   (lo, hi), min_attenuation)
        variance = cells.sum(axis=1)
        m = _moments_of_cells(cells, grid)
    else:
        variance, m = raw, m_enc
    used = variance > 0
    if not np.any(used):
        raise ValueError(f"band_hz: no frequency bin with wave energy in {lo:g}..{hi:g} Hz")
    density = variance / cs.df
    bulk = bulk_moments(m, variance)
    i_peak = int(np.argmax(np.where(used, density, -1.0)))
    mem = mem_distribution(m, grid)
    mem /= np.maximum(mem.sum(axis=1, keepdims=True) * (2.0 * np.pi / grid.size), 1e-300)
    return SeawayEstimate(
        f_encounter=f, f=f, used=used, variance=variance, density=density, moments=m,
        bulk=bulk, grid_from_deg=grid, mem=mem,
        hs_m=4.0 * float(np.sqrt(np.sum(variance))), tp_s=1.0 / float(f[i_peak]),
        dof=cs.dof, nperseg=cs.nperseg, resolution_hz=cs.df, doppler=bool(moving),
        velocity_ne=vne, doppler_iterations=int(iters), doppler_dropped_fraction=dropped,
        kind=kind, encounter_density=raw / cs.df)

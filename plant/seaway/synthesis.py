"""Random-phase linear synthesis of a (multi-directional, multi-system) seaway and its kinematics.

A :class:`Seaway` is a frozen set of linear (Airy) wave components on water of constant depth
h. Component c has amplitude a [m], angular frequency omega [rad/s], wavenumber k [rad/m]
(finite-depth dispersion), direction ``direction_from`` [rad, nautical "from", clockwise from
true north] and phase phi [rad]. It travels toward beta = direction_from + pi, so in NED

    chi = k (N cos beta + E sin beta) - omega t + phi,        eta = a cos chi       [m, up]
    u_N, u_E = a omega Fc cos chi (cos beta, sin beta),      u_D = -a omega Fs sin chi
    du_N/dt, du_E/dt = a omega^2 Fc sin chi (cos beta, sin beta), du_D/dt = a omega^2 Fs cos chi

with Fc = cosh(k(h - d))/sinh(kh), Fs = sinh(k(h - d))/sinh(kh), d = depth below still water
(positive down, 0 <= d <= h). Fc, Fs are evaluated in exponential form, so deep-water
components (kh in the hundreds) cannot overflow. Velocities and accelerations are (..., 3)
arrays in NED [m/s, m/s^2]; the last axis is (N, E, D).

Speed: points are processed in chunks of <= 2^18 point-components. In a chunk the phase is
taken relative to the chunk's first point: the reference phase is computed in float64 and
reduced to [-pi, pi], the increments (k . dx - omega dt) in float32, then one float32 cos
and/or sin pass and a matrix product with the amplitude weights sum the components. Points
that follow a path (a time series along a track, any sample rate) are cut into chunks whose
phase increments stay within 16 rad; scattered points whose increments could exceed that
take their phase in float64 before the float32 trig. Phase error ~1e-6 rad either way;
results are accurate to ~1e-5 of the amplitude sum (float32 trig and accumulation).
:meth:`Seaway.straight_track`
evaluates a constant-velocity track in float64 with complex matrix products and no
per-sample trig (each component is a tone at its encounter frequency there).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from plant.checks import depth_in_column, finite, positive
from plant.seaway import spectra as _spectra
from plant.seaway.dispersion import wavenumber
from plant.seaway.spreading import direction_bins

_CHUNK_ELEMENTS = 1 << 18  # points x components per kernel pass (1 MB float32: stays in cache)
_F32_PHASE_SPAN = 16.0  # rad: largest phase increment in a chunk done in float32
_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(8)
_FINE_GRID = np.geomspace(1e-3, 60.0, 20000)
ENERGY_QUANTILES = (1e-3, 1.0 - 1e-3)
"""Default frequency range of :meth:`Seaway.from_spectrum`: the band between these
cumulative-energy quantiles of the target spectrum (0.2 % of m0 left out, Hs -0.1 %)."""

# output columns of the kernel: (name, trig type, power of omega, depth factor, direction)
_COLUMNS = {
    "eta": ("cos", 0, None, None),
    "uN": ("cos", 1, "c", "cos"),
    "uE": ("cos", 1, "c", "sin"),
    "uD": ("sin", 1, "-s", None),
    "aN": ("sin", 2, "c", "cos"),
    "aE": ("sin", 2, "c", "sin"),
    "aD": ("cos", 2, "s", None),
}
_COL_INDEX = {name: i for i, name in enumerate(_COLUMNS)}
_FOLD_MIN_POINTS = 32  # at one depth, fold depth factors into the weights from this many points
_VEL = ("uN", "uE", "uD")
_ACC = ("aN", "aE", "aD")


class Kinematics(NamedTuple):
    """Elevation [m, up], water velocity [m/s, NED (...,3)], acceleration [m/s^2, NED (...,3)]."""

    elevation: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]


def depth_factors(
    k: ArrayLike, water_depth: float, depth: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(cosh(k(h-d))/sinh(kh), sinh(k(h-d))/sinh(kh)) without overflow; broadcasts k with d.

    Written as (e^{-kd} +/- e^{-k(2h-d)}) / (1 - e^{-2kh}); k > 0, 0 <= d <= h.
    """
    k = np.asarray(k, dtype=float)
    d = np.asarray(depth, dtype=float)
    h = float(water_depth)
    a = np.exp(-k * d)
    b = np.exp(-k * (2.0 * h - d))
    den = -np.expm1(-2.0 * k * h)
    return (a + b) / den, (a - b) / den


def _direction_unit(direction_from: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """(cos beta, sin beta) of the propagation ("toward") bearing beta = from + pi."""
    return -np.cos(direction_from), -np.sin(direction_from)


@dataclass(frozen=True, eq=False)
class _Precomputed:
    """Per-seaway constants of the kernel (derived once from the component arrays)."""

    cb: NDArray[np.float64]  # cos / sin of the propagation bearing
    sb: NDArray[np.float64]
    kmat64: NDArray[np.float64]  # (3, C): kN, kE, -omega
    kmat32: NDArray[np.float32]
    kabs: NDArray[np.float64]  # (3,) max |row| of kmat64
    base: NDArray[np.float64]  # (C, len(_COLUMNS)) weights without the depth factor
    k_runs: NDArray[np.float64]  # k run-length encoded (from_spectrum: one run per frequency)
    run_lengths: NDArray[np.intp]

    @classmethod
    def of(cls, arrays: dict[str, NDArray[np.float64]]) -> _Precomputed:
        a, w, k = arrays["amplitude"], arrays["omega"], arrays["k"]
        cb, sb = _direction_unit(arrays["direction_from"])
        kmat64 = np.stack([k * cb, k * sb, -w])
        cols = []
        for _kind, power, factor, direction in _COLUMNS.values():
            wt = a * w**power * (-1.0 if factor == "-s" else 1.0)
            if direction == "cos":
                wt = wt * cb
            elif direction == "sin":
                wt = wt * sb
            cols.append(wt)
        starts = np.flatnonzero(np.concatenate([[True], k[1:] != k[:-1]]))
        run_lengths = np.diff(np.append(starts, k.size))
        return cls(cb, sb, kmat64, kmat64.astype(np.float32), np.max(np.abs(kmat64), axis=1),
                   np.stack(cols, axis=1), k[starts], run_lengths)


@dataclass(frozen=True, eq=False)
class Seaway:
    """A frozen sum of linear wave components on water ``water_depth`` [m] deep.

    Arrays (one entry per component): ``amplitude`` [m], ``omega`` [rad/s], ``k`` [rad/m],
    ``direction_from`` [rad, nautical from], ``phase`` [rad]. Build with :meth:`regular`,
    :meth:`from_spectrum` or :meth:`combine` (also ``a + b``). The sea is a pure function of
    (t, position, depth); nothing is mutable and no random state is kept.
    """

    amplitude: NDArray[np.float64]
    omega: NDArray[np.float64]
    k: NDArray[np.float64]
    direction_from: NDArray[np.float64]
    phase: NDArray[np.float64]
    water_depth: float
    _pre: _Precomputed = field(init=False, repr=False)

    def __post_init__(self) -> None:
        h = float(positive("water_depth", self.water_depth))
        arrays = {}
        for name in ("amplitude", "omega", "k", "direction_from", "phase"):
            arr = np.array(finite(name, getattr(self, name)), dtype=float).reshape(-1)
            arr.setflags(write=False)
            arrays[name] = arr
        n = arrays["amplitude"].size
        if n == 0 or any(a.size != n for a in arrays.values()):
            raise ValueError("amplitude: component arrays must be non-empty and of equal length")
        if np.any(arrays["amplitude"] < 0):
            raise ValueError("amplitude: must be >= 0")
        positive("omega", arrays["omega"])
        positive("k", arrays["k"])
        for name, arr in arrays.items():
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "water_depth", h)
        object.__setattr__(self, "_pre", _Precomputed.of(arrays))

    # ------------------------------------------------------------------ construction
    @classmethod
    def regular(
        cls,
        height: float,
        period: float,
        water_depth: float,
        direction_from_deg: float = 0.0,
        phase: float = 0.0,
    ) -> Seaway:
        """A monochromatic wave of crest-to-trough ``height`` [m] and ``period`` [s]."""
        H = float(positive("height", height))
        T = float(positive("period", period))
        h = float(positive("water_depth", water_depth))
        w = 2.0 * np.pi / T
        return cls(
            amplitude=np.array([H / 2.0]),
            omega=np.array([w]),
            k=np.array([wavenumber(w, h)]),
            direction_from=np.deg2rad([float(finite("direction_from_deg", direction_from_deg))]),
            phase=np.array([float(finite("phase", phase))]),
            water_depth=h,
        )

    @classmethod
    def from_spectrum(
        cls,
        name_or_callable: str | Callable[..., NDArray[np.float64]],
        water_depth: float,
        rng: np.random.Generator,
        n_freq: int = 256,
        n_dir: int = 1,
        direction_from_deg: float = 0.0,
        spreading_s: float | None = None,
        equal_energy: bool = False,
        omega_min: float | None = None,
        omega_max: float | None = None,
        jitter: bool = True,
        **spectrum_params: float,
    ) -> Seaway:
        """A random-phase realisation of a spectrum S(omega) [m^2 s] times cos-2s spreading.

        The band [omega_min, omega_max] (default: the :data:`ENERGY_QUANTILES` of S) is cut
        into ``n_freq`` bands, of equal width or (``equal_energy``) of equal energy. Each
        band's energy E_i is the integral of S over it (8-point Gauss-Legendre), shared over
        ``n_dir`` direction bins by :func:`spreading.direction_bins` (weights w_j), so
        a_ij = sqrt(2 E_i w_j). With ``jitter`` the band's frequency is drawn uniformly inside
        it (no repetition period, as in MSS waveDirectionalSpectrum.m), else the band centre.
        Phases are uniform on [0, 2 pi). All draws come from ``rng``.

        ``name_or_callable`` is a name of :data:`spectra.SPECTRA` or a callable
        ``S(omega, **spectrum_params)``.
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError("rng: need a numpy.random.Generator (seeded by the caller)")
        if not isinstance(n_freq, int | np.integer) or n_freq < 1:
            raise ValueError(f"n_freq: need an integer >= 1 (got {n_freq!r})")
        h = float(positive("water_depth", water_depth))
        if callable(name_or_callable):
            fn = name_or_callable

            def S(w):
                return np.asarray(fn(w, **spectrum_params), dtype=float)
        else:

            def S(w):
                return _spectra.spectrum(name_or_callable, w, **spectrum_params)

        dirs, dweights = direction_bins(n_dir, direction_from_deg, spreading_s)
        edges = _band_edges(S, n_freq, equal_energy, omega_min, omega_max)
        lo, hi = edges[:-1], edges[1:]
        half = 0.5 * (hi - lo)
        nodes = 0.5 * (hi + lo)[:, None] + half[:, None] * _GL_NODES[None, :]
        energy = half * (S(nodes) @ _GL_WEIGHTS)
        if jitter:
            w = lo + (hi - lo) * rng.random(n_freq)
        else:
            w = 0.5 * (lo + hi)
        phase = rng.uniform(0.0, 2.0 * np.pi, size=(n_freq, n_dir))
        amp = np.sqrt(2.0 * energy[:, None] * dweights[None, :])
        k = np.asarray(wavenumber(w, h))
        return cls(
            amplitude=amp.ravel(),
            omega=np.repeat(w, n_dir),
            k=np.repeat(k, n_dir),
            direction_from=np.tile(dirs, n_freq),
            phase=phase.ravel(),
            water_depth=h,
        )

    @classmethod
    def combine(cls, *seas: Seaway) -> Seaway:
        """Superpose seaways on the same water depth (e.g. swell + wind sea: a bimodal sea)."""
        if not seas:
            raise ValueError("seas: need at least one Seaway")
        for s in seas:
            if not isinstance(s, Seaway):
                raise ValueError(f"seas: {type(s).__name__} is not a Seaway")
        h = seas[0].water_depth
        if any(s.water_depth != h for s in seas):
            raise ValueError(
                "water_depth: seaways to combine differ in depth "
                f"({sorted({s.water_depth for s in seas})})"
            )
        cat = {
            name: np.concatenate([getattr(s, name) for s in seas])
            for name in ("amplitude", "omega", "k", "direction_from", "phase")
        }
        return cls(water_depth=h, **cat)

    def __add__(self, other: Seaway) -> Seaway:
        if not isinstance(other, Seaway):
            return NotImplemented
        return Seaway.combine(self, other)

    # ------------------------------------------------------------------ summary
    @property
    def n_components(self) -> int:
        return int(self.amplitude.size)

    @property
    def m0(self) -> float:
        """Variance of the elevation of this realisation, sum a^2/2 [m^2]."""
        return float(np.sum(self.amplitude**2) / 2.0)

    @property
    def hs(self) -> float:
        """Significant wave height 4 sqrt(m0) of this realisation [m]."""
        return 4.0 * float(np.sqrt(self.m0))

    # ------------------------------------------------------------------ kinematics
    def elevation(self, t: ArrayLike, north: ArrayLike = 0.0, east: ArrayLike = 0.0):
        """Surface elevation eta [m, positive up] at times ``t`` [s] and positions [m, NED]."""
        return self._evaluate(t, north, east, 0.0, ("eta",), check_depth=False)[0]

    def velocity(
        self, t: ArrayLike, north: ArrayLike, east: ArrayLike, depth: ArrayLike
    ) -> NDArray[np.float64]:
        """Water-particle velocity [m/s], shape broadcast(t, north, east, depth) + (3,), NED."""
        return np.stack(self._evaluate(t, north, east, depth, _VEL), axis=-1)

    def acceleration(
        self, t: ArrayLike, north: ArrayLike, east: ArrayLike, depth: ArrayLike
    ) -> NDArray[np.float64]:
        """Water-particle (local) acceleration du/dt [m/s^2], shape (..., 3), NED."""
        return np.stack(self._evaluate(t, north, east, depth, _ACC), axis=-1)

    def kinematics(
        self, t: ArrayLike, north: ArrayLike, east: ArrayLike, depth: ArrayLike
    ) -> Kinematics:
        """Elevation, velocity and acceleration from one trigonometric pass."""
        out = self._evaluate(t, north, east, depth, ("eta",) + _VEL + _ACC)
        return Kinematics(out[0], np.stack(out[1:4], axis=-1), np.stack(out[4:7], axis=-1))

    def along_track(
        self,
        t: ArrayLike,
        north: ArrayLike,
        east: ArrayLike,
        depth: ArrayLike,
        heading_deg: ArrayLike,
    ) -> NDArray[np.float64]:
        """Horizontal water velocity along the hull (body x) u_f = u_N cos psi + u_E sin psi [m/s].

        ``heading_deg``: vehicle heading psi, degrees true (clockwise from north).
        """
        psi = np.deg2rad(finite("heading_deg", heading_deg))
        uN, uE = self._evaluate(t, north, east, depth, _VEL[:2])
        return uN * np.cos(psi) + uE * np.sin(psi)

    def straight_track(
        self,
        t0: float,
        dt: float,
        n_samples: int,
        north0: float,
        east0: float,
        velocity_north: float,
        velocity_east: float,
        depth: float,
    ) -> Kinematics:
        """Kinematics along a constant-velocity track, exactly (float64), without per-sample trig.

        Samples t_n = t0 + n dt at (north0 + v_N (t_n - t0), east0 + v_E (t_n - t0)), constant
        ``depth``. Each component is then a pure tone at its encounter frequency, so with
        n = b M + m its phasor factorises as P[b, c] Q[m, c]; the sums over components become
        complex matrix products (P * weights) @ Q^T, with P and Q built by complex
        recurrences. Same results as :meth:`kinematics` on the same points (to its float32
        accuracy); use it for transects and station keeping (zero velocity).
        """
        if not isinstance(n_samples, int | np.integer) or n_samples < 1:
            raise ValueError(f"n_samples: need an integer >= 1 (got {n_samples!r})")
        t0_, n0, e0, vn, ve = (
            float(finite(name, v))
            for name, v in (("t0", t0), ("north0", north0), ("east0", east0),
                            ("velocity_north", velocity_north), ("velocity_east", velocity_east))
        )
        dt_ = float(positive("dt", dt))
        d = float(depth_in_column(depth, self.water_depth))
        names = ("eta",) + _VEL + _ACC
        base, kinds = self._column_weights(names, d)
        kN, kE = self._pre.kmat64[0], self._pre.kmat64[1]
        step = (kN * vn + kE * ve - self.omega) * dt_  # phase advance per sample [rad]
        chi0 = kN * n0 + kE * e0 - self.omega * t0_ + self.phase
        M = int(np.ceil(np.sqrt(n_samples)))
        B = int(np.ceil(n_samples / M))
        Q = _phasor_powers(np.exp(1j * step), M)  # (M, C): e^{i step m}
        P = np.exp(1j * chi0) * _phasor_powers(np.exp(1j * step * M), B)  # (B, C)
        out = np.empty((len(names), B * M))
        QT = np.ascontiguousarray(Q.T)
        for j, kind in enumerate(kinds):
            Z = (P * base[:, j]) @ QT  # (B, M)
            out[j] = (Z.imag if kind == "sin" else Z.real).reshape(-1)
        out = out[:, :n_samples]
        return Kinematics(out[0], out[1:4].T.copy(), out[4:7].T.copy())

    # ------------------------------------------------------------------ engine
    def _column_weights(
        self, names: tuple[str, ...], depth: float | None
    ) -> tuple[NDArray[np.float64], tuple[str, ...]]:
        """(C x q) real weights of the output columns ``names`` and their trig types.

        With ``depth`` the depth factors Fc / Fs are folded in; with None they are left out
        (the caller applies them per point; the sign of "-s" columns is in the weights).
        """
        pre = self._pre
        wts = pre.base[:, [_COL_INDEX[n] for n in names]]
        if depth is not None:
            fc, fs = depth_factors(self.k, self.water_depth, depth)
            facs = [_COLUMNS[n][2] for n in names]
            mult = [np.ones_like(fc) if f is None else (fc if f == "c" else fs) for f in facs]
            wts = wts * np.stack(mult, axis=1)
        return wts, tuple(_COLUMNS[n][0] for n in names)

    def _evaluate(
        self,
        t: ArrayLike,
        north: ArrayLike,
        east: ArrayLike,
        depth: ArrayLike,
        names: tuple[str, ...],
        check_depth: bool = True,
    ) -> list[NDArray[np.float64]]:
        """Columns ``names`` of :data:`_COLUMNS` at the broadcast points, one array each.

        Per chunk of points the phase is chi = [dN, dE, dt, 1] @ K in float32, where the
        last row of K is the chunk's reference phase reduced to [-pi, pi] in float64; then one
        cos and/or one sin pass and a matrix product with the (C x q) weights. Depth
        factors are folded into the weights for many points at one depth, else applied to
        the trig values per point (computed once per run of equal wavenumbers).
        """
        t_ = finite("t", t)
        n_ = finite("north", north)
        e_ = finite("east", east)
        d_ = depth_in_column(depth, self.water_depth) if check_depth else finite("depth", depth)
        shape = np.broadcast_shapes(t_.shape, n_.shape, e_.shape, d_.shape)
        tt, nn, ee, dd = (np.broadcast_to(x, shape).reshape(-1) for x in (t_, n_, e_, d_))
        npts = tt.size
        out = np.empty((len(names), npts))
        if npts == 0:
            return [o.reshape(shape) for o in out]
        pre = self._pre
        C = self.n_components
        uses_depth = any(_COLUMNS[n][2] is not None for n in names)
        fold = (not uses_depth) or (npts >= _FOLD_MIN_POINTS and bool(np.all(dd == dd[0])))
        wts_all, kinds = self._column_weights(
            names, float(dd[0]) if (uses_depth and fold) else None
        )
        groups = []  # (trig function, output rows, float32 weights, depth factor per row)
        for trig, kind in ((np.cos, "cos"), (np.sin, "sin")):
            rows = [j for j, kd in enumerate(kinds) if kd == kind]
            if rows:
                facs = [None if fold else _COLUMNS[names[j]][2] for j in rows]
                groups.append((trig, rows, wts_all[:, rows].astype(np.float32), facs))
        kmat = np.empty((4, C), dtype=np.float32)
        kmat[:3] = pre.kmat32
        kN, kE = pre.kmat64[0], pre.kmat64[1]
        step = max(1, min(npts, _CHUNK_ELEMENTS // C))
        ph = np.empty((step, C), dtype=np.float32)
        trig_buf = np.empty((step, C), dtype=np.float32)
        scaled_buf = np.empty((step, C), dtype=np.float32) if not fold else None
        rel = np.ones((step, 4), dtype=np.float32)
        for i0, m in _blocks(tt, nn, ee, pre.kabs, step):
            sl = slice(i0, i0 + m)
            t0, n0, e0 = tt[i0], nn[i0], ee[i0]
            ref = kN * n0 + kE * e0 - self.omega * t0 + self.phase
            ref -= (2.0 * np.pi) * np.rint(ref * (0.5 / np.pi))  # to [-pi, pi] (np.mod is slow)
            kmat[3] = ref
            dn, de, dt = nn[sl] - n0, ee[sl] - e0, tt[sl] - t0
            span = pre.kabs[0] * np.max(np.abs(dn)) + pre.kabs[1] * np.max(np.abs(de))
            span += pre.kabs[2] * np.max(np.abs(dt))
            if span <= _F32_PHASE_SPAN:  # float32 increments: error ~1e-6 rad
                rel[:m, 0], rel[:m, 1], rel[:m, 2] = dn, de, dt
                np.matmul(rel[:m], kmat, out=ph[:m])
            else:  # scattered points: float64 phase, reduced mod 2 pi, then float32 trig
                p64 = np.stack([dn, de, dt], axis=1) @ pre.kmat64 + ref
                p64 -= (2.0 * np.pi) * np.rint(p64 / (2.0 * np.pi))
                ph[:m] = p64
            if not fold:
                fcr, fsr = depth_factors(pre.k_runs[None, :], self.water_depth, dd[sl, None])
                fc32 = np.repeat(fcr.astype(np.float32), pre.run_lengths, axis=1)
                fs32 = np.repeat(fsr.astype(np.float32), pre.run_lengths, axis=1)
            for trig, rows, wts, facs in groups:
                tb = trig(ph[:m], out=trig_buf[:m])
                for fac in dict.fromkeys(facs):  # each distinct depth factor once
                    cols = [c for c, fa in enumerate(facs) if fa == fac]
                    if fac is None:
                        scaled = tb
                    else:  # the sign of "-s" is in the weights
                        scaled = np.multiply(tb, fc32 if fac == "c" else fs32,
                                             out=scaled_buf[:m])
                    out[[rows[c] for c in cols], sl] = (scaled @ wts[:, cols]).T
        return [o.reshape(shape) for o in out]


def _blocks(
    tt: NDArray[np.float64],
    nn: NDArray[np.float64],
    ee: NDArray[np.float64],
    kabs: NDArray[np.float64],
    step: int,
):
    """(start, length) of the kernel's chunks: at most ``step`` points each and, where the
    points follow a path (a time series along a track), cut so that the phase increments
    from a chunk's first point stay within _F32_PHASE_SPAN (by the triangle inequality on
    the path's cumulative phase length). Scattered points fall back to plain ``step``
    chunks (the kernel then takes their phase in float64).
    """
    npts = tt.size
    if npts > 1:
        dphi = kabs[0] * np.abs(np.diff(nn)) + kabs[1] * np.abs(np.diff(ee))
        dphi += kabs[2] * np.abs(np.diff(tt))
        bucket = np.floor(np.concatenate([[0.0], np.cumsum(dphi)]) / _F32_PHASE_SPAN)
        cuts = np.flatnonzero(np.diff(bucket)) + 1
        if cuts.size < npts / 8:  # a path: about 8 or more points per bucket
            starts = np.concatenate([[0], cuts])
            ends = np.append(cuts, npts)
            for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
                for i0 in range(a, b, step):
                    yield i0, min(step, b - i0)
            return
    for i0 in range(0, npts, step):
        yield i0, min(step, npts - i0)


def _phasor_powers(z: NDArray[np.complex128], n: int) -> NDArray[np.complex128]:
    """(n, C) array of z^m, m = 0..n-1, by doubling (log2 n vectorised products).

    Each row is a product of at most log2(n) + 1 exact-to-rounding factors, and |z| = 1 is
    restored after every doubling, so errors stay at ~1e-15 x log2(n).
    """
    out = np.empty((n, z.size), dtype=complex)
    out[0] = 1.0
    have, zp = 1, z.copy()
    while have < n:
        take = min(have, n - have)
        np.multiply(out[:take], zp, out=out[have : have + take])
        have += take
        zp = zp * zp
        zp /= np.abs(zp)
    return out


def _band_edges(
    S: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    n_freq: int,
    equal_energy: bool,
    omega_min: float | None,
    omega_max: float | None,
) -> NDArray[np.float64]:
    """n_freq + 1 increasing band edges [rad/s] (equal width or equal energy)."""
    fine = _FINE_GRID
    s_fine = np.asarray(S(fine), dtype=float)
    if s_fine.shape != fine.shape or not np.all(np.isfinite(s_fine)) or np.any(s_fine < 0):
        raise ValueError("spectrum: S(omega) must return finite values >= 0 of omega's shape")
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (s_fine[1:] + s_fine[:-1]) * np.diff(fine))])
    if cum[-1] <= 0:
        raise ValueError("spectrum: zero energy between 1e-3 and 60 rad/s")
    q = cum / cum[-1]
    lo = (
        float(np.interp(ENERGY_QUANTILES[0], q, fine))
        if omega_min is None
        else float(positive("omega_min", omega_min))
    )
    hi = (
        float(np.interp(ENERGY_QUANTILES[1], q, fine))
        if omega_max is None
        else float(positive("omega_max", omega_max))
    )
    if hi <= lo:
        raise ValueError(f"omega_max: {hi!r} must exceed omega_min {lo!r}")
    if not equal_energy:
        return np.linspace(lo, hi, n_freq + 1)
    grid = np.geomspace(lo, hi, 20000)
    s_g = np.asarray(S(grid), dtype=float)
    c = np.concatenate([[0.0], np.cumsum(0.5 * (s_g[1:] + s_g[:-1]) * np.diff(grid))])
    if c[-1] <= 0:
        raise ValueError("spectrum: zero energy in [omega_min, omega_max]")
    # strictly increasing quantile map (flat stretches of S would repeat edges)
    keep = np.concatenate([[True], np.diff(c) > 0])
    edges = np.interp(np.linspace(0.0, c[-1], n_freq + 1), c[keep], grid[keep])
    edges[0], edges[-1] = lo, hi
    return edges

"""Commanded propeller speed -> motor voltage, one map per shaft (dissertation IV.E, VI.M).

"Using the MATLAB polyfit algorithm it was determined that a third order polynomial
adequately mapped the two input-output relationships" (shaft revolutions -> motor voltage);
the starboard train has more friction (about 8.5 rev/s at 24 V against almost 10 rev/s on
the port shaft). The maps here are fitted with numpy.polynomial from measured
(voltage, shaft speed) pairs handed in - nothing is typed in.

Units: shaft speed rev/s (positive ahead), voltage V. The motor drive saturates at the
battery voltage (24 V): voltage() clips to +/- v_limit and reports which commands were
clipped. When the data cover only one direction of rotation the polynomial P is fitted on
|n| and mirrored, V(n) = sign(n) * P(|n|) (friction offset kept on both sides), which is
stated by ``odd_extension`` on the fitted map; two-sided data are fitted directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.polynomial import Polynomial
from numpy.polynomial import polyutils as pu
from numpy.typing import ArrayLike

from firmware_sim.model import SCALAR

__all__ = ["VoltageMap", "ShaftVoltageMaps"]


@dataclass(frozen=True)
class VoltageMap:
    """Speed -> voltage polynomial of one shaft."""

    poly: Polynomial
    v_limit: float
    odd_extension: bool
    speed_range: tuple[float, float]

    @classmethod
    def fit(cls, voltages: ArrayLike, shaft_speeds: ArrayLike, degree: int = 3,
            v_limit: float = 24.0) -> VoltageMap:
        """Least-squares polynomial V(n) of ``degree`` through measured (voltage, speed) pairs."""
        v = np.asarray(voltages, float).reshape(-1)
        n = np.asarray(shaft_speeds, float).reshape(-1)
        if v.size != n.size:
            raise ValueError(f"voltages ({v.size}) and shaft_speeds ({n.size}) differ in length")
        if not np.all(np.isfinite(v)):
            raise ValueError("voltages contains NaN or inf")
        if not np.all(np.isfinite(n)):
            raise ValueError("shaft_speeds contains NaN or inf")
        if not isinstance(degree, (int, np.integer)) or degree < 1:
            raise ValueError(f"degree must be a positive integer, got {degree!r}")
        if not (math.isfinite(v_limit) and v_limit > 0):
            raise ValueError(f"v_limit must be > 0, got {v_limit}")
        if np.unique(n).size <= degree:
            raise ValueError(
                f"shaft_speeds needs more than {degree} distinct values for a degree-{degree} fit"
            )
        odd = bool(np.all(n >= 0) or np.all(n <= 0))
        if odd:
            n, v = np.abs(n), np.abs(v)
        poly = Polynomial.fit(n, v, degree).convert()
        lo, hi = float(n.min()), float(n.max())
        grid = np.linspace(lo, hi, 201)
        if np.any(poly.deriv()(grid) <= 0):
            raise ValueError("fitted speed->voltage map is not increasing over the data range")
        return cls(poly, float(v_limit), odd, (lo, hi))

    def raw_voltage(self, n_cmd: ArrayLike) -> np.ndarray:
        """Polynomial voltage (V) before the drive limit."""
        n = np.asarray(n_cmd, float)
        if not np.all(np.isfinite(n)):
            raise ValueError("n_cmd contains NaN or inf")
        if self.odd_extension:
            return np.sign(n) * self.poly(np.abs(n))
        return self.poly(n)

    @cached_property
    def _scalar_terms(self) -> tuple[float, float, tuple[float, ...]]:
        """(off, scl, coefficients low to high) of ``poly`` as Python floats: what
        numpy.polynomial's ``__call__`` maps and Horner-evaluates."""
        off, scl = pu.mapparms(self.poly.domain, self.poly.window)
        return float(off), float(scl), tuple(float(c) for c in self.poly.coef)

    def voltage_of(self, n_cmd: float) -> tuple[float, bool]:
        """:meth:`voltage` of one commanded speed (rev/s) as (V, saturated), on Python
        floats: numpy.polynomial's own steps (domain map, Horner from the top coefficient)
        in the same order, hence the same bits, without the arrays (the motor task's tick)."""
        n = float(n_cmd)
        if not math.isfinite(n):
            raise ValueError("n_cmd contains NaN or inf")
        off, scl, c = self._scalar_terms
        x = off + scl * (abs(n) if self.odd_extension else n)
        v = c[-1] + x * 0.0
        for ci in c[-2::-1]:
            v = ci + v * x
        if self.odd_extension:
            v = SCALAR.sign(n) * v
        lim = self.v_limit
        return SCALAR.clip(v, -lim, lim), abs(v) > lim

    def voltage(self, n_cmd: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(voltage clipped to +/- v_limit, saturated flag) for commanded speed(s) n (rev/s)."""
        raw = self.raw_voltage(n_cmd)
        sat = np.abs(raw) > self.v_limit
        return np.clip(raw, -self.v_limit, self.v_limit), sat

    def max_speed(self) -> float:
        """Smallest positive speed (rev/s) at which the map reaches +v_limit."""
        roots = (self.poly - self.v_limit).roots()
        real = roots[np.abs(roots.imag) < 1e-9].real
        pos = real[real > 0]
        if pos.size == 0:
            raise ValueError("map never reaches v_limit ahead")
        return float(pos.min())


@dataclass(frozen=True)
class ShaftVoltageMaps:
    """The two shafts' maps; both shafts are commanded the same equivalent speed n."""

    port: VoltageMap
    starboard: VoltageMap

    def voltages(self, n_cmd: ArrayLike) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{"port": (V, saturated), "starboard": (V, saturated)} for n_cmd (rev/s)."""
        return {"port": self.port.voltage(n_cmd), "starboard": self.starboard.voltage(n_cmd)}

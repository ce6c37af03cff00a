"""Propulsion train per main shaft: motor voltage -> shaft speed -> thrust drive.

Shaft model (per shaft, speeds in rev/s positive ahead, voltages in V):

    dn/dt = (n_ss(V_sat) - n) / tau_m          (first-order lag)

where the steady speed n_ss is the torque balance of a permanent-magnet DC motor with
the propeller load and Coulomb friction, all written as speeds (divide the torques by the
motor's torque-per-speed slope Kt*Ke/R):

    K*V - n - c*n*|n| - f*sign(n) = 0,   and n_ss = 0 while |K*V| <= f (breakaway),

K the no-load speed per volt, c the propeller load (torque ~ n^2 at low advance), f the
Coulomb friction. Writing the lag on n_ss keeps the right-hand side Lipschitz in n (RK4 sees
no sign(n) switch), makes :func:`steady_shaft_speed` exact and gives a true first-order lag.

Calibration (chapter IV.E, Fig. 4.9: "the starboard shaft will produce approximately
8.5 rps for an applied voltage of 24 volts, while the port shaft produces almost 10 rps";
the difference is friction from a misaligned starboard train, IV.D.2):
* K = (800 rpm / 60) / 24 V: the no-load speed at full voltage is taken to be the 800 rpm
  "maximum propeller revolution" of chapter V - an ASSUMPTION (the text gives no motor data);
* c = 0.03 s/rev - ASSUMPTION (load torque of the propeller, about a fifth of the drive
  at full speed);
* f per shaft is then fixed by the published 24 V speeds: f = K*24 - n24 - c*n24^2,
  0.33 rev/s port, 2.67 rev/s starboard (see :meth:`ShaftParams.calibrated`);
* tau_m = 0.2 s - ASSUMPTION (small DC motor plus propeller; much faster than the 3.1 s
  thrust lag tau that the identification lumped into F).

Voltage saturation: the drive cannot exceed the 24 V battery, so |V| is limited to
``voltage_limit`` - that is the actuator's physics, applied by :func:`applied_voltage`,
which reports it via :func:`is_saturated`; a NaN/inf voltage is an error (ValueError).

Failures (:class:`ShaftFailure`): STOPPED - the shaft does not turn (seized or an
unpowered motor): n_ss = 0, no thrust (the 1999 validation run in which "the starboard
shaft was not turning", VIII); FREEWHEEL - the motor and shaft spin with no propeller load
(e.g. the loose universal joint found afterwards), so they run faster and produce no thrust.
A partial ``thrust_loss`` fraction (fouled or damaged propeller) scales the thrust.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

from plant.checks import finite, finite_float
from plant.surge import N_SHAFTS, SurgeParams, shaft_thrust

MAX_PROPELLER_RPM = 800.0
"""Chapter V: 'a maximum propeller revolution of 800 rpm'."""

VOLTAGE_LIMIT = 24.0
"""Propulsion battery voltage, V."""


class ShaftFailure(enum.Enum):
    """State of one main shaft."""

    NONE = "none"
    STOPPED = "stopped"  # does not turn, no thrust
    FREEWHEEL = "freewheel"  # spins unloaded, no thrust


Failures = Sequence[ShaftFailure | str]
"""Per-shaft failure states [port, starboard] (enum members or their string values)."""


@dataclass(frozen=True)
class ShaftParams:
    """One shaft's motor/propeller train. gain_rps_per_volt K (rev/s/V), load_coeff c
    (s/rev), friction_rps f (rev/s), time_constant_s tau_m (s), voltage_limit (V)."""

    gain_rps_per_volt: float
    load_coeff: float
    friction_rps: float
    time_constant_s: float = 0.2
    voltage_limit: float = VOLTAGE_LIMIT

    def __post_init__(self) -> None:
        for f in fields(self):
            finite_float(f"ShaftParams.{f.name}", getattr(self, f.name))
        for name in ("gain_rps_per_volt", "time_constant_s", "voltage_limit"):
            finite_float(f"ShaftParams.{name}", getattr(self, name), positive=True)
        for name in ("load_coeff", "friction_rps"):
            finite_float(f"ShaftParams.{name}", getattr(self, name), nonnegative=True)

    @classmethod
    def calibrated(cls, speed_at_limit_rps: float,
                   gain_rps_per_volt: float = MAX_PROPELLER_RPM / 60.0 / VOLTAGE_LIMIT,
                   load_coeff: float = 0.03, time_constant_s: float = 0.2,
                   voltage_limit: float = VOLTAGE_LIMIT) -> ShaftParams:
        """The shaft whose steady speed at ``voltage_limit`` is ``speed_at_limit_rps``: the
        friction is what the torque balance leaves over, f = K*V - n - c*n^2."""
        n = finite_float("speed_at_limit_rps", speed_at_limit_rps, positive=True)
        friction = gain_rps_per_volt * voltage_limit - n - load_coeff * n * n
        if friction < 0:
            raise ValueError(f"speed_at_limit_rps={n} exceeds what gain_rps_per_volt and "
                             f"load_coeff allow at {voltage_limit} V (friction would be "
                             f"{friction:.3g} rev/s)")
        return cls(gain_rps_per_volt, load_coeff, friction, time_constant_s, voltage_limit)


PORT = ShaftParams.calibrated(10.0)
"""Port shaft: almost 10 rev/s at 24 V (Fig. 4.9)."""

STARBOARD = ShaftParams.calibrated(8.5)
"""Starboard shaft: about 8.5 rev/s at 24 V - more friction (misalignment)."""


def as_failure(name: str, failure: ShaftFailure | str) -> ShaftFailure:
    """``failure`` as a :class:`ShaftFailure` (enum or its value); ValueError naming ``name``."""
    if isinstance(failure, ShaftFailure):
        return failure
    try:
        return ShaftFailure(failure)
    except ValueError:
        known = ", ".join(f.value for f in ShaftFailure)
        raise ValueError(f"{name}: unknown shaft failure {failure!r} (known: {known})") from None


def applied_voltage(voltage: ArrayLike, params: ShaftParams) -> np.ndarray | float:
    """The voltage the drive delivers: ``voltage`` limited to +/- voltage_limit (V).
    NaN/inf raises ValueError naming ``voltage``. A Python float gives a float."""
    lim = params.voltage_limit
    if type(voltage) is float and math.isfinite(voltage):  # one shaft's voltage, as is
        return min(max(voltage, -lim), lim)
    return np.clip(finite("voltage", voltage), -lim, lim)


def is_saturated(voltage: ArrayLike, params: ShaftParams) -> np.ndarray:
    """True where the commanded ``voltage`` exceeds the drive's limit."""
    return np.abs(finite("voltage", voltage)) > params.voltage_limit


def steady_shaft_speed(voltage: ArrayLike, params: ShaftParams,
                       failure: ShaftFailure | str = ShaftFailure.NONE) -> np.ndarray:
    """Steady shaft speed n_ss (rev/s) at a constant ``voltage`` (V, saturated at the limit).

    Solves K*V = n + c*n|n| + f*sign(n); zero inside the breakaway band |K*V| <= f.
    """
    failure = as_failure("failure", failure)
    v = applied_voltage(voltage, params)
    if failure is ShaftFailure.STOPPED:
        return np.zeros_like(v)
    c = 0.0 if failure is ShaftFailure.FREEWHEEL else params.load_coeff
    excess = np.maximum(np.abs(params.gain_rps_per_volt * v) - params.friction_rps, 0.0)
    if c > 0.0:
        mag = 2.0 * excess / (1.0 + np.sqrt(1.0 + 4.0 * c * excess))  # stable quadratic root
    else:
        mag = excess
    return np.sign(v) * mag


def voltage_for_speed(speed: ArrayLike, params: ShaftParams) -> np.ndarray:
    """Inverse of :func:`steady_shaft_speed` for a healthy shaft: the voltage (V) that
    holds ``speed`` (rev/s). ValueError if the speed needs more than voltage_limit."""
    n = finite("speed", speed)
    v = (n + params.load_coeff * n * np.abs(n) + params.friction_rps * np.sign(n)) \
        / params.gain_rps_per_volt
    if np.any(np.abs(v) > params.voltage_limit * (1 + 1e-12)):
        raise ValueError(f"speed {speed!r} rev/s needs more than {params.voltage_limit} V "
                         f"(max {float(steady_shaft_speed(params.voltage_limit, params)):.4g} "
                         f"rev/s)")
    return v


def shaft_derivative(speed: ArrayLike, voltage: ArrayLike, params: ShaftParams,
                     failure: ShaftFailure | str = ShaftFailure.NONE) -> np.ndarray:
    """dn/dt (rev/s^2) = (n_ss(V) - n) / tau_m."""
    n = np.asarray(speed, dtype=float)
    return (steady_shaft_speed(voltage, params, failure) - n) / params.time_constant_s


def shaft_step(speed: ArrayLike, voltage: ArrayLike, dt: float, params: ShaftParams,
               failure: ShaftFailure | str = ShaftFailure.NONE) -> np.ndarray:
    """Shaft speed (rev/s) after ``dt`` (s) with ``voltage`` held: the exact solution of the
    lag, n_ss + (n - n_ss) * exp(-dt/tau_m)."""
    n = finite("speed", speed)
    dt = finite_float("dt", dt, positive=True)
    n_ss = steady_shaft_speed(voltage, params, failure)
    return n_ss + (n - n_ss) * math.exp(-dt / params.time_constant_s)


def thrust_factor(failure: ShaftFailure | str = ShaftFailure.NONE,
                  thrust_loss: float = 0.0) -> float:
    """Fraction of the healthy thrust a shaft delivers: 0 if failed, else 1 - thrust_loss."""
    failure = as_failure("failure", failure)
    loss = finite_float("thrust_loss", thrust_loss)
    if not 0.0 <= loss <= 1.0:
        raise ValueError(f"thrust_loss must lie in [0, 1], got {thrust_loss!r}")
    return 0.0 if failure is not ShaftFailure.NONE else 1.0 - loss


def thrust_factors(failures: Failures = (ShaftFailure.NONE, ShaftFailure.NONE),
                   thrust_loss: ArrayLike = (0.0, 0.0)) -> np.ndarray:
    """Per-shaft thrust factors [port, starboard] for :func:`plant.surge.shaft_thrust`."""
    if len(failures) != N_SHAFTS or len(thrust_loss) != N_SHAFTS:
        raise ValueError(f"failures and thrust_loss need {N_SHAFTS} entries [port, starboard], "
                         f"got {failures!r}, {thrust_loss!r}")
    return np.array([thrust_factor(f, x) for f, x in zip(failures, thrust_loss, strict=True)])


def shaft_thrusts(shaft_speeds: ArrayLike, u_r: ArrayLike, surge_params: SurgeParams,
                  failures: Failures = (ShaftFailure.NONE, ShaftFailure.NONE),
                  thrust_loss: ArrayLike = (0.0, 0.0)) -> np.ndarray:
    """Thrust drive of each shaft (m/s^2), shape (..., 2): beta/2 n|n| + gamma/2 |n| u_r,
    times the astern efficiency when n < 0 and the shaft's thrust factor."""
    n = finite("shaft_speeds", shaft_speeds, last_dim=N_SHAFTS)
    return shaft_thrust(n, u_r, surge_params, thrust_factors(failures, thrust_loss))

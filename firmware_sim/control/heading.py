"""Heading autopilot: PD on the heading error wrapped to (-180, 180] deg, rudder saturation,
directional-gyro offset correction.

Lessons of the sea trials (phoenix-facts sec. 8): a heading command must always turn the
shortest way (a vehicle timed out "turning the long way"), and a sign error in the
directional-gyro offset doubled the heading error. Hence:

* :func:`wrap_deg` maps every angle difference into (-180, 180]; :func:`heading_error_deg`
  = wrap(command - heading), so a 350 -> 10 deg command is +20 deg (to starboard), never
  -340;
* :func:`corrected_heading_deg`: the gyro reads ``true + offset``; the correction SUBTRACTS
  the calibrated offset (``sign=-1``, the only right one; ``sign=+1`` is the sea-trial bug,
  kept as a parameter so the drill can reproduce it);
* :func:`step`: rudder = kp * e - kd * r (a positive error, command to starboard, gives
  positive rudder, bow to starboard), saturated at +/- the rudder limit, the saturation
  reported.

Units: angles in deg at the interface (the compass/gyro words), rudder in rad, rates in
deg/s. Gains come from the first-order Nomoto design model T r' + r = K delta
(:func:`pd_gains`); the firmware never imports plant/.

Hovering (station keeping: no rudder authority at u ~ 0) the same PD commands a yaw
MOMENT (N m) instead (:class:`MomentGains`, :func:`moment_pd_gains` on the design model
I r' + d r = N, :func:`moment_step`), which :func:`thruster_volts` allocates to the two
lateral tunnel thrusters (bow to starboard and stern to port for a positive moment, each
F = F_ref V|V|/V_ref^2). Without a rate gyro the rate comes from the heading itself
(:func:`heading_rate_deg_s`: the wrapped difference of two words over their time apart).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

CONTROL_PERIOD_S = 0.125
"""The 8 Hz loop of the Phoenix firmware (phoenix-facts sec. 2)."""


def wrap_deg(angle_deg: ArrayLike) -> np.ndarray:
    """Angle (deg) mapped into (-180, 180]."""
    a = np.asarray(angle_deg, float)
    w = np.mod(a, 360.0)
    return np.where(w > 180.0, w - 360.0, w)


def heading_error_deg(command_deg: ArrayLike, heading_deg: ArrayLike) -> np.ndarray:
    """Signed shortest turn from ``heading_deg`` to ``command_deg`` (deg, (-180, 180]);
    positive = turn to starboard (heading increasing)."""
    return wrap_deg(np.asarray(command_deg, float) - np.asarray(heading_deg, float))


def unwrapped_error_deg(command_deg: ArrayLike, heading_deg: ArrayLike,
                        reference_deg: float = 0.0) -> np.ndarray:
    """The sea-trial heading error WITHOUT the shortest-turn fix (deg, in (-360, 360)):
    command and heading, relative to the mission's initialised reference ``reference_deg``
    (the directional gyro's zero), each taken in (-180, 180] (the range of the atan2
    bearing of the waypoint guidance) and subtracted as they are. Across +/-180 it turns
    the long way: command +173 from heading -166 is +339 (starboard, the long way), not
    -21. Kept only to reproduce Table D.1's timeout at (100, -85) (turn it on with the
    mission's ``shortest_turn = false``)."""
    return (wrap_deg(np.asarray(command_deg, float) - reference_deg)
            - wrap_deg(np.asarray(heading_deg, float) - reference_deg))


def turn_error_deg(command_deg: float, heading_deg: float, shortest: bool = True,
                   reference_deg: float = 0.0) -> float:
    """The heading error the autopilot acts on: :func:`heading_error_deg` (the shortest
    turn, the fix of Table D.1) or, ``shortest=False``, :func:`unwrapped_error_deg`."""
    if shortest:
        return float(heading_error_deg(command_deg, heading_deg))
    return float(unwrapped_error_deg(command_deg, heading_deg, reference_deg))


def corrected_heading_deg(measured_deg: ArrayLike, offset_deg: float, sign: int = -1
                          ) -> np.ndarray:
    """Gyro heading with its calibrated offset applied, in [0, 360) deg.

    The directional gyro reads ``true + offset_deg``; ``sign=-1`` subtracts it (correct).
    ``sign=+1`` adds it - the sea-trial sign error, which doubles the heading error."""
    if sign not in (-1, 1):
        raise ValueError(f"sign must be -1 (subtract the offset) or +1, got {sign!r}")
    return np.mod(np.asarray(measured_deg, float) + sign * float(offset_deg), 360.0)


def heading_rate_deg_s(previous_deg: float, heading_deg: float, dt_s: float) -> float:
    """Yaw rate (deg/s, positive to starboard) from two heading words ``dt_s`` s apart: the
    wrapped difference, so 359 -> 1 deg is +2 deg, not -358."""
    if not (math.isfinite(dt_s) and dt_s > 0):
        raise ValueError(f"dt_s must be finite and > 0, got {dt_s!r}")
    return float(wrap_deg(heading_deg - previous_deg)) / dt_s


def _check_gains(obj: object, names: tuple[str, ...], positive: tuple[str, ...]) -> None:
    for name in names:
        v = getattr(obj, name)
        if not math.isfinite(v) or v < 0 or (name in positive and v == 0):
            raise ValueError(f"{type(obj).__name__}.{name} must be finite and positive, "
                             f"got {v!r}")


def _pd(command_deg: float, heading_deg: float, rate_deg_s: float, kp: float, kd: float,
        limit: float) -> tuple[float, float, bool]:
    """(output, wrapped error deg, saturated): kp e - kd r, e and r in rad and rad/s,
    saturated at +/- ``limit``; the one law the rudder and the thrusters share."""
    for name, v in (("command_deg", command_deg), ("heading_deg", heading_deg),
                    ("rate_deg_s", rate_deg_s)):
        if not math.isfinite(v):
            raise ValueError(f"heading autopilot: {name} must be finite, got {v!r}")
    e = float(heading_error_deg(command_deg, heading_deg))
    raw = kp * math.radians(e) - kd * math.radians(rate_deg_s)
    return min(limit, max(-limit, raw)), e, abs(raw) > limit


@dataclass(frozen=True)
class HeadingGains:
    """kp: rudder rad per rad of heading error; kd: rudder rad per rad/s of yaw rate;
    rudder_limit_rad: saturation (Phoenix rudders: 0.4 rad)."""

    kp: float
    kd: float
    rudder_limit_rad: float = 0.4

    def __post_init__(self) -> None:
        _check_gains(self, ("kp", "kd", "rudder_limit_rad"), ("kp", "rudder_limit_rad"))


def pd_gains(k_per_s: float, t_s: float, wn_rad_s: float, zeta: float,
             rudder_limit_rad: float = 0.4) -> HeadingGains:
    """PD gains placing the closed loop of the Nomoto model T r' + r = K delta,
    delta = kp e - kd r, at T psi'' + (1 + K kd) psi' + K kp psi = K kp psi_c, i.e.
    natural frequency ``wn_rad_s`` and damping ``zeta``: kp = T wn^2 / K,
    kd = (2 zeta wn T - 1) / K. ValueError if that needs a negative kd."""
    for name, v in (("k_per_s", k_per_s), ("t_s", t_s), ("wn_rad_s", wn_rad_s),
                    ("zeta", zeta)):
        if not math.isfinite(v) or v <= 0:
            raise ValueError(f"pd_gains: {name} must be finite and positive, got {v!r}")
    kd = (2.0 * zeta * wn_rad_s * t_s - 1.0) / k_per_s
    if kd < 0:
        raise ValueError(f"pd_gains: wn_rad_s={wn_rad_s!r}, zeta={zeta!r} need kd < 0 with "
                         f"T={t_s!r} s (the open loop is already faster); raise wn or zeta")
    return HeadingGains(t_s * wn_rad_s ** 2 / k_per_s, kd, rudder_limit_rad)


@dataclass(frozen=True)
class RudderCommand:
    """One autopilot output: rudder (rad, within the limit), the heading error used (deg)
    and whether the law was saturated."""

    rudder_rad: float
    error_deg: float
    saturated: bool


def step(command_deg: float, heading_deg: float, rate_deg_s: float, gains: HeadingGains
         ) -> RudderCommand:
    """The rudder for one tick: PD on the wrapped heading error and the measured yaw rate
    (deg/s, positive to starboard), saturated at +/- ``gains.rudder_limit_rad``."""
    return RudderCommand(*_pd(command_deg, heading_deg, rate_deg_s, gains.kp, gains.kd,
                              gains.rudder_limit_rad))


# ---------------------------------------------------------------- hover: tunnel thrusters


@dataclass(frozen=True)
class MomentGains:
    """kp: yaw moment N m per rad of heading error; kd: N m per rad/s of yaw rate;
    limit_nm: the largest moment the thrusters give (both at the voltage limit)."""

    kp: float
    kd: float
    limit_nm: float

    def __post_init__(self) -> None:
        _check_gains(self, ("kp", "kd", "limit_nm"), ("kp", "limit_nm"))


def moment_pd_gains(inertia_kg_m2: float, damping_n_m_s: float, wn_rad_s: float,
                    zeta: float, limit_nm: float) -> MomentGains:
    """PD gains placing the closed loop of the design model I r' + d r = N,
    N = kp e - kd r, at I psi'' + (d + kd) psi' + kp psi = kp psi_c: kp = I wn^2,
    kd = 2 zeta wn I - d. ValueError if that needs a negative kd."""
    for name, v in (("inertia_kg_m2", inertia_kg_m2), ("wn_rad_s", wn_rad_s),
                    ("zeta", zeta), ("limit_nm", limit_nm)):
        if not math.isfinite(v) or v <= 0:
            raise ValueError(f"moment_pd_gains: {name} must be finite and positive, got {v!r}")
    if not math.isfinite(damping_n_m_s) or damping_n_m_s < 0:
        raise ValueError(f"moment_pd_gains: damping_n_m_s must be finite and >= 0, got "
                         f"{damping_n_m_s!r}")
    kd = 2.0 * zeta * wn_rad_s * inertia_kg_m2 - damping_n_m_s
    if kd < 0:
        raise ValueError(f"moment_pd_gains: wn_rad_s={wn_rad_s!r}, zeta={zeta!r} need kd < 0 "
                         f"(the hull's damping {damping_n_m_s!r} N m s is already more)")
    return MomentGains(inertia_kg_m2 * wn_rad_s ** 2, kd, limit_nm)


@dataclass(frozen=True)
class MomentCommand:
    """One hovering autopilot output: yaw moment (N m, within the limit), the heading error
    used (deg) and whether the law was saturated."""

    moment_nm: float
    error_deg: float
    saturated: bool


def moment_step(command_deg: float, heading_deg: float, rate_deg_s: float,
                gains: MomentGains) -> MomentCommand:
    """The yaw moment for one tick: the same PD on the wrapped error as :func:`step`."""
    return MomentCommand(*_pd(command_deg, heading_deg, rate_deg_s, gains.kp, gains.kd,
                              gains.limit_nm))


@dataclass(frozen=True)
class TunnelThrusters:
    """The lateral tunnel thrusters as the firmware knows them (vehicle data, not the
    plant): arms_m = (|x_bow|, |x_stern|) m; force_ref_n (N) at ref_v (V), F = force_ref_n
    V|V| / ref_v^2 to starboard; limit_v: the battery voltage."""

    arms_m: tuple[float, float] = (0.585, 0.585)
    force_ref_n: float = 22.25
    ref_v: float = 24.0
    limit_v: float = 24.0

    def __post_init__(self) -> None:
        vals = (*self.arms_m, self.force_ref_n, self.ref_v, self.limit_v)
        if len(self.arms_m) != 2 or not all(math.isfinite(v) and v > 0 for v in vals):
            raise ValueError(f"TunnelThrusters: arms_m (2), force_ref_n, ref_v, limit_v must "
                             f"be finite and > 0, got {self!r}")

    def max_moment_nm(self) -> float:
        """Moment (N m) of a pure turn with both at the voltage limit."""
        return self.force_ref_n * (self.limit_v / self.ref_v) ** 2 * sum(self.arms_m)


def thruster_volts(moment_nm: float, th: TunnelThrusters) -> tuple[tuple[float, float], bool]:
    """([bow, stern] volts, saturated) giving the yaw moment ``moment_nm`` (N m, positive
    bow to starboard) as a pure turn: bow force +F to starboard, stern -F, with
    F = N / (arm_bow + arm_stern); V = sign(F) ref_v sqrt(|F| / force_ref), saturated at
    +/- limit_v (reported)."""
    if not math.isfinite(moment_nm):
        raise ValueError(f"thruster_volts: moment_nm must be finite, got {moment_nm!r}")
    f = moment_nm / sum(th.arms_m)
    v = math.copysign(th.ref_v * math.sqrt(abs(f) / th.force_ref_n), f)
    sat = abs(v) > th.limit_v
    v = min(th.limit_v, max(-th.limit_v, v))
    return (v, -v), sat


# ---------------------------------------------------------------- sliding mode (NPS AUV)


@dataclass(frozen=True)
class SlidingGains:
    """Sliding-mode law after Healey & Lienard (1993), on a second-order design model
    M x'' + D x' = b u of one degree of freedom (heading: x = psi rad, M = I_z with added
    inertia kg m^2, D N m s; depth: x = z m, M kg, D N s/m; pitch: x = theta rad):

        e = x - x_c                                      (error, x's unit)
        sigma = x' + lam e                               (x's unit per s)
        u = (D x' - M lam x' - M eta sat(sigma / phi)) / b,   saturated at +/- limit

    so that sigma' = -eta sat(sigma/phi) while the actuator is not saturated: sigma
    reaches the boundary layer |sigma| < phi in |sigma0|/eta s, then e decays with time
    constant 1/lam (inside the layer the law is a PD with poles -lam and -eta/phi).
    lam 1/s, eta (x unit)/s^2, phi (x unit)/s; limit in the actuator's unit."""

    lam: float
    eta: float
    phi: float
    inertia: float
    damping: float
    limit: float

    def __post_init__(self) -> None:
        _check_gains(self, ("lam", "eta", "phi", "inertia", "damping", "limit"),
                     ("lam", "eta", "phi", "inertia", "limit"))


def sliding_law(error: float, rate: float, gains: SlidingGains, effectiveness: float = 1.0
                ) -> tuple[float, float, bool]:
    """(actuator within the limit, sigma, saturated) of :class:`SlidingGains` for the error
    e = x - x_c and the rate x'; ``effectiveness`` b (signed, non-zero: the model's
    generalised force per unit of actuator)."""
    if not (math.isfinite(error) and math.isfinite(rate)):
        raise ValueError(f"sliding_law: error and rate must be finite, got {error!r}, {rate!r}")
    if not (math.isfinite(effectiveness) and effectiveness != 0):
        raise ValueError(f"sliding_law: effectiveness must be finite and non-zero, got "
                         f"{effectiveness!r}")
    g = gains
    sigma = rate + g.lam * error
    sat = max(-1.0, min(1.0, sigma / g.phi))
    raw = (g.damping * rate - g.inertia * (g.lam * rate + g.eta * sat)) / effectiveness
    return min(g.limit, max(-g.limit, raw)), sigma, abs(raw) > g.limit


@dataclass(frozen=True)
class SlidingCommand:
    """One sliding-mode heading output: actuator (rudder rad or moment N m, within the
    limit), the turn error used (deg, positive = to starboard), sigma (rad/s), saturated."""

    output: float
    error_deg: float
    sigma: float
    saturated: bool


def sliding_step(command_deg: float, heading_deg: float, rate_deg_s: float,
                 gains: SlidingGains, effectiveness: float = 1.0,
                 shortest: bool = True, reference_deg: float = 0.0) -> SlidingCommand:
    """The heading actuator for one tick: :func:`sliding_law` with e = -(turn error) in rad
    and r in rad/s. ``effectiveness``: b, the yaw moment per unit of actuator (1 for a
    moment command; b_delta u^2 N m/rad for the rudders at speed u), > 0 (positive actuator
    = bow to starboard). ``shortest``, ``reference_deg``: the turn error of
    :func:`turn_error_deg`."""
    for name, v in (("command_deg", command_deg), ("heading_deg", heading_deg),
                    ("rate_deg_s", rate_deg_s)):
        if not math.isfinite(v):
            raise ValueError(f"heading autopilot: {name} must be finite, got {v!r}")
    if not effectiveness > 0:
        raise ValueError(f"sliding_step: effectiveness must be > 0, got {effectiveness!r}")
    err = turn_error_deg(command_deg, heading_deg, shortest, reference_deg)
    out, sigma, sat = sliding_law(-math.radians(err), math.radians(rate_deg_s), gains,
                                  effectiveness)
    return SlidingCommand(out, err, sigma, sat)

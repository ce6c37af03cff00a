"""Scenario definitions: TOML files -> frozen dataclasses.

One schema serves the in-process study (:mod:`hil.study`) and the HIL runner. A scenario
file has the top-level keys ``name`` and ``description`` and the tables below (every
field optional; defaults are the dataclass defaults). Unknown tables or fields raise a
ValueError naming them, so a typo never silently falls back to a default.

Frames and units: positions in metres, velocities in m/s, angles in degrees; directions
of waves are nautical "from" (degrees true, clockwise from north), directions of currents
are "to". The vehicle's surge axis points along ``vehicle.heading_deg``; the surge
disturbance u_f is the NED water velocity projected on that axis.

Built-in scenarios live in ``hil/scenarios/*.toml`` and are found by name
(:func:`builtin_names`, :func:`load`).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from firmware_sim.model import SurgeModelParams

SCENARIO_DIR = Path(__file__).with_name("scenarios")
DEFAULT_SCENARIO = "station-keep"
CONTROLLERS = ("none", "lqr", "lqr-ar", "smc", "dcc", "open-loop")
SEA_KINDS = ("none", "regular", "spectrum", "record")


@dataclass(frozen=True)
class RunSpec:
    """Timing of a run. ``settle_s``: statistics start after this (s)."""

    duration_s: float = 600.0
    settle_s: float = 60.0
    seed: int = 1
    control_rate_hz: float = 8.0
    plant_substeps: int = 2
    setpoint_m: float = 0.0
    initial_position_m: float = 0.0


@dataclass(frozen=True)
class SeaSpec:
    """The seaway.

    kind: ``none`` (still water), ``regular`` (one Airy wave of ``height_m``, ``period_s``),
    ``spectrum`` (random-phase synthesis of ``spectrum`` with ``hs_m``/``tp_s``) or
    ``record`` (a buoy displacement record, ``record_file``; ``buoy`` means the shipped
    record :data:`hil.data.BUOY_RECORD`), whose elevation is multiplied by ``record_scale``
    (``record_hs_m`` > 0 instead sets the scale so that 4 std(z) equals it).
    ``water_depth_m``: still-water depth. Directions nautical "from" (deg true).
    """

    kind: str = "spectrum"
    spectrum: str = "ittc"
    hs_m: float = 1.0
    tp_s: float = 0.0  # 0: the spectrum's own (ITTC has Hs only)
    height_m: float = 1.0
    period_s: float = 10.0
    water_depth_m: float = 45.0
    direction_from_deg: float = 0.0
    n_freq: int = 256
    n_dir: int = 1
    spreading_s: float = 10.0
    record_file: str = "buoy"
    record_scale: float = 1.0
    record_hs_m: float = 0.0
    record_cutoff_hz: float = 0.4


@dataclass(frozen=True)
class CurrentSpec:
    """Steady current: speed (m/s) toward ``direction_to_deg`` (deg true)."""

    speed_mps: float = 0.0
    direction_to_deg: float = 0.0


VEHICLE_MODELS = ("surge", "6dof")
"""``vehicle.model``: the plant process's vehicle model."""


@dataclass(frozen=True)
class VehicleSpec:
    """Vehicle placement: depth below the still-water level (m), surge-axis heading (deg
    true), plant model ``propulsion``: ``ideal`` (shafts turn at the commanded speed, the
    chapter-V model) or ``motor`` (voltage map + motor lag per shaft, the flown chain).
    ``hull``: ``phoenix`` (the plant's defaults: ~2 lb buoyant, less thrust astern) or
    ``eq2.94`` (neutrally buoyant, symmetric thrust: the model of the chapter-V studies).
    ``model``: the plant process's vehicle, ``surge`` (eq. 2.94 along the station axis,
    the default) or ``6dof`` (plant.sixdof: the full Phoenix, rudders, planes and four
    tunnel thrusters, the same hull and shafts)."""

    depth_m: float = 10.0
    heading_deg: float = 0.0
    propulsion: str = "ideal"
    hull: str = "phoenix"
    north_m: float = 0.0
    east_m: float = 0.0
    model: str = "surge"


@dataclass(frozen=True)
class SensorSpec:
    """Simulated sensors (vendor figures, phoenix-facts sec. 6).

    ADV (SonTek ADVOcean): noise ~1 % of the range at 25 Hz, averaged to ``adv_rate_hz``
    (std scales with sqrt(rate/25)), plus the 0.25 cm/s accuracy floor as white noise.
    DVL (RDI WHN-1200): short-term 0.3 cm/s. Navigation X: white ``nav_noise_m`` (no vendor
    figure; a dead-reckoned fix). ``excess_noise`` multiplies the ADV noise (in-water ADV
    noise was far above the vendor figure). ``*_noise_*`` < 0 means "vendor figure".
    """

    nav_rate_hz: float = 8.0
    adv_rate_hz: float = 6.0
    dvl_rate_hz: float = 2.0
    adv_range_cm_s: float = 50.0
    adv_noise_mps: float = -1.0
    dvl_noise_mps: float = -1.0
    nav_noise_m: float = 0.01
    excess_noise: float = 1.0


@dataclass(frozen=True)
class ModelSpec:
    """The firmware's own surge model (eq. 2.94), the one its EKF, SMC and LQR designs
    use: alpha (1/m, < 0), beta (m/rev^2, one equivalent shaft, > 0), gamma (1/rev),
    tau (s, > 0). Defaults: Table 4.1, as identified in Monterey Harbor on 5 Mar 1999.
    ``phoenix-hil identify`` writes this table for another vehicle. The plant's truth keeps
    its own parameters (``vehicle.hull``): a model that differs from the vehicle is what a
    re-identified firmware flies."""

    alpha: float = SurgeModelParams.alpha
    beta: float = SurgeModelParams.beta
    gamma: float = SurgeModelParams.gamma
    tau: float = SurgeModelParams.tau


@dataclass(frozen=True)
class SMCSpec:
    """Sliding-mode gains (chapter V: eta = 100, phi = 1.0, lambda = 0.5). ``eta_acts_on``:
    the firmware's reading of eta (``n_abs_n``: switching gain on n|n|, rev^2/s^2, the
    default; ``sigma_dot``: the literal sigma' = -eta sat(sigma/phi)), see
    :mod:`firmware_sim.control.smc`."""

    eta: float = 100.0
    phi: float = 1.0
    lam: float = 0.5
    n_max_rpm: float = 800.0
    eta_acts_on: str = "n_abs_n"


@dataclass(frozen=True)
class LQRSpec:
    """LQR weights on [X, u_r, F] deviations (m, m/s, m/s^2)^-2 and on the input deviation
    (rev/s)^-2; linearised about holding station in the along-hull current ``u_c`` (m/s,
    -0.1 in chapter V); ``ar_order`` of the Case II disturbance model (6 in chapter V);
    ``saturate``: clip at n_max (false: the unlimited propellers of Case I)."""

    q: tuple[float, ...] = (1.0, 0.0, 0.0)
    r: float = 1e-3
    u_c: float = -0.1
    ar_order: int = 6
    saturate: bool = True


@dataclass(frozen=True)
class EKFSpec:
    """EKF measurement-noise variances in the millimetre system of
    :mod:`firmware_sim.control.ekf`: r_nav mm^2, r_adv and r_dvl (mm/s)^2. Chapter VI:
    R_ADV = 10 (first flown, tracked the ADV noise into the propellers) and 100 (final).
    ``ar_order``: order of the AR model of u_f inside the filter (4 as flown)."""

    r_adv: float = 100.0
    r_dvl: float = 9.0
    r_nav: float = 100.0
    ar_order: int = 4


@dataclass(frozen=True)
class ExciteSpec:
    """The open-loop identification input of ``controller.name = "open-loop"`` (chapter
    IV.D.1, :mod:`hil.excite`): square waves of ``periods_s`` (s), ``cycles`` of each, the
    cycles' amplitudes ``amplitude_rps`` (rev/s) times ``levels`` in turn; repeated if the
    run is longer."""

    amplitude_rps: float = 10.0
    periods_s: tuple[float, ...] = (20.0, 16.0, 12.5, 40.0, 8.0, 4.0)
    cycles: tuple[float, ...] = (5, 6, 6, 1, 3, 5)
    levels: tuple[float, ...] = (1.0, 0.7, 0.45)


@dataclass(frozen=True)
class ControllerSpec:
    """Which controller and its parameters. ``design_seed``: seed of the design record (a
    realisation of the scenario's sea, independent of the runs' seeds) to which the AR
    disturbance models of lqr-ar and the EKF are fitted - the firmware is designed once,
    before the runs, as in chapter V."""

    name: str = "dcc"
    design_seed: int = 0
    smc: SMCSpec = field(default_factory=SMCSpec)
    lqr: LQRSpec = field(default_factory=LQRSpec)
    ekf: EKFSpec = field(default_factory=EKFSpec)
    excite: ExciteSpec = field(default_factory=ExciteSpec)
    model: ModelSpec = field(default_factory=ModelSpec)


@dataclass(frozen=True)
class HeadingSpec:
    """Heading hold at hover (``[heading]``). ``yaw``: the plant integrates the yaw on the
    lateral tunnel thrusters (plant.yaw) and the firmware flies the heading autopilot
    (firmware_sim.tasks.heading); false (default): the heading stays vehicle.heading_deg
    and nothing is wired. ``schedule_t_s`` / ``schedule_deg``: the commanded heading
    (deg true) from each time (s) on, times increasing (empty: hold vehicle.heading_deg).
    ``offset_deg``, ``offset_sign``: the firmware's calibrated gyro offset and the sign it
    applies it with (-1 subtracts: right; +1: the sea-trial sign error). ``wn_rad_s``,
    ``zeta``: the PD's closed-loop design; ``rate_tau_s``: the rate estimate's low-pass.
    ``autopilot``: the heading task class (``module:Class``; another autopilot, or a
    drill's deliberately broken one, without a code change). ``mission``: "schedule" (the
    time schedule above) or "seaway" (firmware_sim.tasks.seaway: head into the dominant
    waves estimated online from the decoded ADV / compass / DVL words)."""

    yaw: bool = False
    schedule_t_s: tuple[float, ...] = ()
    schedule_deg: tuple[float, ...] = ()
    offset_deg: float = 0.0
    offset_sign: int = -1
    wn_rad_s: float = 0.5
    zeta: float = 0.9
    rate_tau_s: float = 0.5
    autopilot: str = "firmware_sim.tasks.heading:HeadingTask"
    mission: str = "schedule"  # or "seaway": head into the waves (firmware_sim.tasks.seaway)

    def schedule(self, initial_deg: float) -> list[tuple[float, float]]:
        """[(t_s, heading_deg), ...]; the initial heading held if the schedule is empty."""
        if not self.schedule_t_s:
            return [(0.0, float(initial_deg))]
        return list(zip(self.schedule_t_s, self.schedule_deg, strict=True))


@dataclass(frozen=True)
class Scenario:
    """A complete scenario."""

    name: str = "unnamed"
    description: str = ""
    run: RunSpec = field(default_factory=RunSpec)
    sea: SeaSpec = field(default_factory=SeaSpec)
    current: CurrentSpec = field(default_factory=CurrentSpec)
    vehicle: VehicleSpec = field(default_factory=VehicleSpec)
    sensors: SensorSpec = field(default_factory=SensorSpec)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    heading: HeadingSpec = field(default_factory=HeadingSpec)
    source: str = ""

    def with_overrides(self, overrides: dict[str, Any]) -> Scenario:
        """A copy with dotted-key overrides (``{"sea.hs_m": 0.5}``); validated."""
        return _validated(_apply(self, overrides))


# ---------------------------------------------------------------- building from dicts


def _coerce(value: Any, typ: Any, where: str) -> Any:
    """Coerce a TOML value to the dataclass field's type, or raise naming ``where``."""
    t = typ if isinstance(typ, str) else getattr(typ, "__name__", str(typ))
    if t == "bool":
        if isinstance(value, bool):
            return value
        raise ValueError(f"{where}: expected true/false, got {value!r}")
    if t == "int":
        if isinstance(value, bool) or not isinstance(value, int | float) or int(value) != value:
            raise ValueError(f"{where}: expected an integer, got {value!r}")
        return int(value)
    if t == "float":
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{where}: expected a number, got {value!r}")
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"{where}: must be finite, got {value!r}")
        return v
    if t == "str":
        if not isinstance(value, str):
            raise ValueError(f"{where}: expected a string, got {value!r}")
        return value
    if t.startswith("tuple"):
        if not isinstance(value, list | tuple):
            raise ValueError(f"{where}: expected a list of numbers, got {value!r}")
        return tuple(_coerce(v, "float", f"{where}[{i}]") for i, v in enumerate(value))
    raise TypeError(f"{where}: unsupported field type {t}")


def _build(cls: type, data: dict[str, Any], where: str) -> Any:
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a table, got {data!r}")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError(
            f"{where or 'scenario'}: unknown field(s) {', '.join(unknown)}; "
            f"known: {', '.join(known)}"
        )
    kwargs = {}
    for name, value in data.items():
        f = known[name]
        key = f"{where}.{name}" if where else name
        sub = _nested_type(f)
        kwargs[name] = _build(sub, value, key) if sub else _coerce(value, f.type, key)
    return cls(**kwargs)


def _nested_type(f: dataclasses.Field) -> type | None:
    t = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
    return _NESTED.get(t)


_NESTED: dict[str, type] = {
    c.__name__: c
    for c in (RunSpec, SeaSpec, CurrentSpec, VehicleSpec, SensorSpec, SMCSpec, LQRSpec,
              EKFSpec, ExciteSpec, ModelSpec, ControllerSpec, HeadingSpec)
}


def _validated(s: Scenario) -> Scenario:
    """Range checks with messages naming the field."""

    def pos(v: float, key: str) -> None:
        if not v > 0:
            raise ValueError(f"{key}: must be > 0, got {v!r}")

    def nonneg(v: float, key: str) -> None:
        if not v >= 0:
            raise ValueError(f"{key}: must be >= 0, got {v!r}")

    r = s.run
    pos(r.duration_s, "run.duration_s")
    nonneg(r.settle_s, "run.settle_s")
    if r.settle_s >= r.duration_s:
        raise ValueError(f"run.settle_s: {r.settle_s} must be below run.duration_s {r.duration_s}")
    pos(r.control_rate_hz, "run.control_rate_hz")
    if r.plant_substeps < 1:
        raise ValueError(f"run.plant_substeps: must be >= 1, got {r.plant_substeps}")
    if r.seed < 0:
        raise ValueError(f"run.seed: must be >= 0, got {r.seed}")
    sea = s.sea
    if sea.kind not in SEA_KINDS:
        raise ValueError(f"sea.kind: unknown {sea.kind!r}; known: {', '.join(SEA_KINDS)}")
    pos(sea.water_depth_m, "sea.water_depth_m")
    if sea.kind == "spectrum":
        pos(sea.hs_m, "sea.hs_m")
        nonneg(sea.tp_s, "sea.tp_s")
        if sea.n_freq < 1 or sea.n_dir < 1:
            raise ValueError("sea.n_freq/sea.n_dir: must be >= 1")
    if sea.kind == "regular":
        pos(sea.height_m, "sea.height_m")
        pos(sea.period_s, "sea.period_s")
    if sea.kind == "record":
        pos(sea.record_scale, "sea.record_scale")
        nonneg(sea.record_hs_m, "sea.record_hs_m")
        pos(sea.record_cutoff_hz, "sea.record_cutoff_hz")
        record_path(sea)
    nonneg(s.current.speed_mps, "current.speed_mps")
    v = s.vehicle
    nonneg(v.depth_m, "vehicle.depth_m")
    if sea.kind != "none" and v.depth_m >= sea.water_depth_m:
        raise ValueError(
            f"vehicle.depth_m: {v.depth_m} m is at or below the seabed (sea.water_depth_m "
            f"{sea.water_depth_m} m)"
        )
    if v.propulsion not in ("ideal", "motor"):
        raise ValueError(f"vehicle.propulsion: unknown {v.propulsion!r}; known: ideal, motor")
    if v.hull not in ("phoenix", "eq2.94"):
        raise ValueError(f"vehicle.hull: unknown {v.hull!r}; known: phoenix, eq2.94")
    if v.model not in VEHICLE_MODELS:
        raise ValueError(f"vehicle.model: unknown {v.model!r}; known: "
                         f"{', '.join(VEHICLE_MODELS)}")
    se = s.sensors
    for key in ("nav_rate_hz", "adv_rate_hz", "dvl_rate_hz", "adv_range_cm_s", "excess_noise"):
        pos(getattr(se, key), f"sensors.{key}")
    for key in ("nav_rate_hz", "adv_rate_hz", "dvl_rate_hz"):
        if getattr(se, key) > r.control_rate_hz * (1 + 1e-12):
            raise ValueError(f"sensors.{key}: above run.control_rate_hz {r.control_rate_hz}")
    nonneg(se.nav_noise_m, "sensors.nav_noise_m")
    c = s.controller
    if c.name not in CONTROLLERS:
        raise ValueError(f"controller.name: unknown {c.name!r}; known: {', '.join(CONTROLLERS)}")
    for key in ("eta", "phi", "lam", "n_max_rpm"):
        pos(getattr(c.smc, key), f"controller.smc.{key}")
    try:
        firmware_model_params(s)
    except ValueError as exc:
        raise ValueError(f"controller.model: {exc}") from None
    if c.name == "open-loop":
        from hil.excite import design_from_spec

        design_from_spec(c.excite, r.control_rate_hz)  # ValueError naming controller.excite.*
    if c.smc.eta_acts_on not in ("n_abs_n", "sigma_dot"):
        raise ValueError(f"controller.smc.eta_acts_on: unknown {c.smc.eta_acts_on!r}; "
                         "known: n_abs_n, sigma_dot")
    pos(c.lqr.r, "controller.lqr.r")
    if len(c.lqr.q) != 3 or min(c.lqr.q) < 0:
        raise ValueError(f"controller.lqr.q: need 3 weights >= 0, got {c.lqr.q}")
    if c.design_seed < 0:
        raise ValueError(f"controller.design_seed: must be >= 0, got {c.design_seed}")
    if c.ekf.ar_order < 1:
        raise ValueError("controller.ekf.ar_order: must be >= 1")
    if c.lqr.ar_order < 1:
        raise ValueError("controller.lqr.ar_order: must be >= 1")
    for key in ("r_adv", "r_dvl", "r_nav"):
        pos(getattr(c.ekf, key), f"controller.ekf.{key}")
    h = s.heading
    if len(h.schedule_t_s) != len(h.schedule_deg):
        raise ValueError(f"heading.schedule_deg: {len(h.schedule_deg)} headings for "
                         f"{len(h.schedule_t_s)} heading.schedule_t_s times")
    if any(b <= a for a, b in zip(h.schedule_t_s, h.schedule_t_s[1:], strict=False)):
        raise ValueError(f"heading.schedule_t_s: times must increase, got {h.schedule_t_s}")
    if h.schedule_t_s and h.schedule_t_s[0] < 0:
        raise ValueError(f"heading.schedule_t_s: must be >= 0, got {h.schedule_t_s[0]}")
    if h.offset_sign not in (-1, 1):
        raise ValueError(f"heading.offset_sign: -1 or +1, got {h.offset_sign}")
    for key in ("wn_rad_s", "zeta"):
        pos(getattr(h, key), f"heading.{key}")
    nonneg(h.rate_tau_s, "heading.rate_tau_s")
    if h.autopilot.count(":") != 1 or not all(h.autopilot.split(":")):
        raise ValueError(f"heading.autopilot: need 'module:Class', got {h.autopilot!r}")
    return s


def firmware_model_params(s: Scenario):
    """:class:`firmware_sim.model.SurgeModelParams` of ``controller.model`` at the
    scenario's control period (ValueError naming a bad parameter)."""
    m = s.controller.model
    return SurgeModelParams(alpha=m.alpha, beta=m.beta, gamma=m.gamma, tau=m.tau,
                            T=1.0 / s.run.control_rate_hz)


def record_path(sea: SeaSpec) -> Path:
    """The displacement record file of a ``record`` sea: ``buoy`` is the shipped buoy record
    (:data:`hil.data.BUOY_RECORD`), anything else a path (relative to the working directory).

    ValueError naming ``sea.record_file`` and the reason if the file cannot be found.
    """
    from hil.data import BUOY_RECORD, data_file

    if sea.record_file == "buoy":
        try:
            return data_file(BUOY_RECORD)
        except FileNotFoundError as exc:
            raise ValueError(f"sea.record_file: 'buoy': {exc}") from None
    path = Path(sea.record_file)
    if not path.is_file():
        raise ValueError(f"sea.record_file: {sea.record_file!r} is not a file")
    return path


def from_dict(data: dict[str, Any], source: str = "") -> Scenario:
    """A validated :class:`Scenario` from a parsed TOML table."""
    data = dict(data)
    data.pop("source", None)
    s = _build(Scenario, data, "")
    return _validated(replace(s, source=source))


def _apply(s: Any, overrides: dict[str, Any]) -> Any:
    for key, value in overrides.items():
        s = _set(s, key.split("."), value, key)
    return s


def _set(obj: Any, path: list[str], value: Any, key: str) -> Any:
    names = {f.name: f for f in fields(obj)}
    head = path[0]
    if head not in names:
        raise ValueError(f"override {key!r}: unknown field {head!r}; known: {', '.join(names)}")
    f = names[head]
    sub = _nested_type(f)
    if len(path) == 1:
        if sub:
            raise ValueError(f"override {key!r}: {head!r} is a table; name one of its fields")
        return replace(obj, **{head: _coerce(value, f.type, key)})
    if not sub:
        raise ValueError(f"override {key!r}: {head!r} is not a table")
    return replace(obj, **{head: _set(getattr(obj, head), path[1:], value, key)})


# ---------------------------------------------------------------- loading


def builtin_names() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def resolve(name_or_path: str | None) -> Path:
    """The TOML path of a built-in name or a file path; ValueError naming it if neither."""
    name = name_or_path or DEFAULT_SCENARIO
    p = SCENARIO_DIR / f"{name}.toml"
    if p.is_file():
        return p
    q = Path(name)
    if q.suffix == ".toml" or "/" in name:
        if q.is_file():
            return q
        raise ValueError(f"scenario file {name!r} not found")
    raise ValueError(f"unknown scenario {name!r}; built-in: {', '.join(builtin_names())}")


def load(name_or_path: str | None = None, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a built-in scenario by name or a TOML file by path, then apply overrides."""
    path = resolve(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"scenario file {path}: {exc}") from None
    s = from_dict(data, source=str(path))
    return s.with_overrides(overrides) if overrides else s


def parse_set(items: list[str] | None) -> dict[str, Any]:
    """``["sea.hs_m=0.5", "controller.name=\"smc\""]`` -> dict; values parsed as TOML
    literals (bare words are taken as strings)."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE")
        key, text = item.split("=", 1)
        key, text = key.strip(), text.strip()
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        out[key] = value
    return out

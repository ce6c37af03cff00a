"""Teledyne RDI WorkHorse Navigator DVL (WHN-1200) emulator.

Behaviour (serial-protocols.md "Command interface"; phoenix-facts.md section 6):

* Wake-up: the in-band soft break ``===`` (a pty cannot carry a hardware BREAK; a BREAK
  injected with :meth:`DeviceEmulator.send_break` / ``DeviceRunner.send_break`` works the
  same) stops pinging and answers ``[BREAK Wakeup A]``, the banner and the prompt ``>``.
* Command mode: characters echoed; two-letter commands plus value and CR; ``XX?`` queries
  the setting; ``ERR ...`` answers end with the prompt. Commands: CR0/CR1 (user/factory
  defaults; serial settings kept), CK (save user defaults), CS (start pinging), CB (baud,
  parity, stop bits), PD0/PD4/PD5/PD6, BP (bottom pings per ensemble, 0-999), BX (max
  tracking depth dm), EX (coordinate transform xxptb), EA/EB (heading alignment/bias,
  0.01 deg), TE (time per ensemble hh:mm:ss.ff), TP (time between pings mm:ss.ff), TS (set
  clock yymmddhhmmss), CF, and CL/CX/WP/WN/WS/BK/WT accepted and stored (public
  Navigator setups send them). Error texts (``ERR 010:  UNRECOGNIZED COMMAND`` etc.) are this
  project's choice: the public sources only say errors start with ``ERR``.
* Ping schedule: one ensemble every max(TE, BP * max(TP, 0.1 s)) s; default TP00:00.50 and
  BP1 = 2 Hz (Phoenix). The ping rate is capped at 10 Hz.
* Measurement: bottom velocity from the truth's ground velocity (body axes) projected on
  the four Janus beams (30 deg), white noise per beam scaled so a horizontal component has
  the vendor's short-term figure (0.3 cm/s single ping at 1 m/s, applied at every speed;
  averaged over BP pings: / sqrt(BP)), transformed back to the EX frame. Bottom lock only
  for altitude in [0.3 m, min(30 m, BX)]: outside it every velocity is -32768 and every
  range 0, as the unit reports. Per-beam ranges are vertical ranges (slant range x cos 30)
  of each tilted beam to a flat bottom. Heading = truth + EB; attitude and temperature
  noise-free; sound speed from Medwin's formula (T, S, depth).
* Long-term error (+/-0.2 % +/-0.2 cm/s) is not drawn by default: set ``scale_error`` and
  ``offset_error_m_s`` to model a particular unit.

Sign conventions: PD0 velocities are the bottom relative to the instrument; PD4/PD5/PD6 the
instrument over the bottom (negated, all four components). See drivers.rdi.
"""

from __future__ import annotations

import datetime as dt
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers import pd0, pd4, pd6
from drivers.device import CommandError, CommandShell, DeviceEmulator, Reply
from drivers.rdi import (
    BEAM_ANGLE_DEG,
    FRAME_BEAM,
    FRAME_EARTH,
    FRAME_INSTRUMENT,
    FRAME_SHIP,
    alignment,
    beam_unit_vectors,
    body_to_ship,
    janus_matrix,
    ship_to_earth,
)

BAUD_CODES = {0: 300, 1: 1200, 2: 2400, 3: 4800, 4: 9600, 5: 19200, 6: 38400, 7: 57600,
              8: 115200}
PARITY_CODES = {1: "N", 2: "E", 3: "O"}
BANNER = ("[BREAK Wakeup A]\r\nWorkHorse Broadband ADCP Version 50.40\r\n"
          "Teledyne RD Instruments (c) 1996-2010\r\nAll Rights Reserved.\r\n")
ERR_UNKNOWN = "ERR 010:  UNRECOGNIZED COMMAND"
ERR_RANGE = "ERR 006:  VALUE OUT OF RANGE"
ERR_SYNTAX = "ERR 002:  NUMBER EXPECTED"
MIN_PING_S = 0.1  # 10 Hz maximum ping rate
RHO_G = 1025.0 * 9.80665  # Pa per m of sea water


def sound_speed(temperature_c: float, salinity_ppt: float, depth_m: float) -> float:
    """Medwin (1975) sound speed in sea water, m/s."""
    t = temperature_c
    return (1449.2 + 4.6 * t - 0.055 * t * t + 0.00029 * t ** 3
            + (1.34 - 0.01 * t) * (salinity_ppt - 35.0) + 0.016 * depth_m)


@dataclass(frozen=True)
class DvlMeasurement:
    """One ensemble's measurement, before formatting.

    velocity_m_s: (X, Y, Z, error) in ``frame`` (or beams 1-4), BOTTOM relative to the
    instrument (PD0 sign), NaN without bottom lock. instrument_m_s (X, Y, Z, error),
    ship_m_s (starboard, forward, up), earth_m_s (E, N, U): the same velocity in every
    frame (PD0 sign), for PD6's several lines. range_m: vertical range per beam, NaN
    without lock. Angles deg; temperature deg C; depth m; sound speed m/s. rtc: (yy, mm, dd,
    hh, mm, ss, 1/100). dmg_m: distance made good over the bottom (E, N, U, error) m
    since pinging started; since_good_s: s since the last good velocity.
    """

    t: float
    ensemble: int
    locked: bool
    frame: int
    velocity_m_s: tuple[float, float, float, float]
    instrument_m_s: tuple[float, float, float, float]
    ship_m_s: tuple[float, float, float]
    earth_m_s: tuple[float, float, float]
    range_m: tuple[float, float, float, float]
    heading_deg: float
    pitch_deg: float
    roll_deg: float
    temperature_c: float
    salinity_ppt: float
    depth_m: float
    sound_speed_m_s: float
    rtc: tuple[int, int, int, int, int, int, int]
    dmg_m: tuple[float, float, float, float]
    since_good_s: float


def _tp(text: str) -> float:
    m = re.fullmatch(r"(\d{1,2}):(\d{1,2})[.:](\d{1,2})", text)
    if not m:
        raise CommandError(ERR_SYNTAX)
    mi, s, h = (int(x) for x in m.groups())
    if s > 59 or mi > 59:
        raise CommandError(ERR_RANGE)
    return mi * 60 + s + h / 100


def _te(text: str) -> float:
    m = re.fullmatch(r"(\d{1,2}):(\d{1,2}):(\d{1,2})[.:](\d{1,2})", text)
    if not m:
        raise CommandError(ERR_SYNTAX)
    hh, mi, s, h = (int(x) for x in m.groups())
    if hh > 23 or mi > 59 or s > 59:
        raise CommandError(ERR_RANGE)
    return hh * 3600 + mi * 60 + s + h / 100


def _fmt_tp(v: float) -> str:
    c = round(v * 100)
    return f"{c // 6000:02d}:{(c // 100) % 60:02d}.{c % 100:02d}"


def _fmt_te(v: float) -> str:
    c = round(v * 100)
    return f"{c // 360000:02d}:{(c // 6000) % 60:02d}:{(c // 100) % 60:02d}.{c % 100:02d}"


def _int_in(lo: int, hi: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        if not re.fullmatch(r"[+-]?\d+", text):
            raise CommandError(ERR_SYNTAX)
        v = int(text)
        if not lo <= v <= hi:
            raise CommandError(ERR_RANGE)
        return v
    return parse


def _bits(n: int) -> Callable[[str], str]:
    def parse(text: str) -> str:
        if not re.fullmatch(rf"[01]{{{n}}}", text):
            raise CommandError(ERR_SYNTAX)
        return text
    return parse


def _cdeg(text: str) -> float:
    return _int_in(-17999, 18000)(text) / 100.0


def _pd(text: str) -> str:
    if text not in ("0", "4", "5", "6"):
        raise CommandError(ERR_RANGE)
    return f"PD{text}"


def _raw(text: str) -> str:
    return text


class WorkhorseNavigator(DeviceEmulator):
    """The DVL. Settings (config keys): output_format PD0|PD4|PD5|PD6, tp_s, te_s,
    bottom_pings, max_depth_dm (BX), ex (5 binary digits, EX), ea_deg, eb_deg,
    noise_std_m_s (single-ping horizontal std), scale_error, offset_error_m_s,
    min_altitude_m, max_altitude_m, rtc_start (ISO time of t = 0), serial_number, cf, and
    the stored-only cl cx wp wn ws bk wt; plus baud/framing/start_mode (DeviceEmulator)."""

    name = "dvl"
    wake_sequences = (b"===",)
    FORMATS = {"pd0": {"output_format": "PD0"}, "pd4": {"output_format": "PD4"},
               "pd5": {"output_format": "PD5"}, "pd6": {"output_format": "PD6"}}
    DEFAULTS: Mapping[str, Any] = {
        **DeviceEmulator.DEFAULTS,
        "output_format": "PD0", "tp_s": 0.5, "te_s": 0.0, "bottom_pings": 1,
        "max_depth_dm": 1000, "ex": "01011", "ea_deg": 0.0, "eb_deg": 0.0,
        "noise_std_m_s": 0.003, "scale_error": 0.0, "offset_error_m_s": 0.0,
        "min_altitude_m": 0.3, "max_altitude_m": 30.0, "rtc_start": "1999-06-15T12:00:00",
        "serial_number": 1229, "cf": "11110", "cl": "0", "cx": "0", "wp": "00000",
        "wn": "030", "ws": "0005", "bk": "0", "wt": "0000",
    }
    _STORED = ("cl", "cx", "wp", "wn", "ws", "bk", "wt")

    def __init__(self, config: Mapping[str, Any] | None, rng: np.random.Generator) -> None:
        super().__init__(config, rng)
        s = self.settings
        if s["output_format"] not in ("PD0", "PD4", "PD5", "PD6"):
            raise ValueError(f"dvl: output_format must be PD0/PD4/PD5/PD6, "
                             f"got {s['output_format']!r}")
        if not re.fullmatch(r"[01]{5}", str(s["ex"])):
            raise ValueError(f"dvl: ex must be 5 binary digits like '01011', got {s['ex']!r}")
        for key in ("tp_s", "te_s", "noise_std_m_s", "min_altitude_m", "max_altitude_m"):
            if not (math.isfinite(float(s[key])) and float(s[key]) >= 0):
                raise ValueError(f"dvl: {key} must be a finite number >= 0, got {s[key]!r}")
        self._rtc0 = dt.datetime.fromisoformat(str(s["rtc_start"]))
        self._factory = dict(s)
        self._user = dict(s)
        self._dmg = np.zeros(4)
        self._last_good_t: float | None = None
        self._last_t: float | None = None
        self._janus = janus_matrix(BEAM_ANGLE_DEG)
        self._beams = beam_unit_vectors(BEAM_ANGLE_DEG)
        table: dict[str, Callable[[str], str | Reply | None]] = {
            "CR": self._cmd_cr, "CK": self._cmd_ck, "CS": self._cmd_cs, "CB": self._cmd_cb,
            "PD": self._setting("PD", "output_format", _pd, lambda v: v[2:],
                                "Data Stream Select (0-18)"),
            "BP": self._setting("BP", "bottom_pings", _int_in(0, 999), lambda v: f"{v:03d}",
                                "Pings per Ensemble (0-999)"),
            "BX": self._setting("BX", "max_depth_dm", _int_in(10, 65535), lambda v: f"{v:05d}",
                                "Max Tracking Depth (dm) [10-65535]"),
            "EX": self._setting("EX", "ex", _bits(5), str, "Coord Transform (Xform:Type; "
                                "Tilts; 3Bm; Map)"),
            "EA": self._setting("EA", "ea_deg", _cdeg, lambda v: f"{round(v * 100):+06d}",
                                "Heading Alignment (1/100 deg)"),
            "EB": self._setting("EB", "eb_deg", _cdeg, lambda v: f"{round(v * 100):+06d}",
                                "Heading Bias (1/100 deg)"),
            "TE": self._setting("TE", "te_s", _te, _fmt_te,
                                "Time per Ensemble (hrs:min:sec.sec/100)"),
            "TP": self._setting("TP", "tp_s", _tp, _fmt_tp, "Time per Ping (min:sec.sec/100)"),
            "CF": self._setting("CF", "cf", _bits(5), str, "Flow Ctrl (EnsCyc;PngCyc;Binry;"
                                "Ser;Rec)"),
            "TS": self._cmd_ts,
        }
        for key in self._STORED:
            table[key.upper()] = self._setting(key.upper(), key, _raw, str, "(stored)")
        self.shell = CommandShell(
            table, prompt=b">", echo=True, eol=b"\r\n", terminators=b"\r\n",
            error=lambda msg: msg if msg.startswith("ERR") else f"{ERR_UNKNOWN}")

    # -- command handlers -------------------------------------------------------------------
    def _setting(self, name: str, key: str, parse: Callable[[str], Any],
                 fmt: Callable[[Any], str], desc: str) -> Callable[[str], str | None]:
        def handler(arg: str) -> str | None:
            if arg == "?":
                return f"{name} {fmt(self.settings[key])} {'-' * 9} {desc}"
            self.settings[key] = parse(arg)
            return None
        return handler

    def _cmd_cr(self, arg: str) -> str:
        if arg not in ("0", "1"):
            raise CommandError(ERR_RANGE)
        keep = {k: self.settings[k] for k in ("baud", "framing")}
        self.settings.update(self._user if arg == "0" else self._factory)
        self.settings.update(keep)
        return "[Parameters set to " + ("USER" if arg == "0" else "FACTORY") + " defaults]"

    def _cmd_ck(self, arg: str) -> str:
        if arg:
            raise CommandError(ERR_SYNTAX)
        self._user = dict(self.settings)
        return "[Parameters saved as USER defaults]"

    def _cmd_cs(self, arg: str) -> Reply:
        if arg:
            raise CommandError(ERR_SYNTAX)
        self._dmg[:] = 0.0
        self._last_t = None
        self.start()
        return Reply("", prompt=False)

    def _cmd_cb(self, arg: str) -> str | None:
        if arg == "?":
            code = {v: k for k, v in BAUD_CODES.items()}.get(self.baud, 4)
            par = {v: k for k, v in PARITY_CODES.items()}[self.settings["framing"][1]]
            return f"CB {code}{par}{self.settings['framing'][2]} {'-' * 9} Serial Port Control" \
                   " (Baud [4=9600]; Par; Stop)"
        m = re.fullmatch(r"(\d)(\d)(\d)", arg)
        if not m:
            raise CommandError(ERR_SYNTAX)
        b, p, st = (int(x) for x in m.groups())
        if b not in BAUD_CODES or p not in PARITY_CODES or st not in (1, 2):
            raise CommandError(ERR_RANGE)
        self.settings["baud"] = BAUD_CODES[b]
        self.settings["framing"] = f"8{PARITY_CODES[p]}{st}"
        return None

    def _cmd_ts(self, arg: str) -> str | None:
        now = self._rtc(self.t_last)
        if arg == "?":
            return f"TS {now:%y/%m/%d,%H:%M:%S} --- Time Set (yr/mon/day,hour:min:sec)"
        m = re.fullmatch(r"(\d{2})/?(\d{2})/?(\d{2}),?(\d{2}):?(\d{2}):?(\d{2})", arg)
        if not m:
            raise CommandError(ERR_SYNTAX)
        y, mo, d, h, mi, s = (int(x) for x in m.groups())
        try:
            new = dt.datetime(2000 + y if y < 80 else 1900 + y, mo, d, h, mi, s)
        except ValueError:
            raise CommandError(ERR_RANGE) from None
        self._rtc0 = new - dt.timedelta(seconds=self.t_last)
        return None

    def banner(self) -> bytes:
        return BANNER.encode("ascii") + b">"

    # -- schedule and measurement ----------------------------------------------------------
    def ping_period_s(self) -> float:
        s = self.settings
        pings = max(int(s["bottom_pings"]), 1)
        return max(float(s["te_s"]), pings * max(float(s["tp_s"]), MIN_PING_S))

    def _rtc(self, t: float) -> dt.datetime:
        return self._rtc0 + dt.timedelta(seconds=t)

    def measure(self, t: float) -> DvlMeasurement:
        """One ensemble from the current truth at time t (draws noise from self.rng)."""
        truth = self.truth
        assert truth is not None
        s = self.settings
        ex = int(s["ex"], 2)
        frame, tilts = (ex >> 3) & 0b11, bool(ex & 0b100)
        pings = int(s["bottom_pings"])
        max_alt = min(float(s["max_altitude_m"]), int(s["max_depth_dm"]) / 10.0)
        locked = pings > 0 and float(s["min_altitude_m"]) <= truth.altitude_m <= max_alt
        heading = (truth.heading_deg + float(s["eb_deg"])) % 360.0
        to_ship = alignment(float(s["ea_deg"]))
        rot = ship_to_earth(heading, truth.pitch_deg, truth.roll_deg)
        nan4 = (math.nan,) * 4
        if locked:
            u_inst = to_ship.T @ body_to_ship(truth.ground_velocity_body)
            u_inst = u_inst * (1.0 + float(s["scale_error"])) + float(s["offset_error_m_s"])
            bottom_rel = -u_inst
            beams = -(self._beams @ bottom_rel)
            sigma = float(s["noise_std_m_s"]) / math.sqrt(2.0) / math.sqrt(pings)
            if sigma > 0:
                beams = beams + self.rng.normal(0.0, sigma, 4)
            xyz_e = self._janus @ beams
            v_ship = to_ship @ xyz_e[:3]
            v_earth = (rot if tilts else ship_to_earth(heading, 0.0, 0.0)) @ v_ship
            vel = {FRAME_BEAM: beams, FRAME_INSTRUMENT: xyz_e,
                   FRAME_SHIP: np.array([*v_ship, xyz_e[3]]),
                   FRAME_EARTH: np.array([*v_earth, xyz_e[3]])}[frame]
            frames = (tuple(float(x) for x in xyz_e), tuple(float(x) for x in v_ship),
                      tuple(float(x) for x in v_earth))
            # vertical range per beam: slant range to a flat bottom x cos(beam angle)
            e_earth = (rot @ (to_ship @ self._beams.T)).T
            down = -e_earth[:, 2]
            cosb = math.cos(math.radians(BEAM_ANGLE_DEG))
            ranges = tuple(float(truth.altitude_m / d * cosb) if d > 0.05 else math.nan
                           for d in down)
            velocity = tuple(float(x) for x in vel)
        else:
            velocity, ranges = nan4, nan4
            frames = (nan4, nan4[:3], nan4[:3])
        # distance made good: instrument over the bottom, earth frame
        if self._last_t is not None and locked:
            self._dmg[:3] -= np.array(frames[2]) * (t - self._last_t)
        self._last_t = t
        if locked:
            self._last_good_t = t
        since = 0.0 if self._last_good_t is None else t - self._last_good_t
        when = self._rtc(t)
        rtc = (when.year % 100, when.month, when.day, when.hour, when.minute, when.second,
               when.microsecond // 10000)
        return DvlMeasurement(
            t=t, ensemble=self.frames + 1, locked=locked, frame=frame, velocity_m_s=velocity,
            instrument_m_s=frames[0], ship_m_s=frames[1], earth_m_s=frames[2], range_m=ranges,
            heading_deg=heading, pitch_deg=truth.pitch_deg,
            roll_deg=truth.roll_deg, temperature_c=truth.temperature_c,
            salinity_ppt=truth.salinity_ppt, depth_m=truth.depth_m,
            sound_speed_m_s=sound_speed(truth.temperature_c, truth.salinity_ppt, truth.depth_m),
            rtc=rtc, dmg_m=tuple(float(x) for x in self._dmg), since_good_s=since)

    def _ping(self, t: float) -> bytes:
        m = self.measure(t)
        fmt = self.settings["output_format"]
        keep = self.keep_emitted  # what a frame encodes is read back only to be kept
        enc: dict[str, float] = {}
        if fmt == "PD0":
            frame = pd0.encode(to_pd0(m, self.settings))
            if keep:
                enc = encoded_pd0(pd0.decode(frame))
        elif fmt in ("PD4", "PD5"):
            frame = pd4.encode(to_pd4(m, pd5=fmt == "PD5"))
            if keep:
                enc = encoded_pd4(pd4.decode(frame))
        else:
            frame = b"".join(pd6.format_line(x) for x in to_pd6(m))
            if keep:
                enc = encoded_pd6([pd6.parse_line(x) for x in frame.split(b"\r\n") if x])
        enc["locked"] = float(m.locked)
        self._record(t, len(frame), enc)
        return frame


# -- measurement -> records -----------------------------------------------------------------

def to_pd0(m: DvlMeasurement, settings: Mapping[str, Any]) -> pd0.Pd0Ensemble:
    """PD0 ensemble (fixed, variable leader, Navigator bottom track) for a measurement."""
    tp = round(float(settings["tp_s"]) * 100)
    fixed = pd0.FixedLeader(
        n_cells=0, pings_per_ensemble=0, time_per_ping=(tp // 6000, (tp // 100) % 60, tp % 100),
        coord_transform=int(settings["ex"], 2), heading_alignment_deg=float(settings["ea_deg"]),
        heading_bias_deg=float(settings["eb_deg"]), serial_number=int(settings["serial_number"]))
    y2k = (20 if m.rtc[0] < 80 else 19, *m.rtc)
    # transducer depth and pressure are unsigned on the wire: a transducer out of the water
    # (waves) reads 0, as the pressure sensor would
    variable = pd0.VariableLeader(
        ensemble_number=m.ensemble & 0xFFFFFF, rtc=m.rtc, heading_deg=round(m.heading_deg, 2)
        % 360.0, pitch_deg=m.pitch_deg, roll_deg=m.roll_deg, temperature_c=m.temperature_c,
        transducer_depth_m=max(m.depth_m, 0.0), salinity_ppt=m.salinity_ppt,
        sound_speed_m_s=m.sound_speed_m_s, pressure_pa=max(m.depth_m, 0.0) * RHO_G,
        y2k_rtc=y2k)
    good = m.locked
    bottom = pd0.BottomTrack(
        velocity_m_s=m.velocity_m_s, range_m=m.range_m,
        correlation=(220,) * 4 if good else (0,) * 4,
        amplitude=(120,) * 4 if good else (0,) * 4,
        percent_good=(100,) * 4 if good else (0,) * 4,
        pings_per_ensemble=int(settings["bottom_pings"]),
        max_depth_m=int(settings["max_depth_dm"]) / 10.0,
        rssi=(150,) * 4 if good else (30,) * 4)
    return pd0.Pd0Ensemble(fixed, variable, bottom)


def _sysconfig_pd4(frame: int, tilts: bool) -> int:
    return (frame << 6) | (0x20 if tilts else 0) | 0b100  # 1200 kHz


def to_pd4(m: DvlMeasurement, pd5: bool = False) -> pd4.Pd4Record:
    """PD4 (or PD5) record: instrument over the bottom, i.e. PD0 velocities negated."""
    vel = tuple(-v for v in m.velocity_m_s)
    status = 0 if m.locked else 0x0F  # one bit per beam: no bottom detected
    return pd4.Pd4Record(
        system_config=_sysconfig_pd4(m.frame, True), velocity_m_s=vel, range_m=m.range_m,
        bottom_status=status, ref_status=0x0F, first_ping_time=m.rtc[3:7], bit=0,
        sound_speed_m_s=m.sound_speed_m_s, temperature_c=m.temperature_c, pd5=pd5,
        salinity_ppt=m.salinity_ppt, depth_m=max(m.depth_m, 0.0), pitch_deg=m.pitch_deg,
        roll_deg=m.roll_deg, heading_deg=round(m.heading_deg, 2) % 360.0,
        bottom_dmg_m=m.dmg_m)


def to_pd6(m: DvlMeasurement) -> list[pd6.Pd6Line]:
    """The PD6 line group (SA TS WI BI WS BS WE BE WD BD) for a measurement.

    Bottom-track lines in the instrument, ship and earth frames (whatever EX says; the
    earth frame uses tilts as EX's tilt bit says); water-track lines are marked bad
    (water tracking off)."""
    vi, vs, ve = frame_velocities(m)
    bad4 = (math.nan,) * 4
    ok = m.locked
    rng = [r for r in m.range_m if not math.isnan(r)]
    alt = sum(rng) / len(rng) if rng else 0.0
    stamp = "{:02d}{:02d}{:02d}{:02d}{:02d}{:02d}{:02d}".format(*m.rtc)
    return [
        pd6.Pd6Line("SA", (m.pitch_deg, m.roll_deg, round(m.heading_deg, 2) % 360.0)),
        pd6.Pd6Line("TS", (m.salinity_ppt, m.temperature_c, max(m.depth_m, 0.0),
                           m.sound_speed_m_s, 0.0), time=stamp),
        pd6.Pd6Line("WI", bad4, good=False),
        pd6.Pd6Line("BI", vi, good=ok),
        pd6.Pd6Line("WS", bad4[:3], good=False),
        pd6.Pd6Line("BS", vs, good=ok),
        pd6.Pd6Line("WE", bad4[:3], good=False),
        pd6.Pd6Line("BE", ve, good=ok),
        pd6.Pd6Line("WD", (0.0, 0.0, 0.0, 0.0, 0.0)),
        pd6.Pd6Line("BD", (*m.dmg_m[:3], alt, m.since_good_s)),
    ]


def frame_velocities(m: DvlMeasurement) -> tuple[tuple[float, ...], tuple[float, ...],
                                                  tuple[float, ...]]:
    """Instrument (X, Y, Z, err), ship (T, L, N) and earth (E, N, U) velocities of the
    INSTRUMENT over the bottom (PD4/PD6 sign): the measurement's frames negated."""
    return (tuple(-v for v in m.instrument_m_s), tuple(-v for v in m.ship_m_s),
            tuple(-v for v in m.earth_m_s))


# -- what a frame encodes (for truth.csv) ---------------------------------------------------

def encoded_pd0(e: pd0.Pd0Ensemble) -> dict[str, float]:
    """Physical values carried by a decoded PD0 ensemble (PD0 sign, EX frame)."""
    out = {f"vel_{i + 1}": v for i, v in enumerate(e.bottom.velocity_m_s)} if e.bottom else {}
    if e.bottom:
        out.update({f"range_{i + 1}": r for i, r in enumerate(e.bottom.range_m)})
    v = e.variable
    out.update(heading_deg=v.heading_deg, pitch_deg=v.pitch_deg, roll_deg=v.roll_deg,
               temperature_c=v.temperature_c, depth_m=v.transducer_depth_m,
               sound_speed_m_s=v.sound_speed_m_s, ensemble=float(v.ensemble_number))
    return out


def encoded_pd4(r: pd4.Pd4Record) -> dict[str, float]:
    """Physical values carried by a decoded PD4/PD5 record (instrument over bottom)."""
    out = {f"vel_{i + 1}": v for i, v in enumerate(r.velocity_m_s)}
    out.update({f"range_{i + 1}": x for i, x in enumerate(r.range_m)})
    out.update(temperature_c=r.temperature_c, sound_speed_m_s=r.sound_speed_m_s)
    if r.pd5:
        out.update(heading_deg=r.heading_deg, pitch_deg=r.pitch_deg, roll_deg=r.roll_deg,
                   depth_m=r.depth_m)
    return out


def encoded_pd6(lines: list[pd6.Pd6Line]) -> dict[str, float]:
    """Physical values carried by one PD6 line group (instrument over bottom, BI line)."""
    by = {x.kind: x for x in lines}
    out = {f"vel_{i + 1}": v for i, v in enumerate(by["BI"].values)}
    sa, ts, bd = by["SA"].values, by["TS"].values, by["BD"].values
    out.update(pitch_deg=sa[0], roll_deg=sa[1], heading_deg=sa[2], temperature_c=ts[1],
               depth_m=ts[2], sound_speed_m_s=ts[3], range_mean=bd[3])
    return out

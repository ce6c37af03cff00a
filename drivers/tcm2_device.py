"""PrecisionNav TCM2 compass emulator: field model, tilt-compensated heading, error flags.

Wire format: :mod:`drivers.tcm2`.  Line 9600 baud 8N1.  The TCM2 listens while it streams:
there is no separate command mode.  Commands end with CR (LF ignored), are not echoed and
are case-sensitive (lower case, as in the manual).  A setting answers ``:`` on success,
``:E<code>`` on error (project codes: ``E001`` unknown command, ``E002`` bad argument,
``E003`` no measurement yet).  With every field disabled no word is sent.

========== ===================================================================================
``h``      halt continuous output (answers ``:``)
``go``     continuous output at the ``sp=`` rate (answers ``:``, words follow)
``s?``     one output word now (standard or NMEA, per ``sdo=``)
``c?``     one compass-only word ``$C<heading>*hh`` (with ``E`` if the error field is on)
``sp=R``   output rate, Hz, 0.1 .. 30 (project choice: the manual's sampling setting is
           not public); ``sp?`` answers ``sp=<R>``
``sdo=t``  standard ``$C..`` words; ``sdo=n`` NMEA ``$HCHDM``; ``sdo?`` answers the mode
``ec=e|d`` enable/disable heading; ``ei=`` pitch/roll; ``em=`` magnetometer; ``et=``
           temperature; ``ee=`` error field (project names; all enabled by default)
========== ===================================================================================

Field model (documented choice).  The Earth's field in a local NED frame whose north is true
north is ``B_n = F (cos I cos D, cos I sin D, sin I)`` with total intensity ``F`` (uT),
inclination ``I`` and declination ``D`` (east positive).  Defaults are round values near
Monterey Bay in 1999 (F = 49.5 uT, I = 61.5 deg) with ``D = 0``, so the reported magnetic
heading equals the truth's true heading (set ``declination_deg`` ~ 14.5 for the real offset:
the compass then reports true heading - D, as a magnetic compass does).  The instrument
axes are the body axes forward/starboard/down; the body field is
``B_b = R_nb^T B_n + hard_iron_ut + noise``, ``R_nb = Rz(heading) Ry(pitch) Rx(roll)``.

The emulator then computes what the instrument computes: pitch and roll from its
inclinometer (truth + noise, limited to +/- ``tilt_range_deg``), the field levelled by them,
magnetic ``heading = atan2(-B_y_level, B_x_level)``.  Hard iron, noise and saturated tilt thus give
heading errors of the right form.

Error flags (:mod:`drivers.tcm2` bits): 0x001 distortion when ``| |B| - F | > distortion_frac
* F`` or the dip differs from ``I`` by more than ``distortion_dip_deg``; 0x002 when
``|pitch|`` or ``|roll|`` exceeds ``tilt_range_deg`` (TCM2-50: 50 deg); 0x004 when a field
component exceeds ``mag_range_ut`` (80 uT; the component is reported saturated).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from drivers import tcm2
from drivers.device import CommandError, CommandShell, DeviceEmulator
from drivers.settings import require_numbers

_FIELD_FLAGS = {"ec": "heading", "ei": "tilt", "em": "mag", "et": "temp", "ee": "err"}


def rotation_nb(heading_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """Body-to-NED rotation matrix Rz(psi) Ry(theta) Rx(phi) (ZYX Euler angles, deg)."""
    psi, th, ph = (math.radians(a) for a in (heading_deg, pitch_deg, roll_deg))
    cps, sps, cth, sth, cph, sph = (math.cos(psi), math.sin(psi), math.cos(th), math.sin(th),
                                    math.cos(ph), math.sin(ph))
    return np.array([
        [cps * cth, cps * sth * sph - sps * cph, cps * sth * cph + sps * sph],
        [sps * cth, sps * sth * sph + cps * cph, sps * sth * cph - cps * sph],
        [-sth, cth * sph, cth * cph],
    ])


def earth_field_ned(total_ut: float, inclination_deg: float, declination_deg: float
                    ) -> np.ndarray:
    """Earth's field (uT) in NED axes with true north (see module docstring)."""
    i, d = math.radians(inclination_deg), math.radians(declination_deg)
    return total_ut * np.array([math.cos(i) * math.cos(d), math.cos(i) * math.sin(d),
                                math.sin(i)])


def body_field(heading_deg: float, pitch_deg: float, roll_deg: float, field_ned: np.ndarray
               ) -> np.ndarray:
    """Field in body axes (forward, starboard, down), uT, for a true attitude."""
    return rotation_nb(heading_deg, pitch_deg, roll_deg).T @ field_ned


def tilt_compensated_heading(b_body: np.ndarray, pitch_deg: float, roll_deg: float
                             ) -> tuple[float, float]:
    """(magnetic heading deg [0, 360), dip deg) from a body-axis field and the tilt."""
    th, ph = math.radians(pitch_deg), math.radians(roll_deg)
    level = np.array([[math.cos(th), math.sin(th) * math.sin(ph), math.sin(th) * math.cos(ph)],
                      [0.0, math.cos(ph), -math.sin(ph)],
                      [-math.sin(th), math.cos(th) * math.sin(ph), math.cos(th) * math.cos(ph)]]
                     ) @ b_body
    heading = math.degrees(math.atan2(-level[1], level[0]))
    dip = math.degrees(math.atan2(level[2], math.hypot(level[0], level[1])))
    return heading % 360.0, dip


class Tcm2Emulator(DeviceEmulator):
    """PrecisionNav TCM2 on a serial line (sans-IO; see module docstring)."""

    name = "tcm2"
    FORMATS: Mapping[str, Mapping[str, Any]] = {"tcm": {"output": "t"}, "nmea": {"output": "n"}}
    DEFAULTS: Mapping[str, Any] = {
        **DeviceEmulator.DEFAULTS,
        "rate_hz": 8.0,
        "output": "t",
        "field_total_ut": 49.5,
        "inclination_deg": 61.5,
        "declination_deg": 0.0,
        "hard_iron_ut": (0.0, 0.0, 0.0),
        "mag_noise_ut": 0.05,
        "tilt_noise_deg": 0.05,
        "tilt_range_deg": 50.0,
        "mag_range_ut": 80.0,
        "distortion_frac": 0.05,
        "distortion_dip_deg": 5.0,
    }

    def __init__(self, config: Mapping[str, Any] | None, rng: np.random.Generator) -> None:
        super().__init__(config, rng)
        s = self.settings
        self._rate(str(s["rate_hz"]))
        if s["output"] not in ("t", "n"):
            raise ValueError(f"tcm2: output {s['output']!r} must be 't' or 'n'")
        hard = np.asarray(s["hard_iron_ut"], dtype=float)
        if hard.shape != (3,) or not np.all(np.isfinite(hard)):
            raise ValueError(f"tcm2: hard_iron_ut {s['hard_iron_ut']!r} must be 3 finite uT")
        self.hard_iron = hard
        self._field_key: tuple[float, float, float] | None = None
        self._field = np.zeros(3)
        require_numbers("tcm2", s, positive=("field_total_ut", "tilt_range_deg", "mag_range_ut",
                                             "distortion_frac", "distortion_dip_deg"),
                        nonnegative=("mag_noise_ut", "tilt_noise_deg"))
        self.enabled = {k: True for k in _FIELD_FLAGS.values()}
        commands: dict[str, Any] = {
            "h": self._cmd_halt, "go": self._cmd_go, "s?": self._cmd_one,
            "c?": self._cmd_compass, "sp=": self._cmd_rate, "sp?": self._cmd_rate_query,
            "sdo=": self._cmd_output, "sdo?": lambda a: f"sdo={self.settings['output']}",
        }
        for prefix, key in _FIELD_FLAGS.items():
            commands[prefix + "="] = self._enable_handler(key)
        self.shell = CommandShell(commands, prompt=b"", echo=False, case_sensitive=True,
                                  error=lambda msg: f":E{msg}" if msg.isdigit() else ":E001")

    # -- commands (always listening) --------------------------------------------------------
    def on_data_while_pinging(self, data: bytes, t: float) -> bytes:
        assert self.shell is not None
        return self.shell.feed(data)

    def _cmd_halt(self, arg: str) -> str:
        self.stop()
        return ":"

    def _cmd_go(self, arg: str) -> str:
        self.start()  # at the time of the command (t_last)
        return ":"

    def _cmd_one(self, arg: str) -> str:
        return self._word_text(compass_only=False)

    def _cmd_compass(self, arg: str) -> str:
        return self._word_text(compass_only=True)

    @staticmethod
    def _rate(arg: str) -> float:
        try:
            rate = float(arg)
        except ValueError:
            raise ValueError(f"tcm2: rate {arg!r} is not a number") from None
        if not 0.1 <= rate <= 30.0:
            raise ValueError(f"tcm2: rate {arg!r} must be in [0.1, 30] Hz")
        return rate

    def _cmd_rate(self, arg: str) -> str:
        try:
            self.settings["rate_hz"] = self._rate(arg)
        except ValueError:
            raise CommandError("002") from None
        return ":"

    def _cmd_rate_query(self, arg: str) -> str:
        return f"sp={self.settings['rate_hz']:g}"

    def _cmd_output(self, arg: str) -> str:
        if arg not in ("t", "n"):
            raise CommandError("002")
        self.settings["output"] = arg
        return ":"

    def _enable_handler(self, key: str) -> Any:
        def handler(arg: str) -> str:
            if arg not in ("e", "d"):
                raise CommandError("002")
            self.enabled[key] = arg == "e"
            return ":"
        return handler

    # -- measurement ------------------------------------------------------------------------
    def ping_period_s(self) -> float:
        return 1.0 / float(self.settings["rate_hz"])

    def measure(self) -> tcm2.Tcm2Word:
        """A full word (every field) from the current truth, with noise, limits and flags."""
        truth = self.truth
        if truth is None:
            raise CommandError("003")
        s, rng = self.settings, self.rng
        f_total = float(s["field_total_ut"])
        incl = float(s["inclination_deg"])
        f_ned = self._field_ned(f_total, incl, float(s["declination_deg"]))
        b = body_field(truth.heading_deg, truth.pitch_deg, truth.roll_deg, f_ned)
        b = b + self.hard_iron + rng.normal(0.0, float(s["mag_noise_ut"]), 3)
        err = 0
        lim_b = float(s["mag_range_ut"])
        bx, by, bz = b.tolist()  # the limit checks on floats: numpy reductions of 3
        if abs(bx) > lim_b or abs(by) > lim_b or abs(bz) > lim_b:  # values cost more
            err |= tcm2.ERR_MAGNETOMETER
            b = np.clip(b, -lim_b, lim_b)
            bx, by, bz = b.tolist()
        n_pitch, n_roll = rng.normal(0.0, float(s["tilt_noise_deg"]), 2).tolist()
        pitch, roll = truth.pitch_deg + n_pitch, truth.roll_deg + n_roll
        lim_t = float(s["tilt_range_deg"])
        if abs(pitch) > lim_t or abs(roll) > lim_t:
            err |= tcm2.ERR_INCLINOMETER
            pitch, roll = min(max(pitch, -lim_t), lim_t), min(max(roll, -lim_t), lim_t)
        heading, dip = tilt_compensated_heading(b, pitch, roll)
        norm = math.sqrt(float(b.dot(b)))  # numpy.linalg.norm's own formula for a vector
        if (abs(norm - f_total) > float(s["distortion_frac"]) * f_total
                or abs(dip - incl) > float(s["distortion_dip_deg"])):
            err |= tcm2.ERR_DISTORTION
        return tcm2.Tcm2Word(
            heading_deg=round(heading, 1) % 360.0, pitch_deg=round(pitch, 1),
            roll_deg=round(roll, 1), bx_ut=round(bx, 2), by_ut=round(by, 2),
            bz_ut=round(bz, 2), temperature_c=round(truth.temperature_c, 1), error=err)

    def _field_ned(self, total_ut: float, inclination_deg: float, declination_deg: float
                   ) -> np.ndarray:
        """:func:`earth_field_ned`, computed again only when a setting changed."""
        key = (total_ut, inclination_deg, declination_deg)
        if self._field_key != key:
            self._field_key, self._field = key, earth_field_ned(*key)
        return self._field

    def _shape(self, word: tcm2.Tcm2Word, compass_only: bool) -> tcm2.Tcm2Word:
        """Drop the disabled fields (and all but heading/error for ``c?``)."""
        en = self.enabled
        if self.settings["output"] == "n" and not compass_only:
            return tcm2.Tcm2Word(heading_deg=word.heading_deg, nmea=True)
        keep_tilt = en["tilt"] and not compass_only
        keep_mag = en["mag"] and not compass_only
        return tcm2.Tcm2Word(
            heading_deg=word.heading_deg if en["heading"] or compass_only else None,
            pitch_deg=word.pitch_deg if keep_tilt else None,
            roll_deg=word.roll_deg if keep_tilt else None,
            bx_ut=word.bx_ut if keep_mag else None, by_ut=word.by_ut if keep_mag else None,
            bz_ut=word.bz_ut if keep_mag else None,
            temperature_c=word.temperature_c if en["temp"] and not compass_only else None,
            error=word.error if en["err"] else None)

    def _encode(self, word: tcm2.Tcm2Word, compass_only: bool) -> bytes:
        shaped = self._shape(word, compass_only)
        if not shaped.nmea and all(getattr(shaped, f) is None for f in tcm2.FIELD_NAMES):
            return b""
        return tcm2.encode(shaped)

    def _word_text(self, compass_only: bool) -> str:
        return self._encode(self.measure(), compass_only).decode("ascii").rstrip()

    def _ping(self, t: float) -> bytes:
        word = self.measure()
        frame = self._encode(word, compass_only=False)
        if not frame:
            return b""
        self._record(t, len(frame), {
            "heading_deg": word.heading_deg, "pitch_deg": word.pitch_deg,
            "roll_deg": word.roll_deg, "bx_ut": word.bx_ut, "by_ut": word.by_ut,
            "bz_ut": word.bz_ut, "temperature_c": word.temperature_c,
            "error": float(word.error or 0)})
        return frame

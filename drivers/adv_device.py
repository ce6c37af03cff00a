"""SonTek ADVOcean emulator: command mode, sampling schedule, noise and range limits.

Wire format: :mod:`drivers.adv`.  Line: 9600 baud 8N2 (serial-protocols.md: 8 data bits,
no parity, 2 stop bits; 9600 on older firmware).

Command mode (serial-protocols.md; exact answer texts are the project's, no ADVOcean manual
was found): a BREAK (>= 300 ms) or ``+++`` stops sampling and prints a banner ending with
the prompt ``>``.  Characters are echoed; a command ends with CR; names are case-insensitive.
A valid command answers ``OK`` then the prompt; an invalid one ``ERROR: <text>`` then the
prompt.  A setting command without argument shows its value (``<value>`` line, ``OK``).

=================== ==========================================================================
``Start`` / ``Run`` start real-time output in the current format (answers ``OK``, no prompt);
                    ``ERROR`` if the rate's longest frames exceed the line's capacity
``Go``              same as ``Start`` (resumes sampling)
``Deploy``          autonomous recording: ``ERROR: no recorder`` (none is emulated)
``OutFormat F``     ``BINARY`` or ``ASCII``
``SampleRate R``    output rate, Hz, 0.1 .. 25
``VelRange V``      velocity range, cm/s: 5, 20, 50, 200, 500
``Setup`` / ``Show`` list every setting, then ``OK``
``SaveSetup``       remember the settings as power-on settings (kept by this object)
=================== ==========================================================================

Measurement model (per sample, per velocity component, probe axes = body forward/starboard/
down): ``v = truth.water_velocity_body + n``, ``n ~ N(0, sigma^2)`` independent per axis and
sample, with

    sigma = 0.01 * range * sqrt(rate / 25 Hz) * excess_noise.

Derivation: the spec is "random noise approximately 1 % of velocity range at 25 Hz".  The
ADV pings at a fixed internal rate ``f_p`` and each output sample averages ``N = f_p / rate``
independent ping-pair estimates; the variance of a mean of N independent estimates is
``sigma_1^2 / N``, so sigma is proportional to ``sqrt(rate)``, anchored at 1 % of the range at
25 Hz.  At Phoenix's 6 Hz this is 0.49 % of the range.  ``excess_noise`` (default 1) scales
it: the unit in the water was far noisier than advertised (dissertation ch. VI), and the
factor is a property of the unit, so it is a config setting, not a command.

Limits: a component beyond +/- range is written as exactly +/- range and flagged with 0 %
correlation on that axis (:data:`drivers.adv.CLIP_CORRELATION`).  Amplitude is a constant
``amplitude_counts`` plus an integer jitter of +/- 2 counts; correlation ``correlation_pct``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from drivers import adv
from drivers.device import CommandError, CommandShell, DeviceEmulator, Reply
from drivers.settings import require_numbers

SAMPLE_RATE_RANGE_HZ = (0.1, 25.0)
OUT_FORMATS = ("BINARY", "ASCII")
#: settings shown by Setup and kept by SaveSetup
_USER_SETTINGS = ("out_format", "sample_rate_hz", "velocity_range_cm_s")
#: dbar of gauge pressure per m of sea water (rho 1025 kg/m^3, g 9.81 m/s^2)
DBAR_PER_M = 1025.0 * 9.81 / 1e4


def noise_std_m_s(velocity_range_cm_s: float, sample_rate_hz: float,
                  excess_noise: float = 1.0) -> float:
    """Velocity noise standard deviation per component, m/s (formula in module docstring)."""
    return 0.01 * velocity_range_cm_s / 100.0 * math.sqrt(sample_rate_hz / 25.0) * excess_noise


def measure_velocity(water_velocity: np.ndarray, velocity_range_cm_s: float,
                     sample_rate_hz: float, excess_noise: float, rng: np.random.Generator
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Noisy, range-limited velocity (m/s) and the per-axis clipped mask.

    water_velocity: (..., 3) m/s; batch dimensions are kept (one draw per element).
    """
    v = np.asarray(water_velocity, dtype=float)
    sigma = noise_std_m_s(velocity_range_cm_s, sample_rate_hz, excess_noise)
    v = v + rng.normal(0.0, sigma, size=v.shape)
    lim = velocity_range_cm_s / 100.0
    clipped = np.abs(v) > lim
    return np.minimum(np.maximum(v, -lim), lim), clipped  # np.clip's values, as ufuncs


class AdvEmulator(DeviceEmulator):
    """SonTek ADVOcean on a serial line (sans-IO; see module docstring)."""

    name = "adv"
    wake_sequences = (b"+++",)
    FORMATS: Mapping[str, Mapping[str, Any]] = {
        "bin": {"out_format": "BINARY"}, "ascii": {"out_format": "ASCII"}}
    DEFAULTS: Mapping[str, Any] = {
        **DeviceEmulator.DEFAULTS,
        "framing": "8N2",
        "out_format": "BINARY",
        "sample_rate_hz": 6.0,
        "velocity_range_cm_s": 200,
        "record_id": adv.ID_TEMP_PRESSURE,
        "excess_noise": 1.0,
        "amplitude_counts": 120,
        "correlation_pct": 95,
    }

    def __init__(self, config: Mapping[str, Any] | None, rng: np.random.Generator) -> None:
        super().__init__(config, rng)
        s = self.settings
        self._check_format(s["out_format"])
        s["out_format"] = s["out_format"].upper()
        self._check_rate(s["sample_rate_hz"])
        adv.velocity_scale_for_range(s["velocity_range_cm_s"])
        if s["record_id"] not in adv.RECORD_LENGTHS:
            raise ValueError(f"adv: record_id {s['record_id']!r} must be 0x83, 0x85 or 0x87")
        require_numbers("adv", s, nonnegative=("excess_noise",))
        for key in ("amplitude_counts", "correlation_pct"):
            if not 3 <= int(s[key]) <= 252:
                raise ValueError(f"adv: {key} {s[key]!r} must be in [3, 252]")
        self.saved = {k: s[k] for k in _USER_SETTINGS}
        self.sample_number = 0
        self.shell = CommandShell(
            {
                "Start": self._cmd_start, "Run": self._cmd_start, "Go": self._cmd_start,
                "Deploy": self._cmd_deploy,
                "OutFormat": self._setting("out_format", self._parse_format),
                "SampleRate": self._setting("sample_rate_hz", self._parse_rate),
                "VelRange": self._setting("velocity_range_cm_s", self._parse_range),
                "Setup": self._cmd_show, "Show": self._cmd_show,
                "SaveSetup": self._cmd_save,
            },
            prompt=b">", echo=True, error=lambda msg: f"ERROR: {msg}",
        )

    # -- validation -------------------------------------------------------------------------
    @staticmethod
    def _check_format(fmt: object) -> None:
        if not isinstance(fmt, str) or fmt.upper() not in OUT_FORMATS:
            raise ValueError(f"adv: out_format {fmt!r} must be BINARY or ASCII")

    @staticmethod
    def _check_rate(rate: object) -> None:
        lo, hi = SAMPLE_RATE_RANGE_HZ
        if not isinstance(rate, int | float) or not lo <= float(rate) <= hi:
            raise ValueError(f"adv: sample_rate_hz {rate!r} must be in [{lo}, {hi}] Hz")

    @staticmethod
    def _parse_format(arg: str) -> str:
        if arg.upper() not in OUT_FORMATS:
            raise CommandError(f"Invalid Argument {arg!r} (BINARY or ASCII)")
        return arg.upper()

    @staticmethod
    def _parse_rate(arg: str) -> float:
        try:
            rate = float(arg)
        except ValueError:
            raise CommandError(f"Invalid Argument {arg!r} (Hz)") from None
        lo, hi = SAMPLE_RATE_RANGE_HZ
        if not lo <= rate <= hi:
            raise CommandError(f"Invalid Argument {arg!r} (SampleRate {lo} to {hi} Hz)")
        return rate

    @staticmethod
    def _parse_range(arg: str) -> int:
        if not arg.isdigit() or int(arg) not in adv.VELOCITY_RANGES_CM_S:
            raise CommandError(f"Invalid Argument {arg!r} (VelRange 5, 20, 50, 200 or 500)")
        return int(arg)

    # -- commands ---------------------------------------------------------------------------
    def banner(self) -> bytes:
        return b"\r\nSonTek ADVOcean (emulated)\r\nCommand Mode\r\n>"

    def _setting(self, key: str, parse: Any) -> Any:
        def handler(arg: str) -> str:
            if not arg:
                return f"{self.settings[key]}\nOK"
            self.settings[key] = parse(arg)
            return "OK"
        return handler

    def max_frame_bytes(self) -> int:
        """Longest frame the current format and record type can produce, bytes."""
        rid = int(self.settings["record_id"])
        if self.settings["out_format"] == "BINARY":
            return adv.RECORD_LENGTHS[rid]
        worst = adv.AdvSample(65535, (-5.0, -5.0, -5.0), (255,) * 3, (255,) * 3, rid,
                              -359.9, -90.0, -180.0, -40.0, 65535)  # type: ignore[arg-type]
        return len(adv.encode_ascii(worst))

    def line_capacity_hz(self) -> float:
        """Highest sample rate whose longest frames fit the line (baud / bits per frame)."""
        return self.baud / (self.bits_per_byte * self.max_frame_bytes())

    def _cmd_start(self, arg: str) -> Reply:
        if arg:
            raise CommandError(f"Invalid Argument {arg!r}")
        cap = self.line_capacity_hz()
        if float(self.settings["sample_rate_hz"]) > cap:
            raise CommandError(f"SampleRate {self.settings['sample_rate_hz']:g} Hz exceeds "
                               f"{cap:.1f} Hz, the line capacity in {self.settings['out_format']}"
                               f" at {self.baud} baud")
        self.start()  # at the time of the command (t_last)
        return Reply("OK", prompt=False)

    def _cmd_deploy(self, arg: str) -> str:
        raise CommandError("no recorder")

    def _cmd_show(self, arg: str) -> str:
        s = self.settings
        return (f"OutFormat {s['out_format']}\nSampleRate {s['sample_rate_hz']}\n"
                f"VelRange {s['velocity_range_cm_s']}\nOK")

    def _cmd_save(self, arg: str) -> str:
        self.saved = {k: self.settings[k] for k in _USER_SETTINGS}
        return "OK"

    # -- sampling ---------------------------------------------------------------------------
    @property
    def velocity_scale(self) -> float:
        """m/s per velocity count in the current range."""
        return adv.velocity_scale_for_range(self.settings["velocity_range_cm_s"])

    def noise_std_m_s(self) -> float:
        """Noise std per velocity component under the current settings, m/s."""
        s = self.settings
        return noise_std_m_s(s["velocity_range_cm_s"], s["sample_rate_hz"],
                             float(s["excess_noise"]))

    def ping_period_s(self) -> float:
        return 1.0 / float(self.settings["sample_rate_hz"])

    def measure(self) -> adv.AdvSample:
        """One sample from the current truth (advances the sample number)."""
        truth = self.truth
        assert truth is not None
        s = self.settings
        vel, clipped = measure_velocity(truth.water_velocity_body, s["velocity_range_cm_s"],
                                        s["sample_rate_hz"], float(s["excess_noise"]), self.rng)
        scale = self.velocity_scale
        vx, vy, vz = (np.rint(vel / scale) * scale).tolist()  # np.round's values, a ufunc
        jitter = self.rng.integers(-2, 3, size=3).tolist()
        amp = tuple(int(s["amplitude_counts"]) + a for a in jitter)
        cor_ok = int(s["correlation_pct"])
        cor = tuple(adv.CLIP_CORRELATION if c else cor_ok for c in clipped.tolist())
        rid = int(s["record_id"])
        compass = rid in (adv.ID_COMPASS, adv.ID_ALL)
        tp = rid in (adv.ID_TEMP_PRESSURE, adv.ID_ALL)
        pressure = max(0, min(0xFFFF, round(truth.depth_m * DBAR_PER_M
                                            / adv.PRESSURE_DBAR_PER_COUNT)))
        sample = adv.AdvSample(
            self.sample_number, (vx, vy, vz),
            amp, cor, rid,  # type: ignore[arg-type]
            heading_deg=round(truth.heading_deg, 1) % 360.0 if compass else None,
            pitch_deg=round(truth.pitch_deg, 1) if compass else None,
            roll_deg=round(truth.roll_deg, 1) if compass else None,
            temperature_c=round(truth.temperature_c, 2) if tp else None,
            pressure_counts=pressure if tp else None,
        )
        self.sample_number = (self.sample_number + 1) & 0xFFFF
        return sample

    def _ping(self, t: float) -> bytes:
        sample = self.measure()
        if self.settings["out_format"] == "BINARY":
            frame = adv.encode_binary(sample, self.velocity_scale)
        else:
            frame = adv.encode_ascii(sample)
        vx, vy, vz = sample.velocity_m_s
        cx, cy, cz = sample.clipped
        self._record(t, len(frame), {
            "velocity_x": vx, "velocity_y": vy, "velocity_z": vz,
            "clipped_x": float(cx), "clipped_y": float(cy), "clipped_z": float(cz),
            "sample_number": float(sample.sample_number)})
        return frame

"""Table 8.1 of the dissertation (Monterey Harbor 1999): the DCC's sea-trial runs as
published, one :class:`TrialRun` each, with the gain label's SMC eta (phoenix-facts sec. 2:
high / medium-high / medium-low / low = 100 / 50 / 25 / 10)."""

from __future__ import annotations

from dataclasses import dataclass

ETA_OF_GAIN = {"high": 100.0, "medium-high": 50.0, "medium-low": 25.0, "low": 10.0}
"""SMC eta of each published gain label."""
SOURCE = "dissertation Table 8.1, Fig 8.9"


@dataclass(frozen=True)
class TrialRun:
    """One row of Table 8.1. ``rpm_std_norm`` is None where the published sigma_n/n_max
    (2.96, 3.08 on 4/2/99 runs 4-5) cannot be the normalised std (the others are 0.08-0.29,
    a normalised std above 1 means a propeller beyond n_max all the time), so its unit is
    unclear; ``published_sn_text`` keeps what the table prints."""

    date: str
    run: int
    minutes: float
    drr: float
    rpm_std_norm: float | None
    gain: str
    comment: str
    published_sn_text: str = ""

    @property
    def eta(self) -> float:
        return ETA_OF_GAIN[self.gain]

    @property
    def short(self) -> bool:
        return self.minutes < 10.0

    @property
    def single_shaft(self) -> bool:
        return "single shaft" in self.comment

    @property
    def adv_noise(self) -> bool:
        return "ADV noise" in self.comment

    @property
    def label(self) -> str:
        return f"{self.date} run {self.run}"


TABLE_8_1 = (
    TrialRun("4/2/99", 4, 4.0, 0.3624, None, "high", "high gain, short run", "2.96"),
    TrialRun("4/2/99", 5, 4.0, 0.6324, None, "high",
             "high gain, short run, vehicle physically disturbed", "3.08"),
    TrialRun("4/2/99", 6, 4.0, 0.4312, 0.265, "high", "high gain, short run"),
    TrialRun("4/2/99", 8, 4.0, 0.5090, 0.285, "high", "high gain, short run"),
    TrialRun("4/22/99", 3, 10.0, 0.5508, 0.108, "high", "high gain, single shaft"),
    TrialRun("5/25/99", 6, 10.0, 0.3620, 0.192, "medium-high",
             "medium-high gain, ADV noise problem"),
    TrialRun("5/25/99", 8, 10.0, 0.3978, 0.126, "medium-low", "medium-low gain, ADV noise problem"),
    TrialRun("5/25/99", 9, 10.0, 0.4957, 0.083, "low", "low gain, ADV noise problem"),
    TrialRun("5/25/99", 11, 10.0, 0.3587, 0.202, "medium-high",
             "medium-high gain, ADV noise problem"),
    TrialRun("5/25/99", 12, 10.0, 0.4276, 0.144, "medium-low",
             "medium-low gain, ADV noise problem"),
)
"""The ten published runs, in the table's order."""

RUN_3 = next(r for r in TABLE_8_1 if r.single_shaft)
"""22 Apr 1999 run 3 (the failed starboard shaft); the text adds position std 9.6 cm and
ground-velocity std 1.5 cm/s (chapter VIII.A)."""
RUN_3_POSITION_STD_M = 0.096
RUN_3_GROUND_VELOCITY_STD_MPS = 0.015

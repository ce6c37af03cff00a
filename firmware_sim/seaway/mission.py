"""Heading command from the seaway estimate: the mission rule (dissertation ch. VII.W).

Rule ("head into the dominant energy"): the commanded heading is the bulk mean wave
direction, nautical "from", degrees true - the bow points where the energy-weighted
waves come from, so the hull meets them end on (smallest beam exposure, the surge
controller facing the disturbance it was designed for). Two guards, both documented:

* ``max_spread_deg`` (default 60): a bulk circular spread above it means there is no
  dominant direction (bulk m1 = 1 - sigma^2/2 below 0.45); the current heading is kept;
* the turn goes the SHORTEST way (sea-trial lesson, phoenix-facts sec. 8): the reported
  turn is wrap(command - heading) in (-180, 180], positive to starboard.

``rule="peak"`` heads into the strongest peak of the frequency-integrated MEM distribution
instead (for a bimodal sea the bulk mean can lie between the two systems).
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_sim.control.heading import wrap_deg

RULES = ("bulk", "peak")
DEFAULT_MAX_SPREAD_DEG = 60.0


@dataclass(frozen=True)
class HeadingCommand:
    """heading_cmd_deg [deg true, 0-360), turn_deg [deg, + starboard, shortest way],
    wave_from_deg (the direction used, nautical from, deg true), held (kept the heading),
    reason (one line)."""

    heading_cmd_deg: float
    turn_deg: float
    wave_from_deg: float
    held: bool
    reason: str


def heading_command(bulk_from_deg: float, bulk_spread_deg: float, current_heading_deg: float,
                    rule: str = "bulk", peak_from_deg: float | None = None,
                    max_spread_deg: float = DEFAULT_MAX_SPREAD_DEG) -> HeadingCommand:
    """Apply the mission rule (module docstring) to an estimate's bulk values."""
    if rule not in RULES:
        raise ValueError(f"rule: {rule!r} is not one of {', '.join(RULES)}")
    if rule == "peak":
        if peak_from_deg is None:
            raise ValueError("peak_from_deg: required for rule 'peak'")
        wave = float(peak_from_deg) % 360.0
    else:
        wave = float(bulk_from_deg) % 360.0
    here = float(current_heading_deg) % 360.0
    if bulk_spread_deg > max_spread_deg:
        return HeadingCommand(here, 0.0, wave, True,
                              f"bulk spread {bulk_spread_deg:.0f} deg > {max_spread_deg:.0f}: "
                              "no dominant direction, heading kept")
    turn = float(wrap_deg(wave - here))
    return HeadingCommand(wave, turn, wave, False,
                          f"head into the {'strongest MEM peak' if rule == 'peak' else 'bulk'}"
                          f" wave direction (from {wave:.0f} deg true)")

"""Numeric fields of the ASCII wire formats (ADV ASCII lines, aux NMEA sentences).

Parsing here never clips: a field that is not a number, is NaN, or exceeds the format's
magnitude limit raises ValueError naming the format/field and quoting the text.
"""

from __future__ import annotations

import math


def number_field(text: str, what: str, limit: float) -> float:
    """``text`` as a float with ``|value| <= limit`` (unit of the field); ValueError naming
    ``what`` (e.g. ``"ADV ASCII"``, ``"depth"``) otherwise."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{what} field {text!r} is not a number") from None
    if math.isnan(value) or abs(value) > limit:
        raise ValueError(f"{what} field {text!r} out of range")
    return value

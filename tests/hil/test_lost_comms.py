"""lost_comms (target comms): the operator's station cannot reach the vehicle - a drive-home
override asked for while the radio link is down goes out only when it returns (the 1999
vehicle "lost comms" and had to be towed back within range, Appendix D)."""

from __future__ import annotations

import pytest

from hil.drills.core import first_event, hil_run

T = 0.125


@pytest.mark.parametrize("comms", [None, (25.0, 15.0)])
def test_override_waits_for_the_radio_link(comms):
    faults = ["leak:start_s=20"]
    if comms:
        faults.append(f"lost_comms:start_s={comms[0]:g},duration_s={comms[1]:g}")
    with hil_run(1, 50.0, faults=faults, override_at_s=30.0, settle_s=5.0) as (s, _, _):
        events = s["safety_events"]
    home = first_event(events, "leak", "drive_home", 0.0)
    op = s["operator"]
    assert s["exit_code"] == 0 and home is not None
    if comms is None:
        assert op["override_sent_s"] == 30.0 and op["blocked_ticks"] == 0
    else:  # deferred to the first tick with the link back: 40 s
        end = comms[0] + comms[1]
        assert op["override_sent_s"] == end
        assert op["blocked_ticks"] == round((end - 30.0) / T)
    assert op["override_sent_s"] <= home["t"] <= op["override_sent_s"] + T + 1e-9
    assert [f["kind"] for f in s["faults"]][-1] == ("lost_comms" if comms else "leak")

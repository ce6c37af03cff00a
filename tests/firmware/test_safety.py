"""The safety monitor's policy on synthetic bus histories: each detector fires on its fault
and only then, degrade clears on recovery, aborts latch, the leak override drives home,
and every transition is an event with time, cause and action."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_sim.bus import Sample
from firmware_sim.safety import ABORT, DEGRADED, DRIVE_HOME, NOMINAL, SafetyMonitor, SafetyPolicy

DT = 0.125
RATES = {"dvl_vel_body": 2.0, "adv_vel_body": 6.0, "compass_heading_deg": 8.0,
         "depth_m": 8.0, "battery_v": 1.0, "leak": 1.0, "dvl_valid": 2.0,
         "can_status_rx": 8.0, "n_cmd": 8.0}


class History:
    """A synthetic bus: each field written at its rate with a noisy value; ``mods`` (t, name)
    -> None (not written this tick) or a value."""

    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)
        self.bus: dict[str, Sample] = {}
        self.seq: dict[str, int] = {}
        self.can = 0

    def value(self, name: str, t: float):
        r = self.rng
        return {"dvl_vel_body": r.normal(0, 0.01, 3), "adv_vel_body": r.normal(0, 0.01, 3),
                "compass_heading_deg": 90.0 + round(r.normal(0, 0.15), 1),
                "depth_m": 10.0 + r.normal(0, 0.01), "battery_v": 24.0, "leak": False,
                "dvl_valid": True, "n_cmd": r.normal(0, 0.5)}[name]

    def tick(self, k: int, mods=lambda t, name, v: v) -> dict[str, Sample]:
        t = k * DT
        for name, rate in RATES.items():
            if name == "can_status_rx":
                v = mods(t, name, self.can + 2)
                if v is not None:
                    self.can = v
                    self.bus[name] = Sample(v, k + 1, k, t, True)
                continue
            if abs(t * rate - round(t * rate)) > 1e-9:
                continue
            v = mods(t, name, self.value(name, t))
            if v is None:
                continue
            self.seq[name] = self.seq.get(name, 0) + 1
            self.bus[name] = Sample(v, self.seq[name], k, t, True)
        return dict(self.bus)


def run(seconds: float, mods=lambda t, name, v: v, policy=None, override_at=None,
        skip=()):
    mon = SafetyMonitor(policy or SafetyPolicy())
    h = History()
    outs = []
    for k in range(int(round(seconds / DT))):
        if k in skip:
            continue
        t = k * DT
        if override_at is not None and t >= override_at:
            mon.set_override(t, True)
        outs.append((t, mon.update(t, h.tick(k, mods), tick=k)))
    return mon, outs


def _mode_at(outs, t):
    return next(o for tt, o in outs if tt >= t - 1e-9)


def test_healthy_history_stays_nominal_with_no_events() -> None:
    mon, outs = run(60.0)
    assert {o.mode for _, o in outs} == {NOMINAL}
    assert all(o.thrust_ok and not o.surface and all(o.use.values()) for _, o in outs)
    assert mon.events == []


def test_dvl_dropout_degrades_then_recovers() -> None:
    def drop(t, name, v):
        return None if name in ("dvl_vel_body", "dvl_valid") and 20 <= t < 50 else v

    mon, outs = run(70.0, drop)
    o = _mode_at(outs, 30.0)
    assert o.mode == DEGRADED and not o.use["dvl"] and o.use["adv"] and o.thrust_ok
    assert _mode_at(outs, 21.0).mode == NOMINAL  # within the 2 s stale limit
    assert _mode_at(outs, 60.0).mode == NOMINAL
    ev = [(e.cause, e.action) for e in mon.events]
    assert ev == [("dvl", "degrade"), ("dvl", "recovered")]
    assert mon.events[0].t == pytest.approx(21.625)  # last ping 19.5 s + 2 s
    assert "stale" in mon.events[0].detail
    assert mon.events[1].t == pytest.approx(50.0)


def test_bottom_lock_lost_and_implausible_values_degrade() -> None:
    def lost(t, name, v):
        if name == "dvl_valid" and t >= 10:
            return False
        if name == "adv_vel_body" and 30 <= t < 31:
            return np.array([9.0, 0.0, 0.0])
        return v

    mon, outs = run(40.0, lost)
    assert not _mode_at(outs, 10.0).use["dvl"]
    assert not _mode_at(outs, 30.0).use["adv"] and _mode_at(outs, 32.0).use["adv"]
    details = " ".join(e.detail for e in mon.events)
    assert "dvl_valid False" in details and "outside" in details


def test_stuck_compass_is_detected_while_frames_keep_coming() -> None:
    def stuck(t, name, v):
        return 91.3 if name == "compass_heading_deg" and t >= 20 else v

    mon, outs = run(40.0, stuck)
    assert _mode_at(outs, 22.5).use["compass"]
    assert not _mode_at(outs, 23.5).use["compass"]
    assert [e.cause for e in mon.events] == ["compass"] and "stuck" in mon.events[0].detail


def test_leak_aborts_latched_and_override_drives_home() -> None:
    def leak(t, name, v):
        return (20 <= t) if name == "leak" else v

    mon, outs = run(60.0, leak, override_at=40.0)
    a = _mode_at(outs, 20.0)
    assert a.mode == ABORT and not a.thrust_ok and a.surface
    h = _mode_at(outs, 40.0)
    assert h.mode == DRIVE_HOME and h.thrust_ok and not h.surface
    actions = [(e.cause, e.action) for e in mon.events]
    assert actions == [("leak", "abort"), ("leak", "override"), ("leak", "drive_home")]
    assert mon.events[0].t == 20.0 and mon.events[1].t == 40.0


def test_override_does_not_lift_a_motor_link_abort() -> None:
    def cut(t, name, v):
        if name == "leak":
            return t >= 10
        return None if name == "can_status_rx" and t >= 12 else v

    mon, outs = run(30.0, cut, override_at=20.0)
    assert _mode_at(outs, 25.0).mode == ABORT
    lost = [e for e in mon.events if e.cause == "motor_link"]
    assert lost and lost[0].t == pytest.approx(12.5, abs=DT + 1e-9)  # 0.5 s after the last


def test_low_battery_warns_then_aborts_after_debounce() -> None:
    def volts(t, name, v):
        return max(24.0 - 0.1 * t, 15.0) if name == "battery_v" else v

    mon, outs = run(60.0, volts)
    warn = next(e for e in mon.events if e.action == "warn")
    abort = next(e for e in mon.events if e.action == "abort")
    assert warn.t == pytest.approx(21.0, abs=1.0)  # 22 V
    assert abort.t == pytest.approx(32.0, abs=1.0)  # below 21 V at 31 s, + 2 s debounce
    assert abort.cause == "low_battery" and _mode_at(outs, 40.0).mode == ABORT


def test_all_sensors_silent_is_a_plant_link_abort() -> None:
    def silent(t, name, v):
        return None if t >= 30 and name != "can_status_rx" else v

    mon, outs = run(40.0, silent)
    assert _mode_at(outs, 29.0).mode == NOMINAL
    pl = [e for e in mon.events if e.cause == "plant_link"]
    assert pl and pl[0].action == "abort" and 30.9 < pl[0].t <= 31.25  # 1 s after the last sample
    assert _mode_at(outs, 39.0).mode == ABORT


def test_loop_overruns_are_logged_and_too_many_abort() -> None:
    mon, outs = run(20.0, skip={40})
    assert [(e.cause, e.action) for e in mon.events] == [("overrun", "log")]
    assert outs[-1][1].mode == NOMINAL
    mon, outs = run(20.0, skip=set(range(40, 50)))
    assert any(e.cause == "overrun" and e.action == "abort" for e in mon.events)


def test_never_written_fields_are_stale_after_startup_only() -> None:
    mon = SafetyMonitor()
    for k in range(int(4.0 / DT)):
        assert mon.update(k * DT, {}, tick=k).mode == NOMINAL
    o = mon.update(6.0, {}, tick=48)
    assert o.mode == ABORT  # nothing ever arrived: every sensor stale + no motor status


def test_policy_validation_names_the_field() -> None:
    with pytest.raises(ValueError, match="battery_abort_v"):
        SafetyPolicy(battery_abort_v=23.0)
    with pytest.raises(ValueError, match="motor_timeout_s"):
        SafetyPolicy(motor_timeout_s=0.0)
    assert "dvl_valid" in SafetyPolicy().fields() and math.isfinite(SafetyPolicy().startup_s)


def test_motor_link_timeout_counts_from_the_stamp_not_from_when_it_was_seen() -> None:
    """In the executive the motor task runs after the monitor: the monitor sees the counter
    of tick k at tick k + 1. The timeout runs from the write (tick k), so the abort comes
    motor_timeout_s after the first missing status, not a tick later."""
    mon = SafetyMonitor(SafetyPolicy())
    for k in range(200):
        t = k * DT
        written = min(k - 1, 95)  # last status at tick 95 (11.875 s); the link dies at 12 s
        mon.update(t, {"can_status_rx": Sample(2 * written, written + 1, written,
                                               written * DT, True)}, k)
    lost = next(e for e in mon.events if e.cause == "motor_link" and e.action == "abort")
    assert lost.t == pytest.approx(12.5)


def test_a_silent_controller_aborts_after_command_timeout():
    """The DCC's n_cmd not rewritten from 3 s on: abort (cause controller) once it is older
    than command_timeout_s; nothing before; latched when the commands return at 6 s."""
    pol = SafetyPolicy()
    def silent(t, name, v):
        return None if name == "n_cmd" and 3.0 <= t < 6.0 else v

    mon, _ = run(8.0, silent)
    ev = [(e.t, e.cause, e.action) for e in mon.events]
    first = [e for e in ev if e[1] == "controller"]
    assert first and first[0][2] == "abort"
    # last command at t = 2.875 s; abort at the first tick more than 1 s after it
    assert first[0][0] == pytest.approx(2.875 + pol.command_timeout_s + DT)
    assert all(e[1] == "controller" for e in ev)
    assert mon.mode == ABORT  # latched
    # a controller that never wrote aborts once startup_s has passed
    mon, _ = run(7.0, lambda t, name, v: None if name == "n_cmd" else v)
    c = [e for e in mon.events if e.cause == "controller"]
    assert c and c[0].t == pytest.approx(pol.startup_s)
    with pytest.raises(ValueError, match="command_timeout_s"):
        SafetyPolicy(command_timeout_s=0.0)
    assert "n_cmd" in SafetyPolicy().fields()
    assert "n_cmd" not in SafetyPolicy(command_field=None).fields()


def test_gate_thrust_zeroes_only_where_the_monitor_aborted() -> None:
    from firmware_sim.safety import gate_thrust

    assert gate_thrust([3.0, -2.0], True).tolist() == [3.0, -2.0]
    assert gate_thrust([3.0, -2.0], False).tolist() == [0.0, 0.0]
    assert gate_thrust([3.0, -2.0], None).tolist() == [3.0, -2.0]  # no verdict yet
    assert gate_thrust(np.array([1.0, 2.0, 3.0]), np.array([True, False, True])
                       ).tolist() == [1.0, 0.0, 3.0]

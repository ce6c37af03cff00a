"""Clock: absolute deadlines, scheduling policy per process, the two time modes."""

import os
import subprocess
import sys
import time

import pytest

from firmware_sim import rt
from firmware_sim.clock import RealtimeSource
from firmware_sim.demo import demo_config
from firmware_sim.logger import read_log
from firmware_sim.supervisor import Executive


def test_sleep_until_absolute_deadlines_do_not_drift():
    period = 10_000_000
    t0 = rt.now_ns() + period
    late = []
    for k in range(60):
        wake = rt.sleep_until(t0 + k * period)
        late.append(wake - (t0 + k * period))
        if k % 7 == 0:
            time.sleep(0.004)  # work inside a period must not shift later deadlines
    assert min(late) >= 0  # never early
    assert late[-1] < 5_000_000  # the 60th wake is still on its own deadline: no drift


def test_sleep_then_spin_never_wakes_early():
    t0 = rt.now_ns() + 5_000_000
    for k in range(20):
        d = t0 + k * 5_000_000
        assert rt.sleep_until(d, spin_ns=300_000) >= d


def test_realtime_source_skips_missed_ticks_to_a_future_deadline():
    src = RealtimeSource(period_ns=100)
    src.start(now_ns=0)  # tick 0 due at 100
    assert src.deadline(0) == 200
    assert src.after(0, now_ns=150) == 1  # on time
    assert src.after(0, now_ns=450) == 4  # ticks 1..3 were missed: due(4) = 500 is next


_POLICY_PROBE = """
import os, subprocess, sys
from firmware_sim import rt
r = rt.set_policy(10)
child = subprocess.run([sys.executable, "-c", "import os; print(os.sched_getscheduler(0))"],
                       capture_output=True, text=True).stdout.strip()
print(r.policy, os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0), child)
"""


def test_fifo_when_permitted_and_children_do_not_inherit_it():
    out = subprocess.run([sys.executable, "-c", _POLICY_PROBE], capture_output=True, text=True,
                         timeout=30, check=True).stdout.split()
    policy, own, child = out[0], int(out[1]), int(out[2])
    if policy == "other":
        pytest.skip("SCHED_FIFO not permitted here (fell back cleanly)")
    assert own == os.SCHED_FIFO
    assert child == os.SCHED_OTHER  # SCHED_RESET_ON_FORK


def test_policy_refusal_and_fallback_note():
    with pytest.raises(ValueError, match="priority"):
        rt.set_policy(0)
    assert rt.set_policy(None).policy == "other"


def test_lockstep_ticks_only_when_stepped(nothing_left):
    ex = Executive(demo_config(mode="lockstep"))
    ex.start()
    try:
        time.sleep(0.5)  # 4 realtime periods: nothing may happen without a step
        assert ex.bus.ticks_done == -1 and ex.check() is None
        assert ex.step(3) == 2
        assert ex.bus.header()["time"] == pytest.approx(2 * 0.125)
    finally:
        s = ex.stop("end of test")
    nothing_left(s, ex.prefix)


def test_one_code_path_realtime_and_lockstep_log_the_same_values(tmp_path):
    """Same tasks, same ticks: the wall clock changes when ticks happen, not what they do."""
    rt_log, ls_log = tmp_path / "rt.mcap", tmp_path / "ls.mcap"
    ex = Executive(demo_config(mode="realtime", log=str(rt_log)))
    ex.start()
    assert ex.run(ticks=16)["exit_code"] == 0
    ex = Executive(demo_config(mode="lockstep", log=str(ls_log)))
    ex.start()
    assert ex.run(ticks=16)["exit_code"] == 0
    a, b = read_log(rt_log).ticks, read_log(ls_log).ticks
    assert len(a) >= 16 and len(b) == 16
    assert a[:16] == b


_UNPRIVILEGED_PROBE = """
from firmware_sim import rt
r = rt.set_policy(80)
print(r.policy)
print(r.note)
print(rt.fifo_privilege_hint(80))
"""


def test_without_cap_sys_nice_the_refusal_says_how_to_grant_it():
    """A process without CAP_SYS_NICE (setpriv drops it) and RLIMIT_RTPRIO 0 falls back to
    SCHED_OTHER and names both ways to get FIFO without root."""
    import shutil

    if shutil.which("setpriv") is None:
        pytest.skip("setpriv (util-linux) not installed")
    import resource

    if resource.getrlimit(resource.RLIMIT_RTPRIO)[0] != 0:
        pytest.skip("RLIMIT_RTPRIO is raised here: FIFO would be permitted without the cap")
    out = subprocess.run(["setpriv", "--inh-caps=-sys_nice", "--bounding-set=-sys_nice",
                          sys.executable, "-c", _UNPRIVILEGED_PROBE], capture_output=True,
                         text=True, timeout=30)
    if out.returncode != 0 and "setpriv" in out.stderr:
        pytest.skip(f"setpriv cannot drop capabilities here: {out.stderr.strip()}")
    policy, note, hint = out.stdout.splitlines()
    assert policy == "other"
    assert "RLIMIT_RTPRIO 0 < 80" in hint and hint in note
    assert "rtprio 95" in hint and "/etc/security/limits.d" in hint  # pam_limits
    assert "setcap cap_sys_nice+ep" in hint  # or the capability


def test_privileged_process_has_no_hint():
    if rt.set_policy(10).policy != "fifo":
        pytest.skip("SCHED_FIFO not permitted here")
    rt.reset_policy()
    assert rt.fifo_privilege_hint(80) == ""


def test_gc_watch_times_collections_and_freeze_empties_the_old_generation():
    import gc

    w = rt.GcWatch().install()
    try:
        junk = [[i] for i in range(50_000)]  # something for a full collection to walk
        gc.collect()
        assert w.count[2] >= 1 and w.max_s > 0.0 and w.max_gen == 2
        assert w.total_s >= w.max_s
        rt.freeze_heap()
        assert gc.get_freeze_count() >= len(junk)  # start-up's objects left the generations
    finally:
        w.remove()
        gc.unfreeze()
    assert w._callback not in gc.callbacks

"""A failed run says why from its report alone: the children's stderr is captured (tail in
the summary and in the error of a child that died), and a drill's "run completed" check
carries the exit reason, the tick count and those tails."""

from __future__ import annotations

import sys

import pytest

from hil.children import Child, HilError
from hil.drills.core import completed


def test_a_dead_child_names_the_end_of_its_stderr():
    child = Child("plant", [sys.executable, "-c",
                            "import sys; print('booting', file=sys.stderr); "
                            "sys.stderr.write('Traceback: boom\\n'); sys.exit(3)"])
    with pytest.raises(HilError, match=r"plant \(pid \d+\) exited with code 3; its stderr "
                                       r"ends:\n  booting\n  Traceback: boom"):
        child.readline(10.0)
    assert child.stderr_tail() == ["booting", "Traceback: boom"]
    child.stop()


def test_stderr_tail_keeps_the_last_lines():
    child = Child("bridge", [sys.executable, "-c",
                             "import sys\nfor i in range(100): print(i, file=sys.stderr)"])
    child.proc.wait(10)
    assert child.stderr_tail(3) == ["97", "98", "99"]
    child.stop()


def test_failed_run_check_carries_reason_ticks_and_tails():
    summary = {"exit_code": 1, "ticks": 17, "mode": "lockstep",
               "exit_reason": "HilError: plant truth of step 17 not received within 5 s",
               "stderr_tail": {"plant": ["Traceback (most recent call last):",
                                         "ValueError: boom"], "device bridge": []}}
    c = completed(summary, 10.0)
    assert not c.passed
    assert "step 17 not received" in c.detail and "ticks 17 of 80" in c.detail
    assert "plant stderr:\n    Traceback" in c.detail and "ValueError: boom" in c.detail
    assert "device bridge" not in c.detail  # nothing written, nothing shown
    assert c.as_dict()["detail"] == c.detail


def test_clean_run_check_has_no_detail():
    c = completed({"exit_code": 0, "ticks": 80, "mode": "lockstep"}, 10.0)
    assert c.passed and c.detail == ""
    short = completed({"exit_code": 0, "ticks": 79, "mode": "lockstep"}, 10.0)
    assert not short.passed and "ticks 79 of 80" in short.detail

"""hil.children.Child.expect: a line, a timeout, and an abort that ends the wait early
(the lockstep runner stops waiting for the bridge's bytes once the plant refused the step)."""

from __future__ import annotations

import sys
import time

import pytest

from hil.children import Child, HilError

SILENT = [sys.executable, "-c", "import time; time.sleep(30)"]


def test_expect_returns_the_remainder_of_the_awaited_line():
    child = Child("bridge", [sys.executable, "-c",
                             "print('noise'); print('bytes 3 10 20', flush=True); "
                             "import time; time.sleep(30)"])
    try:
        assert child.expect("bytes 3", 10.0, abort=lambda: False) == "10 20"
    finally:
        child.stop()


def test_abort_ends_the_wait_long_before_the_timeout():
    child = Child("bridge", SILENT)
    t0 = time.monotonic()
    try:
        asked = []

        def abort() -> bool:
            asked.append(time.monotonic() - t0)
            return asked[-1] > 0.3

        assert child.expect("bytes 1", 20.0, abort=abort) is None
        elapsed = time.monotonic() - t0
        assert 0.3 < elapsed < 2.0, elapsed
        assert len(asked) >= 3, "abort was not asked while waiting"
    finally:
        child.stop()


def test_an_abort_that_never_fires_still_times_out():
    child = Child("bridge", SILENT)
    try:
        with pytest.raises(HilError, match=r"bridge: no 'bytes 1' line within 0.4 s"):
            child.expect("bytes 1", 0.4, abort=lambda: False)
    finally:
        child.stop()

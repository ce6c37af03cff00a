"""hil.progress: one line per 10 % on a pipe (sim time, percent, speed-up, ETA); a tqdm bar
on a terminal; nothing when disabled."""

from __future__ import annotations

import io
import re

from hil.progress import Progress


class _Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_pipe_gets_one_line_per_tenth_with_speedup_and_eta(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr("hil.progress.time.monotonic", clock)
    out = io.StringIO()
    p = Progress(600.0, "lockstep station-keep", stream=out)
    assert not p.tty
    p.start()
    for k in range(1, 4801):  # 8 Hz ticks at 50x real time: 2.5 ms of wall per tick
        clock.t += 0.0025
        p.update(k * 0.125)
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 10
    first = re.fullmatch(r"lockstep station-keep: t=(\S+)/600 s\s+(\d+) %\s+speed-up (\S+)x"
                         r"\s+ETA (\d+) s", lines[0])
    assert first, lines[0]
    assert float(first.group(1)) == 60.0 and first.group(2) == "10"
    assert abs(float(first.group(3)) - 50.0) < 0.1
    assert int(first.group(4)) == 11  # 540 sim s left at 50x: 10.8 s
    assert lines[-1].split(": ")[1].startswith("t=600.0/600 s  100 %")
    assert lines[-1].endswith("ETA 0 s")


def test_a_jump_over_several_tenths_prints_one_line(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr("hil.progress.time.monotonic", clock)
    out = io.StringIO()
    p = Progress(100.0, stream=out)
    p.start()
    clock.t += 1.0
    p.update(35.0)
    clock.t += 1.0
    p.update(36.0)
    assert out.getvalue().splitlines() == ["t=35.0/100 s   35 %  speed-up 35.0x  ETA 2 s"]


def test_terminal_gets_a_tqdm_bar_and_disabled_prints_nothing(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr("hil.progress.time.monotonic", clock)
    out = io.StringIO()
    p = Progress(10.0, "realtime x", stream=out, tty=True)
    p.start()
    clock.t += 1.0
    p.update(5.0, "X err=+0.010 m")
    clock.t += 1.0
    p.update(10.0)
    p.close()
    text = out.getvalue()
    assert "realtime x 100%" in text and "t=10.0/10 s" in text and "5.0x" in text
    silent = io.StringIO()
    q = Progress(10.0, stream=silent, enabled=False)
    q.start()
    q.update(10.0)
    q.close()
    assert silent.getvalue() == ""

"""Decode a 10,000-ensemble PD0 file with drivers.pd0 and with adcpreader 0.2.1, side by side.

Usage: python3 bench/bench_pd0.py [--ensembles N] [--repeat R]
Prints both decode times (best of R interleaved runs) and the ratio adcpreader / ours (goal >= 10).
The file is written by the DVL emulator (simulated time, PD0, 225-byte ensembles)."""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from drivers.dvl import WorkhorseNavigator
from drivers.pd0 import Pd0Decoder
from drivers.truth import ScriptedTruth


def make_file(path: Path, n: int) -> None:
    dev = WorkhorseNavigator({"output_format": "PD0"}, np.random.default_rng(0))
    truth = ScriptedTruth()
    out = bytearray()
    t = 0.0
    dev.set_truth(truth(t))
    dev.poll(t)
    while dev.frames < n:
        t = dev.next_event_time()
        dev.set_truth(truth(t))
        out += dev.poll(t)
    path.write_bytes(out)


def ours(path: Path) -> int:
    dec = Pd0Decoder()
    n = 0
    with path.open("rb") as fh:
        while chunk := fh.read(65536):
            n += len(dec.feed(chunk))
    assert dec.stats.frames_bad == 0 and dec.stats.bytes_skipped == 0
    return n


def theirs(path: Path) -> int:
    from adcpreader.rdi_reader import PD0

    return sum(1 for _ in PD0().ensemble_generator_per_file(str(path)))


def timed(fn, path: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    n = fn(path)
    return time.perf_counter() - t0, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ensembles", type=int, default=10_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "dvl.pd0"
        make_file(path, args.ensembles)
        # interleaved repeats, best of each: load from other processes hits both alike
        runs = [(timed(ours, path), timed(theirs, path)) for _ in range(args.repeat)]
        t_ours, n_ours = min(r[0] for r in runs)
        t_theirs, n_theirs = min(r[1] for r in runs)
    assert n_ours == n_theirs == args.ensembles, (n_ours, n_theirs)
    print(f"PD0 file: {args.ensembles} ensembles x 225 bytes")
    print(f"drivers.pd0.Pd0Decoder : {t_ours:8.3f} s  ({t_ours / n_ours * 1e6:7.1f} us/ensemble)")
    print(f"adcpreader 0.2.1       : {t_theirs:8.3f} s  "
          f"({t_theirs / n_theirs * 1e6:7.1f} us/ensemble)")
    print(f"ratio adcpreader / ours: {t_theirs / t_ours:8.1f} x  (goal >= 10)")


if __name__ == "__main__":
    main()

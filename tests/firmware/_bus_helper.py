"""Helper process for the bus tests (run as a script: python _bus_helper.py MODE PREFIX ...).

MODE hammer-write: write a = k * ones(64), b = k, c = -k for SECONDS, print writes.
MODE hammer-read:  read (a, b, c) for SECONDS, print "reads torn distinct".
MODE hammer-read-copied: same, with read_tick(copied=True) (the bytes copied under the lock,
     decoded after it).
MODE hammer-read-nolock: same, bypassing the lock (shows the check can fail).
MODE hold: take the lock, mark field 'a' mid-write, print "held", sleep (to be SIGKILLed).
MODE words-write: role w records runs of ticks 1, 2, ... and sets the header's state (2)
     and tick (1, 2, ...), for SECONDS; print the count.
MODE words-read: read role w's last_tick and runs and the header's tick and state without
     the lock (as the watchdog does) for SECONDS; print "reads backwards" - a value that
     went back (a transient 0) counts as one backwards.
"""

import sys
import time

import numpy as np

from firmware_sim.bus import Bus


def main() -> None:
    mode, prefix = sys.argv[1], sys.argv[2]
    bus = Bus.attach(prefix, lock_timeout=0.3)
    if mode == "hammer-write":
        seconds = float(sys.argv[3])
        end = time.monotonic() + seconds
        k = 0
        ones = np.ones(64)
        while time.monotonic() < end:
            k += 1
            bus.write({"a": k * ones, "b": float(k), "c": -float(k)}, k, k * 0.125)
        print(k, flush=True)
    elif mode in ("hammer-read", "hammer-read-copied", "hammer-read-nolock"):
        seconds = float(sys.argv[3])
        end = time.monotonic() + seconds
        reads = torn = 0
        seen = set()
        slots = bus._slots
        while time.monotonic() < end:
            if mode != "hammer-read-nolock":
                s = bus.read(("a", "b", "c")) if mode == "hammer-read" else \
                    bus.read_tick(("a", "b", "c"), copied=True)[2]
                a, b, c = s["a"].value, s["b"].value, s["c"].value
                seqs = {s["a"].seq, s["b"].seq, s["c"].seq}
            else:
                a = slots["a"].value.copy()
                b = float(slots["b"].value[0])
                c = float(slots["c"].value[0])
                seqs = {0}
            reads += 1
            if not (np.all(a == b) and c == -b and len(seqs) == 1):
                torn += 1
            seen.add(b)
        print(reads, torn, len(seen), flush=True)
    elif mode == "words-write":
        seconds = float(sys.argv[3])
        end = time.monotonic() + seconds
        stats, k = bus.stats("w"), 0
        while time.monotonic() < end:
            k += 1
            stats.record(k, 0.001, 0.002, False)
            stats.set(last_tick=k)
            bus.set_header(state=2, tick=k)  # in this order: a tick > 0 seen, state is 2
        print(k, flush=True)
    elif mode == "words-read":
        seconds = float(sys.argv[3])
        end = time.monotonic() + seconds
        stats = bus.stats("w")
        reads = back = 0
        last = [stats.get("last_tick"), stats.get("runs"), bus.tick]  # before the writer
        while time.monotonic() < end:
            now = [stats.get("last_tick"), stats.get("runs"), bus.tick]
            if any(n < p for n, p in zip(now, last, strict=True)) or (
                    reads and bus.state != 2 and now[2] > 0):
                back += 1
            last = [max(n, p) for n, p in zip(now, last, strict=True)]
            reads += 1
        print(reads, back, flush=True)
    elif mode == "hold":
        bus._acquire()
        bus._slots["a"].seq[0] += 1  # a write in progress
        print("held", flush=True)
        time.sleep(60)
    bus.close()


if __name__ == "__main__":
    main()

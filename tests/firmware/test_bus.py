"""The shared-memory bus: layout, freshness, ownership, torn reads, crash recovery, cleanup."""

import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from firmware_sim.bus import Bus, BusError, BusTimeout, clean_leftovers, leftovers, pid_alive
from firmware_sim.schema import Field, Schema

HELPER = str(Path(__file__).with_name("_bus_helper.py"))

SCHEMA = Schema(
    (Field("a", "f8", (64,), "m", "w"), Field("b", "f8", (), "m", "w"),
     Field("c", "f8", (), "m", "w"), Field("n", "u1", (), "", "other"),
     Field("flag", "b1", (), "", "w")),
    roles=("clock", "w"),
)


@pytest.fixture
def bus():
    b = Bus.create(SCHEMA, lock_timeout=0.3)
    yield b
    b.close()
    b.unlink()
    assert leftovers(b.prefix) == []


def _helper(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, HELPER, *args], stdout=subprocess.PIPE, text=True)


def test_roundtrip_seq_tick_stamp(bus):
    s = bus.read_one("b")
    assert (s.seq, s.valid) == (0, False)
    bus.write({"b": 1.5, "a": np.arange(64.0)}, tick=3, stamp=0.375, owner="w")
    bus.write({"b": 2.5}, tick=4, stamp=0.5, owner="w")
    r = bus.read(["a", "b"])
    assert r["b"] == (2.5, 2, 4, 0.5, True)
    assert r["a"].seq == 1 and r["a"].tick == 3 and np.array_equal(r["a"].value, np.arange(64.0))
    other = Bus.attach(bus.prefix)  # an unrelated handle sees the same data and schema
    try:
        assert other.schema == bus.schema
        assert other.read_one("b").value == 2.5
    finally:
        other.close()


def test_a_copied_read_decodes_the_samples_a_locked_read_does():
    """read_tick(copied=True) (the logger's snapshot: the lock held for one copy) returns
    the samples of the plain read_tick, for every kind of field, written or never."""
    fields = (Field("f", "f8", (2,), "", "w"), Field("g", "f4", (3,), "", "w"),
              Field("b", "b1", (3,), "", "w"), Field("k", "i8", (), "", "w"),
              Field("u", "u1", (4, 2), "", "w"), Field("x", "f8", (), "", "w"),
              Field("never", "f8", (2,), "", "w"))
    names = tuple(f.name for f in fields)
    b = Bus.create(Schema(fields, roles=("clock", "w")))
    try:
        b.begin_tick(7, 0.875, 0)
        b.write({"f": [1.0, float("nan")], "g": [1.5, -2.25, 3.0], "b": [True, False, True],
                 "k": -5, "u": np.arange(8).reshape(4, 2), "x": 2.5}, 7, 0.875, owner="w")
        locked, copied = b.read_tick(names), b.read_tick(names, copied=True)
        assert locked[:2] == copied[:2] == (7, 0.875)
        for n in names:
            a, c = locked[2][n], copied[2][n]
            assert c[1:] == a[1:], n  # seq, tick, stamp, valid
            assert type(c.value) is type(a.value), n
            if isinstance(a.value, np.ndarray):
                assert c.value.dtype == a.value.dtype and c.value.shape == a.value.shape, n
                assert c.value.tobytes() == a.value.tobytes(), n
                c.value[...] = 0  # a copy of its own, as a locked read gives
            else:
                assert c.value == a.value, n
        assert copied[2]["never"].valid is False and copied[2]["k"].value == -5
    finally:
        b.close()
        b.unlink()


def test_a_list_is_written_as_numpy_would_write_it_and_refused_as_it_would_be():
    """A list of the field's exact element type is packed straight into the slot (the fast
    path); the bytes are numpy's, and whatever the fast path cannot take (an integer out
    of range, another element type, a wrong length) is converted or refused as before."""
    fields = (Field("i", "i4", (3,), "", "w"), Field("f", "f8", (2,), "", "w"),
              Field("b", "b1", (2,), "", "w"), Field("g", "f4", (2,), "", "w"))
    b = Bus.create(Schema(fields, roles=("clock", "w")))
    try:
        for v in ({"i": [7, -2**31, 2**31 - 1], "f": [0.1, -float("inf")],
                   "b": [True, False], "g": [0.1, 2.0]},
                  {"i": [1.0, 2.0, 3.0], "f": [1, 2], "b": [1, 0], "g": [1, 2]}):
            b.write(v, 1, 0.125, owner="w")
            got = b.read(tuple(v))
            for n, x in v.items():
                want = np.asarray(x).astype(got[n].value.dtype)
                assert got[n].value.tobytes() == want.tobytes(), (n, x)
        with pytest.raises(BusError, match="'i'.*not representable"):
            b.write({"i": [0, 2**31, 0]}, 2, 0.25, owner="w")
        with pytest.raises(BusError, match="'i'.*shape"):
            b.write({"i": [1, 2]}, 2, 0.25, owner="w")
        with pytest.raises(BusError, match="'b'.*not representable"):
            b.write({"b": [2, 0]}, 2, 0.25, owner="w")
        assert b.read_one("i").seq == 2  # the refused writes left nothing behind
    finally:
        b.close()
        b.unlink()


def test_write_refusals_name_the_field(bus):
    with pytest.raises(BusError, match="'zz'"):
        bus.write({"zz": 1.0}, 0, 0.0)
    with pytest.raises(BusError, match="'w'.*'n'"):
        bus.write({"n": 1}, 0, 0.0, owner="w")
    with pytest.raises(BusError, match="'a'.*shape"):
        bus.write({"a": np.zeros(3)}, 0, 0.0)
    with pytest.raises(BusError, match="'n'.*not representable"):
        bus.write({"n": 300}, 0, 0.0)  # u1 would wrap silently otherwise
    with pytest.raises(BusError, match="'zz'"):
        bus.read(["b", "zz"])
    assert bus.read_one("n").seq == 0  # nothing half-applied


def test_unique_prefixes_and_cleanup_of_dead_runs():
    a, b = Bus.create(SCHEMA), Bus.create(SCHEMA)
    try:
        assert a.prefix != b.prefix
    finally:
        for x in (a, b):
            x.close()
            x.unlink()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    pid = int(dead.stdout)
    assert not pid_alive(pid)
    stale = Bus.create(SCHEMA, prefix=f"/phx.{pid}.abcdef01")
    stale.sem("go")
    stale.close()  # left behind, as after a crash of process `pid`
    names = leftovers(f"/phx.{pid}.abcdef01")
    assert len(names) == 4  # segment, lock, rec, go
    removed = clean_leftovers()
    assert set(names) <= set(removed)
    assert leftovers(f"/phx.{pid}.abcdef01") == []


@pytest.mark.parametrize("read", ["hammer-read", "hammer-read-copied"])
def test_no_torn_multifield_reads_across_processes(bus, read):
    """One writer and two readers hammer (a[64], b, c) with a == b, c == -b (``read_tick``
    ``copied``: the bytes copied under the lock, decoded after it)."""
    w = _helper("hammer-write", bus.prefix, "3.0")  # outlives the readers (start-up skew)
    readers = [_helper(read, bus.prefix, "2.0") for _ in range(2)]
    results = [tuple(map(int, r.communicate(timeout=30)[0].split())) for r in readers]
    writes = int(w.communicate(timeout=30)[0])
    for reads, torn, distinct in results:
        assert torn == 0, f"{torn} torn of {reads} reads"
        # really interleaved with the writer (bounds low: a loaded 2-core machine)
        assert reads > 200 and distinct > 50, (reads, distinct)
    assert writes > 1000


def test_the_torn_read_check_detects_unlocked_reads(bus):
    """Sanity check of the invariant test itself: without the lock, reads do tear."""
    w = _helper("hammer-write", bus.prefix, "2.0")
    r = _helper("hammer-read-nolock", bus.prefix, "1.5")
    w.communicate(timeout=30)
    reads, torn, _ = map(int, r.communicate(timeout=30)[0].split())
    assert torn > 0, f"{reads} unlocked reads and none torn: the check would be vacuous"


def test_lock_free_words_never_read_back_in_time(bus):
    """The watchdog reads a task's ``last_tick`` and the header's tick and state without
    the lock while the task and the clock write them: each word is one aligned store, so
    a reader sees the old value or the new one, never a transient 0 (struct.pack_into
    zeroes its bytes before it writes them: a 1-hour realtime run was stopped once by
    "task 'logger' not ticking: last run tick 0")."""
    w = _helper("words-write", bus.prefix, "3.0")
    r = _helper("words-read", bus.prefix, "2.5")
    reads, back = map(int, r.communicate(timeout=30)[0].split())
    writes = int(w.communicate(timeout=30)[0])
    assert writes > 10_000 and reads > 10_000, (writes, reads)
    assert back == 0, f"{back} of {reads} lock-free reads went back in time"


def test_recovers_lock_from_sigkilled_holder(bus):
    bus.write({"a": np.ones(64), "b": 1.0}, 1, 0.125)
    h = _helper("hold", bus.prefix)
    assert h.stdout.readline().strip() == "held"
    with pytest.raises(BusTimeout, match=str(h.pid)):  # live holder: a clear timeout
        bus.read(["b"])
    h.send_signal(signal.SIGKILL)
    h.wait(5)
    h.stdout.close()
    r = bus.read(["a", "b"])  # after lock_timeout the dead holder's lock is taken over
    assert r["b"].value == 1.0 and r["b"].valid
    assert not r["a"].valid  # it was mid-write when killed: marked, not trusted
    hdr = bus.header()
    assert hdr["recoveries"] == 1 and hdr["torn_repairs"] == 1 and hdr["lock_holder"] == 0
    bus.write({"a": np.zeros(64)}, 2, 0.25)
    assert bus.read_one("a").valid


def test_schema_refusals():
    with pytest.raises(ValueError, match="'x'.*twice"):
        Schema((Field("x", writer="w"), Field("x", writer="w")))
    with pytest.raises(ValueError, match="'y'.*no writer"):
        Field("y")
    with pytest.raises(ValueError, match="'z'.*dtype"):
        Field("z", "U8", writer="w")
    with pytest.raises(ValueError, match="'q'.*shape"):
        Field("q", shape=(0,), writer="w")


def test_stats_and_header_words_land_where_the_block_layout_says(bus):
    """The struct fast paths write the same bytes the numpy dtypes of the block read
    (signed, unsigned and float words; a wrong code would shift or truncate them)."""
    from firmware_sim.schema import HEADER_DTYPE, STATS_DTYPE

    st = bus.stats("w")
    words = {"pid": 2**40 + 3, "state": -2, "last_tick": -(2**33), "release_ns": 2**62 + 1,
             "gc_n": 2**63 + 5, "gc_max": 0.125, "missed_host": 7, "steal_missed": 1.5e-3}
    st.set(**words, msg="hello")
    off = bus.layout.stats_offs[bus.schema.roles.index("w")]
    block = np.frombuffer(bus._mm, STATS_DTYPE, 1, off)[0]
    assert {k: block[k].item() for k in words} == words
    assert {k: st.get(k) for k in words} == words and st.get("msg") == "hello"
    st.record(4, late=0.25, exec_s=0.5, missed=True, overruns=2)
    assert (block["late"][0], block["exec"][0], block["runs"], block["overruns"]) == \
        (0.25, 0.5, 1, 2)
    bus.begin_tick(2**35, 12.5, 2**61)
    bus.set_header(ticks_done=-1, state=3)
    h = np.frombuffer(bus._mm, HEADER_DTYPE, 1, 0)[0]
    assert (h["tick"], h["time"], h["release_ns"], h["step_ns"], h["ticks_done"]) == \
        (2**35, 12.5, 2**61, 2**61, -1)
    assert (bus.tick, bus.ticks_done, bus.state) == (2**35, -1, 3)
    assert bus.tick_info() == (2**35, 12.5, 2**61)
    del block, h
    with pytest.raises(BusError, match="'nope'"):
        bus.set_header(nope=1)


def test_stats_block_percentiles(bus):
    st = bus.stats("w")
    for i in range(100):
        st.record(i, late=i * 1e-4, exec_s=1e-3, missed=i == 50, overruns=0)
    s = st.summary()
    assert s["runs"] == 100 and s["missed"] == 1 and s["last_tick"] == 99
    assert s["late_p50_ms"] == pytest.approx(4.95, rel=1e-3)
    assert s["late_max_ms"] == pytest.approx(9.9, rel=1e-5)

"""Fuzzing every stream decoder of the ADV, TCM2 and aux devices.

Random bytes, garbage between frames, truncations, bit flips, duplicated frames and frames
interleaved with other protocols' traffic, fed in random chunk sizes.  Asserted: no
exception, termination, the exact byte-conservation invariant of drivers.codec
(bytes_total == bytes_ok + bytes_skipped + buffered), and which frames come back:

* checksummed decoders (ADV binary, TCM2, aux): exactly the intact frames, in order, and
  nothing else (TCM2 exception: a flip that turns a digit into ``$`` leaves a shorter word
  that passes the 8-bit XOR 1 time in 256; its fields are then the original's, checked);
  frames_ok and bytes_ok exact, frames_bad exact where the damage is controlled (binary:
  flipped frames plus the false ID/length pairs inside them, counted independently);
* ADV ASCII (no start marker, no checksum): every intact line whose predecessor ends in LF
  comes back; a damaged line may be lost or misread (at most one record per damage).

Short runs in the default suite, long ones behind ``-m slow``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from drivers import adv, aux, tcm2
from drivers.codec import StreamDecoder


@dataclass(frozen=True)
class Kind:
    name: str
    decoder: Callable[[], StreamDecoder[Any]]
    frame: Callable[[np.random.Generator], tuple[Any, bytes]]  # record as decoded, wire
    checksummed: bool
    special: bytes  # bytes that can start or end a frame
    protected_from: int  # offset from which a single bit flip always fails the frame


def _adv_sample(rng: np.random.Generator, rid: int | None = None) -> adv.AdvSample:
    rid = int(rng.choice(sorted(adv.RECORD_LENGTHS))) if rid is None else rid
    compass = rid in (adv.ID_COMPASS, adv.ID_ALL)
    tp = rid in (adv.ID_TEMP_PRESSURE, adv.ID_ALL)
    vel = tuple(float(v) for v in rng.integers(-32768, 32768, 3) * 1e-4)
    return adv.AdvSample(
        int(rng.integers(0, 65536)), vel,  # type: ignore[arg-type]
        tuple(int(v) for v in rng.integers(0, 256, 3)),  # type: ignore[arg-type]
        tuple(int(v) for v in rng.integers(0, 256, 3)), rid,  # type: ignore[arg-type]
        float(rng.integers(0, 3600)) / 10 if compass else None,
        float(rng.integers(-900, 901)) / 10 if compass else None,
        float(rng.integers(-1800, 1801)) / 10 if compass else None,
        float(rng.integers(-500, 4000)) / 100 if tp else None,
        int(rng.integers(0, 65536)) if tp else None)


def _adv_binary(rng: np.random.Generator) -> tuple[Any, bytes]:
    wire = adv.encode_binary(_adv_sample(rng))
    return adv.decode_binary(wire), wire


def _adv_ascii(rng: np.random.Generator) -> tuple[Any, bytes]:
    wire = adv.encode_ascii(_adv_sample(rng))
    return adv.decode_ascii(wire), wire


def _tcm2(rng: np.random.Generator) -> tuple[Any, bytes]:
    keep = rng.random(8) < 0.8
    vals: list[float | int | None] = [
        float(rng.integers(0, 3600)) / 10, float(rng.integers(-900, 901)) / 10,
        float(rng.integers(-1800, 1801)) / 10, *(float(v) / 100 for v in
                                                 rng.integers(-8000, 8001, 3)),
        float(rng.integers(-400, 850)) / 10, int(rng.integers(0, 8))]
    vals = [v if k else None for v, k in zip(vals, keep, strict=True)]
    if all(v is None for v in vals):
        vals[0] = 1.0
    wire = tcm2.encode(tcm2.Tcm2Word(*vals))  # type: ignore[arg-type]
    return tcm2.decode(wire), wire


def _aux(rng: np.random.Generator) -> tuple[Any, bytes]:
    k = int(rng.integers(0, 3))
    r: aux.AuxReading
    if k == 0:
        r = aux.DepthReading(float(rng.integers(-1000, 200000)) / 1000, bool(rng.random() < .9))
    elif k == 1:
        r = aux.LeakReading(bool(rng.random() < 0.5), int(rng.integers(0, 10)))
    else:
        r = aux.BatteryReading(float(rng.integers(0, 3000)) / 100)
    wire = aux.encode(r)
    return aux.decode(wire), wire


KINDS = [
    Kind("adv-binary", adv.AdvDecoder, _adv_binary, True, bytes(sorted(adv.RECORD_LENGTHS)), 2),
    Kind("adv-ascii", adv.AdvAsciiDecoder, _adv_ascii, False, b"\n", 0),
    Kind("tcm2", tcm2.Tcm2Decoder, _tcm2, True, b"$\n", 1),
    Kind("aux", aux.AuxDecoder, _aux, True, b"$\n", 1),
]
IDS = [k.name for k in KINDS]


def _feed(kind: Kind, stream: bytes, rng: np.random.Generator) -> tuple[list[Any], Any]:
    dec = kind.decoder()
    out: list[Any] = []
    pos = 0
    while pos < len(stream):
        # chunk sizes log-uniform in [1, 4096) bytes: single bytes up to many frames at once
        chunk = stream[pos:pos + int(np.exp(rng.uniform(0.0, np.log(4096.0))))]
        out += dec.feed(chunk)
        pos += len(chunk)
        st = dec.stats
        assert st.bytes_total == st.bytes_ok + st.bytes_skipped + dec.buffered == pos
    dec.flush()
    st = dec.stats
    assert dec.buffered == 0
    assert st.bytes_total == len(stream) == st.bytes_ok + st.bytes_skipped
    assert st.frames_ok == len(out)
    return out, st


def _garbage(rng: np.random.Generator, n: int, avoid: bytes = b"") -> bytes:
    g = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
    if avoid:
        g = bytes(b for b in g if b not in avoid)
    return g


def _is_subsequence(small: list[Any], big: list[Any]) -> bool:
    it = iter(big)
    return all(any(x == y for y in it) for x in small)


def _check(kind: Kind, pieces: list[tuple[bytes, Any]], rng: np.random.Generator,
           allow_extra: Callable[[Any], bool] | None = None) -> Any:
    """Feed pieces (wire, record or None for damage); assert the recovery rules."""
    stream = b"".join(p for p, _ in pieces)
    got, st = _feed(kind, stream, rng)
    if kind.checksummed:
        want = [r for _, r in pieces if r is not None]
        extra = [g for g in got if g not in want] if allow_extra else []
        assert all(allow_extra(e) for e in extra) if allow_extra else True
        assert [g for g in got if g not in extra] == want
        if not extra:
            assert st.bytes_ok == sum(len(p) for p, r in pieces if r is not None)
    else:
        want, damaged = [], 0
        prev_ok_end = True
        for p, r in pieces:
            if r is not None and prev_ok_end:
                want.append(r)
            elif r is not None or p:
                damaged += 1
            prev_ok_end = p.endswith(b"\n") if p else prev_ok_end
        assert _is_subsequence(want, got)
        assert len(got) <= len(want) + damaged
    return st


@pytest.mark.parametrize("kind", KINDS, ids=IDS)
def test_random_bytes_never_raise(kind: Kind) -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        _feed(kind, _garbage(rng, 2000), rng)


def _frames(kind: Kind, rng: np.random.Generator, n: int) -> list[tuple[Any, bytes]]:
    return [kind.frame(rng) for _ in range(n)]


def garbage_between(kind: Kind, seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    pieces: list[tuple[bytes, Any]] = []
    for rec, wire in _frames(kind, rng, n):
        pieces.append((_garbage(rng, int(rng.integers(0, 300))), None))
        pieces.append((wire, rec))
    _check(kind, pieces, rng)
    # garbage free of frame-start/-end bytes: nothing can look like a frame, counters exact
    pieces = []
    for rec, wire in _frames(kind, rng, n):
        pieces.append((_garbage(rng, int(rng.integers(0, 300)), kind.special + b"\r"), None))
        pieces.append((wire, rec))
    st = _check(kind, pieces, rng)
    if kind.checksummed:
        assert st.frames_bad == 0
        assert st.frames_ok == n
        assert st.bytes_skipped == sum(len(p) for p, r in pieces if r is None)


def truncations(kind: Kind, seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    pieces: list[tuple[bytes, Any]] = []
    for rec, wire in _frames(kind, rng, n):
        if rng.random() < 0.3:
            pieces.append((wire[:int(rng.integers(0, len(wire)))], None))
        else:
            pieces.append((wire, rec))
    _check(kind, pieces, rng)


def bit_flips(kind: Kind, seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    pieces: list[tuple[bytes, Any]] = []
    originals: list[Any] = []
    for rec, wire in _frames(kind, rng, n):
        if rng.random() < 0.3:
            b = bytearray(wire)
            i = int(rng.integers(0, len(b)))
            b[i] ^= 1 << int(rng.integers(0, 8))
            pieces.append((bytes(b), None))
            originals.append(rec)
        else:
            pieces.append((wire, rec))

    def sub_word(x: Any) -> bool:  # TCM2: a '$' made by the flip inside a word
        return isinstance(x, tcm2.Tcm2Word) and any(
            all(getattr(x, f) is None or getattr(x, f) == getattr(o, f)
                for f in tcm2.FIELD_NAMES) for o in originals)

    _check(kind, pieces, rng, sub_word if kind.name == "tcm2" else None)


def bit_flips_counted(kind: Kind, seed: int, n: int) -> None:
    """Flips inside the protected part that make no frame-start/-end byte: each flipped frame
    is exactly one bad frame."""
    rng = np.random.default_rng(seed)
    pieces: list[tuple[bytes, Any]] = []
    flipped = 0
    for rec, wire in _frames(kind, rng, n):
        b = bytearray(wire)
        if rng.random() < 0.3:
            end = len(b) - (2 if b.endswith(b"\r\n") else 0)
            for _ in range(20):
                i = int(rng.integers(kind.protected_from, end))
                v = b[i] ^ (1 << int(rng.integers(0, 8)))
                if v not in kind.special + b"\r" + b"*":
                    b[i] = v
                    break
            if b != bytearray(wire):
                flipped += 1
                pieces.append((bytes(b), None))
                continue
        pieces.append((wire, rec))
    st = _check(kind, pieces, rng)
    assert st.frames_bad == flipped + _false_headers_inside_bad(kind, pieces)
    assert st.frames_ok == n - flipped


def _false_headers_inside_bad(kind: Kind, pieces: list[tuple[bytes, Any]]) -> int:
    """Binary resync restarts one byte after a bad frame's start, so an ID + matching length
    byte pair inside a bad frame is one more (bad) candidate; lines are dropped whole."""
    if kind.name != "adv-binary":
        return 0
    stream = b"".join(p for p, _ in pieces)
    count, a = 0, 0
    for p, r in pieces:
        if r is None:
            for i in range(a + 1, a + len(p)):
                n = adv.RECORD_LENGTHS.get(stream[i])
                if n and i + 1 < len(stream) and stream[i + 1] == n and i + n <= len(stream):
                    count += 1
        a += len(p)
    return count


def duplicates(kind: Kind, seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    pieces: list[tuple[bytes, Any]] = []
    for rec, wire in _frames(kind, rng, n):
        for _ in range(int(rng.integers(1, 4))):
            pieces.append((wire, rec))
    st = _check(kind, pieces, rng)
    assert st.frames_ok == len(pieces) and st.bytes_skipped == 0 and st.frames_bad == 0


def interleaved(kind: Kind, seed: int, n: int) -> None:
    """Frames of the other protocols and command replies between this decoder's frames."""
    rng = np.random.default_rng(seed)
    others = [k for k in KINDS if k.name != kind.name]
    replies = [b"OK\r\n", b":\r\n", b":E002\r\n", b"ERROR: Invalid Command\r\n>", b"sp=8\r\n"]
    pieces: list[tuple[bytes, Any]] = []
    for rec, wire in _frames(kind, rng, n):
        for _ in range(int(rng.integers(0, 3))):
            if rng.random() < 0.3:
                pieces.append((replies[int(rng.integers(0, len(replies)))], None))
            else:
                pieces.append((others[int(rng.integers(0, len(others)))].frame(rng)[1], None))
        pieces.append((wire, rec))
    _check(kind, pieces, rng)


SCENARIOS = [garbage_between, truncations, bit_flips, bit_flips_counted, duplicates,
             interleaved]


@pytest.mark.parametrize("scenario", SCENARIOS, ids=[s.__name__ for s in SCENARIOS])
@pytest.mark.parametrize("kind", KINDS, ids=IDS)
def test_fuzz_short(kind: Kind, scenario: Callable[[Kind, int, int], None]) -> None:
    if scenario is bit_flips_counted and not kind.checksummed:
        pytest.skip("ADV ASCII has no checksum: a flipped digit is a different valid line")
    for seed in range(3):
        scenario(kind, seed, 150)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS, ids=[s.__name__ for s in SCENARIOS])
@pytest.mark.parametrize("kind", KINDS, ids=IDS)
def test_fuzz_long(kind: Kind, scenario: Callable[[Kind, int, int], None]) -> None:
    if scenario is bit_flips_counted and not kind.checksummed:
        pytest.skip("ADV ASCII has no checksum")
    for seed in range(100, 140):
        scenario(kind, seed, 2000)


def test_every_frame_after_garbage_in_one_chunk() -> None:
    """Garbage longer than a line, then good frames, all in a single feed() call."""
    rng = np.random.default_rng(7)
    for kind in KINDS:
        frames = _frames(kind, rng, 5)
        dec = kind.decoder()
        got = dec.feed(b"x" * 500 + b"".join(w for _, w in frames))
        want = [r for r, _ in frames]
        assert got == (want if kind.checksummed else want[1:]), kind.name

"""Fuzzing the DVL stream decoders (PD0, PD4/PD5, PD6): random garbage, truncations, bit
flips, duplicated and interleaved frames, fed in random chunks. Nothing may raise or hang;
every good frame is recovered in order; the counters are exact where the input fixes them.

Short run in the default suite; ``-m slow`` runs many more seeds."""

from __future__ import annotations

import numpy as np
import pytest

from drivers import pd0, pd4, pd6
from drivers.dvl import WorkhorseNavigator
from drivers.truth import InstrumentTruth

SHORT_SEEDS = range(4)
LONG_SEEDS = range(4, 200)

#: kind -> (decoder factory, decode one frame, format setting, byte that starts a frame)
KINDS = {
    "pd0": (pd0.Pd0Decoder, pd0.decode, "PD0", 0x7F),
    "pd4": (pd4.Pd4Decoder, pd4.decode, "PD4", 0x7D),
    "pd5": (pd4.Pd4Decoder, pd4.decode, "PD5", 0x7D),
    "pd6": (pd6.Pd6Decoder, lambda f: pd6.parse_line(f.rstrip(b"\r\n")), "PD6", ord(":")),
}


def random_truth(rng: np.random.Generator, t: float) -> InstrumentTruth:
    return InstrumentTruth(
        t=t, ground_velocity_body=rng.normal(0, 1.0, 3),
        altitude_m=float(rng.choice([rng.uniform(0.1, 0.3), rng.uniform(0.3, 30),
                                     rng.uniform(30, 60)], p=[0.1, 0.8, 0.1])),
        depth_m=float(rng.uniform(0, 100)), heading_deg=float(rng.uniform(0, 360)),
        pitch_deg=float(rng.normal(0, 5)), roll_deg=float(rng.normal(0, 5)),
        temperature_c=float(rng.uniform(-2, 30)))


def frames_of(kind: str, n: int, rng: np.random.Generator) -> list[bytes]:
    """n frames from the emulator (PD6: its lines, each a frame), random truths."""
    dev = WorkhorseNavigator({"output_format": KINDS[kind][2]}, rng)
    out: list[bytes] = []
    t = 0.0
    while len(out) < n:
        t += 0.5
        dev.set_truth(random_truth(rng, t))
        frame = dev._ping(t)
        out += [ln + b"\r\n" for ln in frame.split(b"\r\n") if ln] if kind == "pd6" else [frame]
    return out[:n]


def garbage(rng: np.random.Generator, n: int, avoid: int | None) -> bytes:
    g = rng.integers(0, 256, n, dtype=np.uint8)
    if avoid is not None:
        g[g == avoid] = (avoid + 1) % 256
    return g.tobytes()


def feed_chunked(dec, stream: bytes, rng: np.random.Generator) -> list:
    out = []
    pos = 0
    while pos < len(stream):
        n = int(rng.choice([1, int(rng.integers(1, 40)), int(rng.integers(40, 600))]))
        out += dec.feed(stream[pos:pos + n])
        pos += n
    st = dec.stats
    assert st.bytes_total == len(stream)
    assert st.bytes_total == st.bytes_ok + st.bytes_skipped + dec.buffered
    return out


def check_garbage_exact(kind: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    make, parse, _, sync = KINDS[kind]
    frames = frames_of(kind, 30, rng)
    gaps = [garbage(rng, int(rng.integers(0, 300)), sync) for _ in frames]
    stream = b"".join(g + f for g, f in zip(gaps, frames, strict=True))
    dec = make()
    out = feed_chunked(dec, stream, rng)
    assert out == [parse(f) for f in frames]
    assert dec.stats.frames_ok == len(frames) and dec.stats.frames_bad == 0
    assert dec.stats.bytes_skipped == sum(map(len, gaps))
    assert dec.stats.bytes_ok == sum(map(len, frames)) and dec.buffered == 0


def check_any_garbage(kind: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    make, parse, _, _ = KINDS[kind]
    frames = frames_of(kind, 30, rng)
    gaps = [garbage(rng, int(rng.integers(0, 500)), None) for _ in frames]
    # garbage containing sync bytes may begin a false frame candidate; a trailing good frame
    # and more garbage make sure every candidate is resolved before the stream ends
    stream = b"".join(g + f for g, f in zip(gaps, frames, strict=True))
    dec = make()
    out = feed_chunked(dec, stream, rng)
    assert out == [parse(f) for f in frames]
    assert dec.stats.bytes_ok == sum(map(len, frames))


def check_truncations(kind: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    make, parse, _, _ = KINDS[kind]
    frames = frames_of(kind, 40, rng)
    header = 8 if kind == "pd0" else 4
    stream, kept, truncated = b"", [], []
    for i, f in enumerate(frames):
        if i % 3 == 1:  # truncated, at least a header left (PD6: cut before its CR LF)
            k = int(rng.integers(header, len(f) - 2 if kind == "pd6" else len(f)))
            stream += f[:k]
            truncated.append(k)
        else:
            stream += f
            kept.append(f)
    dec = make()
    out = feed_chunked(dec, stream, rng)
    assert out == [parse(f) for f in kept]
    if kind == "pd6":
        # a cut line runs into the next one, whose ':' restarts the frame: skipped, not bad
        assert dec.stats.frames_bad == 0 and dec.stats.bytes_skipped == sum(truncated)
    else:
        # each cut frame is a candidate whose checksum fails once the bytes after it arrive
        assert dec.stats.frames_bad == len(truncated)
        assert dec.stats.bytes_skipped == sum(truncated)
    assert dec.stats.bytes_ok == sum(map(len, kept))


def check_bit_flips(kind: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    make, parse, _, _ = KINDS[kind]
    frames = frames_of(kind, 40, rng)
    header = 8 if kind == "pd0" else 4
    stream, flipped, payload_flips = b"", set(), 0
    for i, f in enumerate(frames):
        if rng.random() < 0.3:
            b = bytearray(f)
            j = int(rng.integers(0, len(b) - (2 if kind == "pd6" else 0)))
            b[j] ^= 1 << int(rng.integers(0, 8))
            f = bytes(b)
            flipped.add(i)
            payload_flips += j >= header
        stream += f
    dec = make()
    out = feed_chunked(dec, stream, rng)
    expected = [parse(f) for i, f in enumerate(frames) if i not in flipped]
    if kind == "pd6":
        # no checksum: a flipped digit can still be a valid line; the others all survive
        it = iter(out)
        assert all(any(e == o for o in it) for e in expected)
        assert len(out) <= len(frames)
    else:
        assert out == expected
        assert payload_flips <= dec.stats.frames_bad <= len(flipped)


def check_duplicated_interleaved(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pools = {k: frames_of(k, 15, rng) for k in ("pd0", "pd4", "pd6")}
    items: list[tuple[str, bytes]] = []
    for k, fs in pools.items():
        for f in fs:
            items += [(k, f)] * int(rng.choice([1, 1, 2, 3]))  # duplicates
    rng.shuffle(items)  # interleave the three formats
    stream = b"".join(f for _, f in items)
    for k in ("pd0", "pd4", "pd6"):
        make, parse, _, _ = KINDS[k]
        dec = make()
        out = feed_chunked(dec, stream, rng)
        assert out == [parse(f) for kk, f in items if kk == k], k
        if k != "pd6":  # PD6 sees ':' and LF bytes inside binary frames as bad lines
            assert dec.stats.frames_bad == 0


CHECKS = [check_garbage_exact, check_any_garbage, check_truncations, check_bit_flips]


@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__)
@pytest.mark.parametrize("seed", SHORT_SEEDS)
def test_fuzz_short(check, kind, seed):
    check(kind, seed)


@pytest.mark.parametrize("seed", SHORT_SEEDS)
def test_duplicated_and_interleaved_short(seed):
    check_duplicated_interleaved(seed)


@pytest.mark.parametrize("kind", list(KINDS))
def test_pure_noise_never_raises(kind):
    rng = np.random.default_rng(99)
    dec = KINDS[kind][0]()
    data = rng.integers(0, 256, 200_000, dtype=np.uint8).tobytes()
    feed_chunked(dec, data, rng)
    dec.flush()
    assert dec.buffered == 0 and dec.stats.bytes_skipped == len(data) - dec.stats.bytes_ok


@pytest.mark.slow
@pytest.mark.parametrize("kind", list(KINDS))
@pytest.mark.parametrize("check", CHECKS, ids=lambda c: c.__name__)
def test_fuzz_long(check, kind):
    for seed in LONG_SEEDS:
        check(kind, seed)


@pytest.mark.slow
def test_duplicated_and_interleaved_long():
    for seed in LONG_SEEDS:
        check_duplicated_interleaved(seed)

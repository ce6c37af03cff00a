"""``phoenix-hil devices serve|capture``: the instrument emulators on virtual serial ports.

``serve`` starts every emulator of :mod:`drivers.catalog` on its own pty, fed by the
scripted truth (:class:`drivers.truth.ScriptedTruth`) until the plant publishes one, prints
each device's slave path and runs until Ctrl-C (or ``--duration``).

``capture DEVICE --format FMT --duration S --out DIR`` records DIR/<device>.<fmt>, the exact
bytes the device put on the wire, and DIR/truth.csv, one row per frame: time, frame index,
byte offset and size in the capture file, the true values (InstrumentTruth fields) and the
values the frame encodes after noise and quantisation (``enc_*``, NaN for bad markers). By
default the device runs on simulated time (deterministic, as fast as it computes);
``--realtime`` runs it on a pty at its baud rate and records what a pyserial client read.

Config file (TOML): optional ``seed = N``; a ``[truth]`` table of ScriptedTruth fields; one
table per device name with its settings, e.g. ``[dvl]`` ``tp_s = 0.25``.
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
import tomllib
from collections.abc import Mapping
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np

from hil.cli import UsageError, positive_float


def _load_config(path: Path | None) -> dict[str, Any]:
    if path is None:
        return {}
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise UsageError(f"--config: no such file {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"--config: {path}: {exc}") from None


def _truth(cfg: Mapping[str, Any]):
    from drivers.truth import ScriptedTruth

    table = dict(cfg.get("truth", {}))
    known = {f.name for f in fields(ScriptedTruth)}
    bad = sorted(set(table) - known)
    if bad:
        raise UsageError(f"--config: [truth] unknown key(s) {', '.join(bad)}; "
                         f"known: {', '.join(sorted(known))}")
    if "current_body" in table:
        table["current_body"] = tuple(table["current_body"])
    return ScriptedTruth(**table)


def _device(name: str, cfg: Mapping[str, Any], overrides: Mapping[str, Any],
            rng: np.random.Generator):
    from drivers.catalog import emulator_class

    cls = emulator_class(name)
    settings = {**dict(cfg.get(name, {})), **overrides}
    try:
        return cls(settings, rng)
    except ValueError as exc:
        raise UsageError(f"--config: [{name}] {exc}") from None


def _seed(args: argparse.Namespace, cfg: Mapping[str, Any]) -> int:
    return int(args.seed if args.seed is not None else cfg.get("seed", 0))


# -- serve ----------------------------------------------------------------------------------

def serve(args: argparse.Namespace) -> int:
    from drivers.catalog import emulators
    from drivers.pty import DeviceRunner, PtyPort

    cfg = _load_config(args.config)
    table = emulators()
    names = args.only or list(table)
    unknown = [n for n in names if n not in table]
    if unknown:
        raise UsageError(f"--only: unknown device(s) {', '.join(unknown)}; "
                         f"known: {', '.join(table)}")
    for key in cfg:
        if key not in ("seed", "truth") and key not in table:
            raise UsageError(f"--config: unknown table [{key}]; devices: {', '.join(table)}")
    truth = _truth(cfg)
    seeds = np.random.SeedSequence(_seed(args, cfg)).spawn(len(names))
    ports: list[PtyPort] = []
    runners: list[DeviceRunner] = []
    try:
        for name, ss in zip(names, seeds, strict=True):
            dev = _device(name, cfg, {}, np.random.default_rng(ss))
            port = PtyPort()
            ports.append(port)
            runners.append(DeviceRunner(dev, port, truth=truth).start())
            print(f"{name:8s} {port.path:14s} {dev.baud} {dev.settings['framing']}", flush=True)
        print("serving; Ctrl-C stops", flush=True)
        t_end = math.inf if args.duration is None else time.monotonic() + args.duration
        while time.monotonic() < t_end:
            time.sleep(min(0.2, max(0.0, t_end - time.monotonic())))
            for r in runners:
                if r.error is not None:
                    print(f"{r.device.name}: stopped: {r.error!r}", file=sys.stderr)
                    return 1
    except KeyboardInterrupt:
        pass
    finally:
        for r in runners:
            r.stop()
        for p in ports:
            p.close()
    for r in runners:
        s = r.stats
        print(f"{r.device.name:8s} frames {r.device.frames} bytes out {s.bytes_out} "
              f"in {s.bytes_in} overrun {s.bytes_overrun}")
    return 0


# -- capture --------------------------------------------------------------------------------

def _capture_simulated(dev, truth, duration: float) -> bytes:
    """Run the device on simulated time, polling exactly at its frame times."""
    out = bytearray()
    t = 0.0
    dev.set_truth(truth(t))
    out += dev.poll(t)  # starts the schedule
    while True:
        nxt = dev.next_event_time()
        if nxt is None or nxt > duration:
            break
        t = nxt
        dev.set_truth(truth(t))
        out += dev.poll(t)
    return bytes(out)


def _capture_realtime(dev, truth, duration: float) -> bytes:
    """Run the device on a pty at its baud rate and read the bytes as a client."""
    from drivers.pty import DeviceRunner, PtyPort
    from drivers.serial_link import open_serial

    got = bytearray()
    with PtyPort() as port:
        client = open_serial(port.path, dev.baud, dev.settings["framing"], timeout=0.05)
        try:
            with DeviceRunner(dev, port, truth=truth) as runner:
                while runner.now() < duration:
                    got += client.read(4096)
                runner.stop_pinging()  # no frame after the duration, while the line drains
                # let the last frame finish crossing the line
                drain_end = time.monotonic() + 0.2 + runner.writer.queued * \
                    dev.bits_per_byte / dev.baud
                while time.monotonic() < drain_end:
                    got += client.read(4096)
        finally:
            client.close()
    return bytes(got)


def capture(args: argparse.Namespace) -> int:
    from drivers.catalog import emulator_class

    cfg = _load_config(args.config)
    try:
        cls = emulator_class(args.device)
    except ValueError as exc:
        raise UsageError(f"DEVICE: {exc}") from None
    formats = dict(cls.FORMATS) or {"raw": {}}
    fmt = args.format.lower()
    if fmt not in formats:
        raise UsageError(f"--format: {args.device} writes {', '.join(formats)}; "
                         f"got {args.format!r}")
    truth = _truth(cfg)
    dev = _device(args.device, cfg, {**formats[fmt], "start_mode": "pinging"},
                  np.random.default_rng(_seed(args, cfg)))
    data = (_capture_realtime if args.realtime else _capture_simulated)(dev, truth,
                                                                       args.duration)
    frames = dev.pop_emitted()
    args.out.mkdir(parents=True, exist_ok=True)
    wire = args.out / f"{args.device}.{fmt}"
    wire.write_bytes(data)
    write_truth_csv(args.out / "truth.csv", frames)
    print(f"{wire}: {len(data)} bytes, {len(frames)} frames; {args.out / 'truth.csv'}")
    if args.realtime and sum(f.nbytes for f in frames) != len(data):
        print(f"note: {sum(f.nbytes for f in frames)} bytes emitted, {len(data)} read "
              "(a frame still on the line or dropped at the end)", file=sys.stderr)
    return 0


def write_truth_csv(path: Path, frames) -> None:
    """truth.csv: t, index, offset, nbytes, InstrumentTruth fields, enc_* fields."""
    enc_keys: list[str] = []
    for f in frames:
        for k in f.encoded:
            if k not in enc_keys:
                enc_keys.append(k)
    truth_keys = list(frames[0].truth.as_row()) if frames else ["t"]
    header = ["t", "index", "offset", "nbytes"] + [f"true_{k}" for k in truth_keys if k != "t"] \
        + [f"enc_{k}" for k in enc_keys]
    offset = 0
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for f in frames:
            row = f.truth.as_row()
            w.writerow([repr(f.t), f.index, offset, f.nbytes]
                       + [repr(row[k]) for k in truth_keys if k != "t"]
                       + [repr(float(f.encoded.get(k, math.nan))) for k in enc_keys])
            offset += f.nbytes


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("devices", help="instrument emulators on virtual serial ports",
                       description=__doc__.split("\n\n")[0])
    dsub = p.add_subparsers(dest="devices_command", metavar="ACTION")
    dsub.required = True

    s = dsub.add_parser("serve", help="start every emulator on a pty and print the paths")
    s.add_argument("--config", type=Path, metavar="F", help="TOML settings (see module doc)")
    s.add_argument("--only", nargs="+", metavar="DEVICE", help="start only these devices")
    s.add_argument("--seed", type=int, help="noise seed (default: config 'seed' or 0)")
    s.add_argument("--duration", type=positive_float("--duration"), metavar="S",
                   help="stop after S seconds (default: run until Ctrl-C)")
    s.set_defaults(handler=serve)

    c = dsub.add_parser("capture", help="record one device's wire bytes and truth.csv")
    c.add_argument("device", metavar="DEVICE", help="device name (dvl, adv, tcm2, ...)")
    c.add_argument("--format", required=True, metavar="FMT", help="output format, e.g. pd0")
    c.add_argument("--duration", required=True, type=positive_float("--duration"),
                   metavar="S", help="seconds of device time to record")
    c.add_argument("--out", required=True, type=Path, metavar="DIR", help="output directory")
    c.add_argument("--config", type=Path, metavar="F", help="TOML settings (see module doc)")
    c.add_argument("--seed", type=int, help="noise seed (default: config 'seed' or 0)")
    c.add_argument("--realtime", action="store_true",
                   help="run on a pty at the baud rate and record what a client reads")
    c.set_defaults(handler=capture)

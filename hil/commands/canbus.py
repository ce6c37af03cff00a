"""``phoenix-hil can dump``: live CAN frames decoded with the motor DBC (drivers/motor.dbc).

Opens the bus given by ``--can INTERFACE:CHANNEL[,key=value...]`` (python-can's own
configuration, :func:`drivers.motor_can.parse_can_spec`; default: CAN over Zenoh on
``phoenix/<vehicle>/can/motor`` of the plant at ``--plant``) and prints one line per frame::

    12.625  0x181 MOTOR_STATUS_PORT  ShaftSpeed=3.214 Current=1.52 CmdCounter=100 ...

(time s since the dump started, id, DBC message name, signals; a frame the DBC does not
know is printed as ``? data=HEX``). Stops after ``--count`` frames or ``--duration`` s
(either, or Ctrl-C), then prints a summary line ``frames N by message {...}``; ``--json``
writes the summary. Exit 2 for a bad or unopenable bus, named.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from drivers.zenoh_config import LOOPBACK_ENDPOINT
from hil.cli import UsageError, add_json_argument, positive_float, positive_int, write_json


def decode_line(db: Any, msg: Any, t: float) -> tuple[str, str]:
    """(message name or '?', the printed line) of one frame."""
    try:
        m = db.get_message_by_frame_id(msg.arbitration_id)
    except KeyError:
        return "?", f"{t:9.3f}  0x{msg.arbitration_id:03X} ?  data={bytes(msg.data).hex()}"
    try:
        sig = m.decode(bytes(msg.data), decode_choices=False)
    except Exception as exc:  # a frame too short for its DBC layout
        return m.name, f"{t:9.3f}  0x{msg.arbitration_id:03X} {m.name}  undecodable ({exc})"
    text = " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                    for k, v in sig.items())
    return m.name, f"{t:9.3f}  0x{msg.arbitration_id:03X} {m.name}  {text}"


def dump(args: argparse.Namespace) -> int:
    from drivers.motor_can import CanSpecError, MotorCodec, open_can_spec
    from plant.server import plant_keys

    cfg = args.can or {"interface": "zenoh", "channel": plant_keys(args.vehicle).can_motor,
                       "connect": [args.plant]}
    try:
        bus = open_can_spec(cfg)
    except CanSpecError as exc:
        raise UsageError(str(exc)) from None
    db = MotorCodec().db
    counts: dict[str, int] = {}
    n = 0
    t0 = time.monotonic()
    end = None if args.duration is None else t0 + args.duration
    try:
        while args.count is None or n < args.count:
            left = None if end is None else end - time.monotonic()
            if left is not None and left <= 0:
                break
            msg = bus.recv(0.25 if left is None else min(0.25, left))
            if msg is None:
                continue
            name, line = decode_line(db, msg, time.monotonic() - t0)
            counts[name] = counts.get(name, 0) + 1
            n += 1
            print(line, flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        bus.shutdown()
    summary = {"frames": n, "by_message": counts, "seconds": time.monotonic() - t0,
               "bus": cfg}
    print(f"frames {n} by message {counts}", flush=True)
    write_json(summary, args.json)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    from hil.commands.plant import CAN_HELP, can_spec

    p = sub.add_parser("can", help="the motor CAN bus live, decoded with drivers/motor.dbc",
                       description="CAN tools on the motor bus (the DBC drivers/motor.dbc is "
                       "the contract).")
    s = p.add_subparsers(dest="can_command", metavar="ACTION")
    s.required = True
    d = s.add_parser("dump", help="print live frames decoded with the DBC",
                     description="Print every frame on the bus decoded with drivers/motor.dbc "
                     "until --count frames or --duration seconds (or Ctrl-C).")
    d.add_argument("--can", type=can_spec, metavar="INTERFACE:CHANNEL",
                   help="the bus: " + CAN_HELP.split(" as ", 1)[1].replace(
                       "of the plant's own session", "of the plant at --plant"))
    d.add_argument("--plant", default=LOOPBACK_ENDPOINT, metavar="ENDPOINT",
                   help=f"default bus only: the plant's zenoh endpoint (default "
                   f"{LOOPBACK_ENDPOINT})")
    d.add_argument("--vehicle", default="phoenix", metavar="NAME",
                   help="default bus only: the plant's vehicle name (default phoenix)")
    d.add_argument("--count", type=positive_int("--count"), metavar="N",
                   help="stop after N frames")
    d.add_argument("--duration", type=positive_float("--duration"), metavar="S",
                   help="stop after S seconds")
    add_json_argument(d)
    d.set_defaults(handler=dump)

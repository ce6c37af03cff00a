"""The single command-line entry point, ``phoenix-hil``.

Conventions shared by every sub-command (helpers below keep them uniform):

* a scenario is given as a positional ``NAME|PATH`` or ``--scenario NAME|PATH``;
* ``--json FILE`` writes the run's summary as JSON;
* usage errors (unknown option values, impossible numbers) exit with code 2 and a
  message naming the option; failures of the run itself exit 1.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import pkgutil
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import hil.commands


class UsageError(Exception):
    """A bad command-line value; reported with exit code 2. The message names the option."""


def add_scenario_argument(parser: argparse.ArgumentParser, default: str | None = None) -> None:
    """Add the positional ``SCENARIO`` and its ``--scenario`` alias (same destination)."""
    parser.add_argument(
        "scenario_pos",
        nargs="?",
        metavar="SCENARIO",
        help="built-in scenario name or path to a scenario TOML file"
        + (f" (default: {default})" if default else ""),
    )
    parser.add_argument(
        "--scenario",
        dest="scenario_opt",
        metavar="NAME|PATH",
        help="same as the positional SCENARIO",
    )
    parser.set_defaults(scenario_default=default)


def scenario_argument(args: argparse.Namespace) -> str | None:
    """The scenario the user named (positional or ``--scenario``), or the default."""
    pos, opt = getattr(args, "scenario_pos", None), getattr(args, "scenario_opt", None)
    if pos and opt and pos != opt:
        raise UsageError(f"scenario given twice: positional {pos!r} and --scenario {opt!r}")
    return pos or opt or getattr(args, "scenario_default", None)


def add_json_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--json FILE`` (write the summary as JSON)."""
    parser.add_argument(
        "--json", metavar="FILE", type=Path, help="write the summary as JSON to FILE"
    )


def add_cpu_hold_argument(parser: argparse.ArgumentParser, who: str) -> None:
    """Add ``--no-cpu-hold``: ``who`` (the run, the plant) then leaves the CPUs' idle
    policy alone instead of holding their wake-up latency at 0 us
    (:class:`firmware_sim.rt.CpuLatencyHold`)."""
    parser.add_argument(
        "--no-cpu-hold", action="store_true",
        help=f"leave the CPUs' idle policy alone (by default {who} holds their wake-up "
        "latency at 0 us through /dev/cpu_dma_latency, where permitted: idle CPUs poll "
        "instead of halting, a woken process starts at once, and a polling CPU draws more "
        "power)")


def _jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays and non-finite floats into plain JSON values."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "tolist"):
        return _jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json(summary: dict[str, Any], path: Path | None) -> None:
    """Write ``summary`` to ``path`` (if given) as pretty, key-sorted JSON."""
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_jsonable(summary), indent=2, sort_keys=True) + "\n")


def bounded_number(option: str, text: str, kind: type = float, minimum: float = 0.0,
                   strict: bool = True) -> float:
    """``text`` as a finite ``kind`` (float or int) above ``minimum`` (``>`` if ``strict``,
    else ``>=``); ValueError naming ``option`` otherwise. The one check behind every
    numeric option parser here and in :mod:`hil.commands`."""
    try:
        value = kind(text)
    except ValueError:
        noun = "an integer" if kind is int else "a number"
        raise ValueError(f"{option} must be {noun}, got {text!r}") from None
    if not math.isfinite(value) or (value <= minimum if strict else value < minimum):
        raise ValueError(f"{option} must be {'>' if strict else '>='} {minimum:g}, got {text!r}")
    return value


def _argparse_type(option: str, kind: type, minimum: float, strict: bool
                   ) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        try:
            return bounded_number(option, text, kind, minimum, strict)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parse


def positive_float(option: str) -> Callable[[str], float]:
    """argparse ``type=`` factory: a finite float > 0, else an error naming ``option``."""
    return _argparse_type(option, float, 0.0, strict=True)


def nonneg_float(option: str) -> Callable[[str], float]:
    """argparse ``type=`` factory: a finite float >= 0, else an error naming ``option``."""
    return _argparse_type(option, float, 0.0, strict=False)


def nonneg_int(option: str) -> Callable[[str], int]:
    """argparse ``type=`` factory: an integer >= 0, else an error naming ``option``."""
    return _argparse_type(option, int, 0, strict=False)


def positive_int(option: str) -> Callable[[str], int]:
    """argparse ``type=`` factory: an integer >= 1, else an error naming ``option``."""
    return _argparse_type(option, int, 1, strict=False)


def positive_float_list(text: str, option: str) -> list[float]:
    """``"10,25,50"`` -> [10.0, 25.0, 50.0]; UsageError naming ``option`` unless every
    value is a finite number > 0."""
    try:
        return [bounded_number(option, part) for part in text.split(",")]
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def build_parser() -> argparse.ArgumentParser:
    """The full parser, with every sub-command module in :mod:`hil.commands` registered."""
    parser = argparse.ArgumentParser(
        prog="phoenix-hil",
        description=(
            "Emulator of the NPS Phoenix AUV's station-keeping firmware (Disturbance "
            "Compensation Controller) in the loop with a simulated vehicle in waves."
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for info in sorted(pkgutil.iter_modules(hil.commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"hil.commands.{info.name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse, dispatch, map :class:`UsageError` to exit code 2 (and a closed
    stdout pipe to a quiet exit 141).

    While a command runs, SIGINT raises KeyboardInterrupt even if the process inherited it
    ignored (a shell without job control starts background commands so; Python then
    leaves it ignored): ``devices serve`` or ``canbus`` started in the background of a
    script still stop cleanly on Ctrl-C or ``kill -INT PID``. Restored afterwards; only in
    the main thread (signal handlers live there)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    main_thread = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.default_int_handler) if main_thread else None
    try:
        code = int(args.handler(args) or 0)
        if sys.stdout is not None:  # a closed pipe shows here, not in the interpreter's exit
            sys.stdout.flush()
        return code
    except UsageError as exc:
        parser.exit(2, f"phoenix-hil {args.command}: error: {exc}\n")
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout's reader left (``phoenix-hil log info X | head``):
        # nothing more can be said there; stop quietly, as a shell filter would
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())  # the interpreter's own flush at exit too
            os.close(devnull)
        except (OSError, ValueError):  # a stdout with no descriptor (in-process callers)
            pass
        return 141  # 128 + SIGPIPE, the shell's code for a writer cut off by its pipe
    finally:
        if old is not None:
            signal.signal(signal.SIGINT, old)


if __name__ == "__main__":
    # Run through the imported module so that handlers raising ``hil.cli.UsageError``
    # raise the class this ``main`` catches (``__main__`` would hold a second copy).
    from hil import cli as _cli

    sys.exit(_cli.main())

"""The MCAP logger's own cost per tick, this tree's against a baseline tree's, side by side.

    python bench/bench_logger.py [--log RUN.mcap] [--baseline TREE] [--ticks N] [--rounds R]

Feeds the same bus samples (every field of every tick of a run's log: the Phoenix bus of
``phoenix-hil run``, 66 fields) to ``McapLogger.iterate`` in this process, with no
executive around it, and prints per logger the CPU time per tick (process time, the best
and the median of R rounds, the rounds of the two loggers interleaved so that both see the
same machine load) and the bytes per tick of the file it wrote, then the ratios. The bus
read that hands the logger its samples (firmware_sim.task) is not included: this is the
logger's encoding and writing, which the full-stack ``bench_hil.py`` shows as the logger
process's CPU beside it.

``--log``: a run's MCAP log, read with this tree's reader or else the baseline's (default:
run ``phoenix-hil run --duration 60`` first, in a temporary directory). ``--baseline``: a
checkout of another phoenix-hil, e.g. ``git worktree add --detach ../base main``; its
``firmware_sim/logger.py`` is loaded beside this one (the rest of its tree is not used).
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType, SimpleNamespace

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from firmware_sim import logger as this_logger  # noqa: E402
from firmware_sim.bus import Sample  # noqa: E402
from firmware_sim.schema import Schema  # noqa: E402
from firmware_sim.task import Tick  # noqa: E402


def load_baseline(tree: Path) -> ModuleType:
    path = tree / "firmware_sim" / "logger.py"
    if not path.is_file():
        sys.exit(f"bench_logger: --baseline: no {path}")
    spec = importlib.util.spec_from_file_location("baseline_logger", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def bus_schema(mod: ModuleType, log: Path) -> Schema:
    from mcap.records import Metadata

    for rec in mod.iter_records(log):
        if isinstance(rec, Metadata) and rec.name == mod.METADATA_NAME:
            return Schema.from_json(rec.metadata["schema"])
    sys.exit(f"bench_logger: {log}: no {mod.METADATA_NAME} metadata")


def samples(log: Path, readers: list[ModuleType], ticks: int) -> tuple[Schema, list[dict]]:
    """The bus schema and per tick {field: Sample} of ``log``, read by the first of
    ``readers`` that reads its format."""
    errors = []
    for mod in readers:
        try:
            contents = mod.read_log(log)
        except ValueError as exc:
            errors.append(str(exc))
            continue
        schema = bus_schema(mod, log)
        by = schema.by_name()
        out = []
        for row in contents.ticks[:ticks]:
            d = {}
            for n, m in row.items():
                f = by[n]
                v = m["value"]
                v = (np.asarray(v, dtype=f.dtype) if f.shape
                     else float("nan") if v is None else v)
                d[n] = Sample(v, m["seq"], m["tick"],
                              float("nan") if m["stamp"] is None else m["stamp"], m["valid"])
            out.append(d)
        return schema, out
    sys.exit(f"bench_logger: {log}: no reader reads it: {errors}")


def one_round(mod: ModuleType, schema: Schema, rows: list[dict], out: Path) -> tuple[float, int]:
    """(CPU s per tick, file bytes) of logging ``rows`` with ``mod.McapLogger``."""
    lg = mod.McapLogger(str(out))
    lg.bus, lg.name = SimpleNamespace(schema=schema), "logger"
    lg.setup()
    period = 0.125
    c0 = time.process_time()
    for k, row in enumerate(rows):
        lg.iterate(Tick(k, k * period, period, 0), row)
    c1 = time.process_time()
    lg.teardown()
    return (c1 - c0) / len(rows), out.stat().st_size


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--log", type=Path, help="a run's MCAP log (default: a 60 s run first)")
    p.add_argument("--baseline", type=Path, help="another phoenix-hil tree to compare with")
    p.add_argument("--ticks", type=int, default=2400, help="ticks per round (2400)")
    p.add_argument("--rounds", type=int, default=5, help="rounds per logger (5)")
    a = p.parse_args()
    base = load_baseline(a.baseline) if a.baseline else None
    with tempfile.TemporaryDirectory(prefix="bench-logger-") as tmp:
        tmp_p = Path(tmp)
        log = a.log
        if log is None:
            run = subprocess.run([sys.executable, "-c", "import sys; from hil.cli import main; "
                                  "sys.exit(main())", "run", "--duration", "60", "--no-plot",
                                  "--quiet", "--out", str(tmp_p / "run")], cwd=ROOT)
            if run.returncode:
                sys.exit(f"bench_logger: the 60 s run failed (exit {run.returncode})")
            log = tmp_p / "run" / "run.mcap"
        schema, rows = samples(log, [this_logger] + ([base] if base else []), a.ticks)
        if not rows:
            sys.exit(f"bench_logger: {log}: no complete tick")
        loggers = {"this": this_logger, **({"baseline": base} if base else {})}
        cpu: dict[str, list[float]] = {k: [] for k in loggers}
        size: dict[str, int] = {}
        for _ in range(a.rounds):
            for k, mod in loggers.items():
                c, n = one_round(mod, schema, rows, tmp_p / f"{k}.mcap")
                cpu[k].append(c)
                size[k] = n
    print(f"logger cost per tick: {len(rows)} ticks x {len(schema.fields)} fields of {log}, "
          f"{a.rounds} rounds, load average {' '.join(f'{x:.2f}' for x in _loadavg())}")
    print(f"{'logger':10s} {'CPU best ms':>12s} {'CPU median ms':>14s} {'bytes/tick':>11s}")
    for k in loggers:
        print(f"{k:10s} {1e3 * min(cpu[k]):12.3f} {1e3 * statistics.median(cpu[k]):14.3f} "
              f"{size[k] / len(rows):11.1f}")
    if base:
        print(f"ratio baseline/this: CPU {min(cpu['baseline']) / min(cpu['this']):.2f}x (best), "
              f"{statistics.median(cpu['baseline']) / statistics.median(cpu['this']):.2f}x "
              f"(median); size {size['baseline'] / size['this']:.2f}x")
    return 0


def _loadavg() -> tuple[float, float, float]:
    import os

    return os.getloadavg()


if __name__ == "__main__":
    sys.exit(main())

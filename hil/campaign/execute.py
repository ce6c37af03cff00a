"""Running a campaign on Dask: the campaign folder, submission, collection, Ctrl-C.

The folder (``--out``) holds ``campaign.json`` (the id of the invocation running now: the
``PHOENIX_CAMPAIGN`` mark of its processes, and its pid), ``done/<run_id>.json`` - one
record per finished run (its row plus wall time and host), written atomically as each run
comes back - and the table, aggregate and plots. A rerun of the same spec skips every run
with a record, so an interrupted campaign resumes where it stopped. Without a scheduler address a
:class:`distributed.LocalCluster` of worker *processes* (one thread each: a run owns
processes, and a worker thread waits on one run at a time) on 127.0.0.1 is started, sized
to the cores; with one, the client joins that cluster and the workers need nothing but the
project installed. Each run is one task (:func:`hil.campaign.task.execute`), submitted
with its run id as key.

Ctrl-C (SIGINT) or SIGTERM: pending runs are cancelled, :func:`hil.campaign.task.reap`
runs on every worker and here (the run process groups: SIGINT, then SIGKILL; their bus
names unlinked), the cluster closes, and the command exits 130. Runs already recorded stay
recorded.
"""

from __future__ import annotations

import json
import logging
import os
import secrets
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hil.campaign import task
from hil.campaign.spec import Run, Spec
from hil.campaign.table import failed_row

DONE = "done"


def done_records(out: Path) -> dict[str, dict[str, Any]]:
    """run_id -> record of the runs finished in campaign folder ``out``."""
    d = out / DONE
    recs = {}
    for p in sorted(d.glob("*.json")) if d.is_dir() else []:
        try:
            recs[p.stem] = json.loads(p.read_text())
        except ValueError:  # a torn record (cannot happen with the rename; be safe)
            continue
    return recs


def _record(out: Path, row: dict[str, Any]) -> None:
    d = out / DONE
    d.mkdir(parents=True, exist_ok=True)
    tmp = d / f".{row['run_id']}.tmp"
    tmp.write_text(json.dumps(row, sort_keys=True))
    os.replace(tmp, d / f"{row['run_id']}.json")


def _cluster(workers: int | None, scheduler: str | None):
    """(client, cluster or None): a LocalCluster of processes, or a client of ``scheduler``."""
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="10s"), None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address="127.0.0.1:0",
                           silence_logs=logging.ERROR, worker_dashboard_address=None)
    return Client(cluster), cluster


class _Stop(Exception):
    """SIGTERM while the campaign runs (handled like Ctrl-C)."""


def run(spec: Spec, out: Path, workers: int | None = None, scheduler: str | None = None,
        say: Callable[[str], None] | None = None) -> tuple[list[dict[str, Any]], dict]:
    """Run the spec's unfinished runs; returns (every row of the spec, info). ``info``:
    campaign id, runs skipped (already recorded), run, workers, wall s, processes left
    behind on the workers afterwards. KeyboardInterrupt after the clean-up on Ctrl-C."""
    say = say or (lambda s: print(s, file=sys.stderr, flush=True))
    out.mkdir(parents=True, exist_ok=True)
    cid = f"{spec.name}-{os.getpid()}-{secrets.token_hex(4)}"
    (out / "campaign.json").write_text(json.dumps(
        {"campaign_id": cid, "pid": os.getpid(), "spec": spec.source, "runs": len(spec.runs)},
        indent=1))
    have = done_records(out)
    todo = [r for r in spec.runs if r.run_id not in have]
    info: dict[str, Any] = {"campaign_id": cid, "skipped": len(spec.runs) - len(todo),
                            "ran": len(todo), "workers": 0, "wall_s": 0.0, "left_behind": []}
    if info["skipped"]:
        say(f"campaign {spec.name}: {info['skipped']} run(s) already recorded in {out}, "
            f"skipped")
    t0 = time.monotonic()
    if todo:
        _run_todo(todo, out, cid, workers, scheduler, say, info)
    info["wall_s"] = time.monotonic() - t0
    have = done_records(out)
    rows = []
    for r in spec.runs:
        rec = dict(have[r.run_id])
        rec["index"] = r.index
        rows.append(rec)
    return rows, info


def _run_todo(todo: list[Run], out: Path, cid: str, workers: int | None,
              scheduler: str | None, say: Callable[[str], None], info: dict) -> None:
    from distributed import as_completed

    def on_term(signum: int, frame: object) -> None:
        raise _Stop()

    old = signal.signal(signal.SIGTERM, on_term)
    client = cluster = None
    futures = []
    try:
        client, cluster = _cluster(workers, scheduler)
        info["workers"] = len(client.scheduler_info()["workers"])
        say(f"campaign: {len(todo)} run(s) on {info['workers']} worker(s) "
            f"({scheduler or 'local cluster'}); records in {out / DONE}")
        by_key = {}
        for r in todo:
            f = client.submit(task.execute, r, cid, key=f"run-{r.run_id}", pure=False)
            futures.append(f)
            by_key[f.key] = r
        n = 0
        for f in as_completed(futures):
            r = by_key[f.key]
            try:
                row = f.result()
            except Exception as exc:  # a lost worker, an unpicklable result: a failed row
                row = failed_row(r, f"worker error: {type(exc).__name__}: {exc}", "")
            _record(out, row)
            n += 1
            verdict = {True: "pass", False: "FAIL", None: "gap"}[row["passed"]]
            say(f"campaign: {n}/{len(todo)} {r.cell} seed {r.seed}: {row['status']} "
                f"{verdict}" + (f" ({row['reason'][:80]})" if row.get("reason") else ""))
        info["left_behind"] = sorted(p for ps in client.run(task.marked, cid).values()
                                     for p in ps)
    except BaseException as exc:  # Ctrl-C, SIGTERM, or anything else: leave nothing running
        stop = isinstance(exc, KeyboardInterrupt | _Stop)
        say("campaign: " + ("interrupted" if stop else f"{type(exc).__name__}: {exc}")
            + " - stopping the runs on every worker")
        _shutdown(client, futures, cid)
        client = cluster = None
        if stop:
            raise KeyboardInterrupt from None
        raise
    finally:
        signal.signal(signal.SIGTERM, old)
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def _shutdown(client: Any, futures: list, cid: str) -> None:
    """Cancel, reap on every worker and here, close: nothing of the campaign survives."""
    cluster = getattr(client, "cluster", None) if client is not None else None
    if client is not None:
        try:
            client.cancel(futures)
            client.run(task.reap, cid)
        except Exception as exc:  # a dead worker cannot answer; the local reap follows
            print(f"campaign: reap on the workers: {exc}", file=sys.stderr)
    task.reap(cid)
    if client is not None:
        client.close()
    if cluster is not None:
        cluster.close()

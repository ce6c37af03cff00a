"""One campaign run on a worker: a ``phoenix-hil`` child in its own session -> a table row.

The run is a child process (``phoenix-hil run|drills|sim|sweep``) started in a new session
(its process group holds the plant, the device bridge and the executive it starts), in a
fresh temporary folder (its MCAP log, summary), with ``PHOENIX_CAMPAIGN=<campaign id>`` in
its environment, which every descendant inherits: :func:`reap` finds them by it. Each run
owns what it opens - a free loopback port for its plant's Zenoh listener (the sessions
connect only there, scouting off, so equal key names of concurrent runs never meet), its
own ptys (openpty) and its bus names (``/phx.<runner pid>.<random>``). The child dies with
the worker thread that started it (PR_SET_PDEATHSIG -> SIGINT, the runner's clean stop).

A run over its timeout is stopped (SIGINT to the group, then SIGKILL after a grace) and
its shared-memory names unlinked; a crash, a timeout or an unreadable result is a failed
row with the reason and the tail of stderr - never an exception out of :func:`execute`.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from hil.campaign.spec import Run

ENV_KEY = "PHOENIX_CAMPAIGN"
STDERR_TAIL_LINES = 20
GRACE_S = 15.0
"""s a stopped run has to shut down cleanly (SIGINT) before SIGKILL."""
_CHILD = ("import signal, sys; from firmware_sim import rt; "
          "rt.die_with_parent(signal.SIGINT); from hil.cli import main; "
          "sys.exit(main(sys.argv[1:]))")


def argv(run: Run, out: Path, python: str = sys.executable) -> list[str]:
    """The child's command line for ``run`` writing into ``out`` (summary: out/result.json)."""
    res = str(out / "result.json")
    sets = [a for k, v in sorted(run.grid.items()) for a in ("--set", f"{k}={_lit(v)}")]
    base = [python, "-c", _CHILD]
    if run.kind == "drill":
        return base + ["drills", run.drill, "--seed", str(run.seed), "--json", res]
    if run.kind == "study":
        cmd = [run.command, run.scenario, "--seed", str(run.seed), "--duration",
               repr(run.duration_s), "--settle", repr(run.settle_s), "--json", res]
        if run.command == "sweep":
            cmd.append("--quiet")
        return base + cmd + sets + list(run.args)
    fault = ["--fault", run.fault_arg()] if run.fault else []
    common = ["--duration", repr(run.duration_s), "--settle", repr(run.settle_s),
              "--seed", str(run.seed), "--json", res, *sets, *fault]
    # its own key names: even a stray link between two runs' Zenoh sessions (a port
    # reused between free_tcp_port and the plant's listen) could not cross their data
    return base + ["run", run.scenario, f"--{run.mode}", "--out", str(out / "run"),
                   "--no-plot", "--quiet", "--vehicle", f"phx-{run.run_id}", *common]


def _lit(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def _group(pgid: int) -> list[int]:
    """PIDs whose process group is ``pgid`` (Linux /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
            except OSError:
                continue
            fields = stat[stat.rindex(")") + 2:].split()
            if fields[0] != "Z" and int(fields[2]) == pgid:
                out.append(int(d))
    return out


def marked(campaign_id: str) -> list[int]:
    """Live processes (this user's) whose environment carries this campaign's mark."""
    want = f"{ENV_KEY}={campaign_id}".encode()
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit() and int(d) != os.getpid():
            try:
                env = Path(f"/proc/{d}/environ").read_bytes()
                state = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()[0]
            except OSError:
                continue
            if want in env.split(b"\0") and state != "Z":
                out.append(int(d))
    return out


def unlink_bus_names(pids: list[int]) -> list[str]:
    """Unlink the shared-memory names (firmware_sim.bus: ``phx.<pid>.*``) created by
    ``pids``; returns what was removed."""
    from firmware_sim import bus

    removed = []
    for e in bus.leftovers():
        m = bus._PREFIX_RE.match(e)
        if m and int(m.group(2)) in pids:
            bus.unlink_all("/" + m.group(1))
            removed.append(e)
    return removed


def stop_group(pgid: int, grace_s: float = GRACE_S) -> list[int]:
    """SIGINT the process group ``pgid`` (the runner stops its stack cleanly), SIGKILL what
    is left after ``grace_s``; unlink the bus names of its members. Returns the members."""
    members = _group(pgid)
    for sig, wait in ((signal.SIGINT, grace_s), (signal.SIGKILL, 5.0)):
        try:
            os.killpg(pgid, sig)
        except ProcessLookupError:
            break
        end = time.monotonic() + wait
        while time.monotonic() < end and _group(pgid):
            time.sleep(0.1)
        if not _group(pgid):
            break
    unlink_bus_names(members)
    return members


def reap(campaign_id: str, grace_s: float = GRACE_S) -> dict[str, Any]:
    """Stop every process of ``campaign_id`` on this host (group by group: SIGINT, then
    SIGKILL) and unlink their bus names. Run on each worker (Client.run) and locally on
    Ctrl-C. Returns {pids, removed}."""
    pids = marked(campaign_id)
    leaders = sorted({os.getpgid(p) for p in pids if _alive(p)})
    for g in leaders:
        try:
            os.killpg(g, signal.SIGINT)
        except ProcessLookupError:
            pass
    end = time.monotonic() + grace_s
    while time.monotonic() < end and marked(campaign_id):
        time.sleep(0.1)
    for p in marked(campaign_id):
        try:
            os.kill(p, signal.SIGKILL)
        except ProcessLookupError:
            pass
    removed = unlink_bus_names(pids)
    return {"pids": pids, "removed": removed}


def _alive(pid: int) -> bool:
    try:
        os.getpgid(pid)
        return True
    except ProcessLookupError:
        return False


def _tail(path: Path, n: int = STDERR_TAIL_LINES) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""


def _owned(pids_json: Path) -> dict[str, Any]:
    """What the run owned (its pids.json: processes, bus prefix), for the done record: the
    evidence that it left nothing behind (``_pids``, ``_bus_prefix``; empty without one)."""
    try:
        info = json.loads(pids_json.read_text())
    except (OSError, ValueError):
        return {"_pids": [], "_bus_prefix": None}
    pids = [info.get("runner"), info.get("plant"), info.get("bridge"),
            *(info.get("executive") or {}).values()]
    return {"_pids": [int(p) for p in pids if p], "_bus_prefix": info.get("bus_prefix")}


def execute(run: Run, campaign_id: str, python: str = sys.executable) -> dict[str, Any]:
    """Run ``run`` to its row (:func:`hil.campaign.table.row`); never raises for the
    run's own failures. Adds ``_wall_s`` and ``_host`` (not table columns)."""
    from hil.campaign.table import failed_row, refused_row, row

    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="phx-campaign-") as tmp:
        out = Path(tmp)
        err_path = out / "stderr.txt"
        env = {**os.environ, ENV_KEY: campaign_id, "PYTHONUNBUFFERED": "1"}
        with open(err_path, "wb") as err:
            proc = subprocess.Popen(argv(run, out, python), cwd=tmp, env=env,
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                    stderr=err, start_new_session=True)
            try:
                code: int | None = proc.wait(timeout=run.timeout_s)
                reason = None
            except subprocess.TimeoutExpired:
                stop_group(proc.pid)
                code = proc.wait()
                reason = f"timeout after {run.timeout_s:g} s"
            except BaseException:  # the worker is going down: leave nothing behind
                stop_group(proc.pid)
                raise
            if code is not None and reason is None:
                left = _group(proc.pid)
                if left:  # a crashed runner leaves its children: they go with it
                    stop_group(proc.pid)
                    reason = f"exit {code}, {len(left)} process(es) left behind"
        result = out / "result.json"
        stderr = _tail(err_path)
        if reason is None:
            try:
                data = json.loads(result.read_text())
            except (OSError, ValueError):
                data = None
            if run.kind == "study" and run.command == "sweep" and data is not None:
                data = {"sweep": data}  # the points: no single sigma_x or DRR
            if data is None:
                reason = f"crashed: exit {code}, no result" if code else "no result written"
        if run.expect and run.expect.get("refused") and not (reason or "").startswith("timeout"):
            r = refused_row(run, code, stderr)
        elif reason is not None:
            r = failed_row(run, reason, stderr)
        else:
            r = row(run, data, code, out / "run" / "run.mcap", stderr)
        r.update(_owned(out / "run" / "pids.json"))
    r["_wall_s"] = time.monotonic() - t0
    r["_host"] = os.uname().nodename
    if isinstance(r.get("sigma_x_m"), float) and math.isnan(r["sigma_x_m"]):
        r["sigma_x_m"] = None
    return r

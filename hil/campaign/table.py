"""The campaign table: a row per run (parameters, checks, summary metrics), Parquet + CSV,
the printed aggregate and the two plots.

Columns (:data:`COLUMNS`): run index and id, cell, run kind, scenario, fault kind /
target / params (JSON), seed, onset_s (s), grid point (JSON), status (ok | failed |
timeout | crashed), expectation (text, ``gap`` without one), passed (None for a gap),
checks (JSON list of expectation / measured / pass), sigma_x_m (truth position std after
settling, m), drr (disturbance rejection ratio), detect_latency_s (s from the onset to the
monitor's first report, of the expected cause where one is expected), first_event
(cause/action), exit_code, exit_reason, reason (why a failed row failed), stderr_tail,
commands_digest (sha256 of every tick's commands: equal digests = bit-equal runs). Wall
times and hosts are not columns (they depend on the machine): they stay in the done
records. Rows are sorted by run index, so a table depends on the spec and seeds only.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hil.campaign import expect as ex
from hil.campaign.spec import Run

COLUMNS = ("index", "run_id", "cell", "kind", "scenario", "fault_kind", "fault_target",
           "fault_params", "seed", "onset_s", "grid", "status", "expectation", "passed",
           "checks", "sigma_x_m", "drr", "detect_latency_s", "first_event", "exit_code",
           "exit_reason", "reason", "stderr_tail", "commands_digest")


def _base(run: Run) -> dict[str, Any]:
    f = run.fault or {}
    params = {k: v for k, v in f.items() if k not in ("kind", "target", "start_s")}
    return {"index": run.index, "run_id": run.run_id, "cell": run.cell, "kind": run.kind,
            "scenario": run.scenario, "fault_kind": f.get("kind"),
            "fault_target": f.get("target"), "fault_params": json.dumps(params, sort_keys=True),
            "seed": run.seed, "onset_s": run.onset_s,
            "grid": json.dumps(run.grid, sort_keys=True),
            "expectation": ex.describe(run.expect) if run.kind == "cell" else run.kind}


def _f(v: Any) -> float | None:
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else float(v)


def failed_row(run: Run, reason: str, stderr: str) -> dict[str, Any]:
    """The row of a run that crashed, timed out or wrote no result."""
    status = "timeout" if reason.startswith("timeout") else "crashed"
    return {**dict.fromkeys(COLUMNS), **_base(run), "status": status, "passed": False,
            "checks": "[]", "reason": reason, "stderr_tail": stderr}


def refused_row(run: Run, code: int | None, stderr: str) -> dict[str, Any]:
    """The row of a cell expecting its run to be refused (``expect.refused``)."""
    cs = ex.judge_refused(run.fault["target"], code, stderr)
    ok = all(c.passed for c in cs)
    return {**dict.fromkeys(COLUMNS), **_base(run), "status": "ok" if ok else "failed",
            "passed": ok, "checks": json.dumps([c.as_dict() for c in cs]), "exit_code": code,
            "stderr_tail": stderr, "reason": None if ok else cs[0].expectation}


def row(run: Run, data: dict[str, Any], code: int | None, log: Path, stderr: str
        ) -> dict[str, Any]:
    """The row of a run that produced its result ``data`` (the child's --json)."""
    out = {**dict.fromkeys(COLUMNS), **_base(run), "exit_code": code}
    if run.kind == "drill":
        d = data["drills"][0]
        checks = d["checks"]
        passed = bool(d["passed"])
        m = d.get("measured", {})
        out.update(sigma_x_m=_f(m.get("position_std_m")), drr=_f(m.get("drr")))
        events = d.get("safety_events") or []
        det = ex.first_detection(events, 0.0)
    elif run.kind == "study":
        checks = [{"expectation": "study ran (exit 0)", "measured": float(code or 0),
                   "passed": code == 0, "unit": "", "detail": ""}]
        passed = code == 0
        out.update(sigma_x_m=_f(data.get("position_std_m")), drr=_f(data.get("drr")))
        det = None
    else:
        out.update(sigma_x_m=_f(data.get("position_std_m")), drr=_f(data.get("drr")),
                   exit_reason=data.get("exit_reason"),
                   commands_digest=data.get("commands_digest"))
        events = data.get("safety_events") or []
        want = (run.expect or {}).get("cause") or (run.expect or {}).get("abort")
        det = ex.first_detection(events, run.onset_s or 0.0,
                                 want if want not in (None, "stop") else None)
        if run.expect is None:
            checks, passed, lat = [], None, det["t"] - run.onset_s if det else math.nan
        else:
            cs, lat = ex.judge(run.expect, data, run.onset_s or 0.0, log)
            checks = [c.as_dict() for c in cs]
            passed = all(c.passed for c in cs)
        out["detect_latency_s"] = _f(lat)
    if run.kind != "cell" and det is not None:
        out["detect_latency_s"] = _f(det["t"] - (run.onset_s or 0.0))
    if det is not None:
        out["first_event"] = f"{det['cause']}/{det['action']}"
    failed = passed is False
    out.update(status="failed" if failed else "ok", passed=passed,
               checks=json.dumps(checks, default=_json_nan),
               stderr_tail=stderr if failed else "")
    if failed and not out.get("reason"):
        bad = [c["expectation"] for c in checks if not c["passed"]]
        out["reason"] = "; ".join(bad)[:500]
    return out


def _json_nan(v: Any) -> Any:
    return None


def clean(r: dict[str, Any]) -> dict[str, Any]:
    """A row with only the table's columns (wall time and host dropped)."""
    return {k: r.get(k) for k in COLUMNS}


def write(rows: Sequence[dict[str, Any]], out: Path, name: str) -> tuple[Path, Path]:
    """``out/<name>.parquet`` and ``out/<name>.csv`` of the rows (sorted by index)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    schema = pa.schema([
        ("index", pa.int64()), ("run_id", pa.string()), ("cell", pa.string()),
        ("kind", pa.string()), ("scenario", pa.string()), ("fault_kind", pa.string()),
        ("fault_target", pa.string()), ("fault_params", pa.string()), ("seed", pa.int64()),
        ("onset_s", pa.float64()), ("grid", pa.string()), ("status", pa.string()),
        ("expectation", pa.string()), ("passed", pa.bool_()), ("checks", pa.string()),
        ("sigma_x_m", pa.float64()), ("drr", pa.float64()),
        ("detect_latency_s", pa.float64()), ("first_event", pa.string()),
        ("exit_code", pa.int64()), ("exit_reason", pa.string()), ("reason", pa.string()),
        ("stderr_tail", pa.string()), ("commands_digest", pa.string())])
    table = pa.Table.from_pylist([clean(r) for r in sorted(rows, key=lambda r: r["index"])],
                                 schema=schema)
    out.mkdir(parents=True, exist_ok=True)
    pq_path, csv_path = out / f"{name}.parquet", out / f"{name}.csv"
    pq.write_table(table, pq_path)
    pacsv.write_csv(table, csv_path)
    return pq_path, csv_path


def _dist(v: Sequence[float]) -> str:
    a = np.asarray([x for x in v if x is not None and math.isfinite(x)], float)
    if not a.size:
        return "n=0"
    p5, p50, p95 = np.percentile(a, [5, 50, 95])
    return f"n={a.size} median {p50:.4g} p5 {p5:.4g} p95 {p95:.4g} max {a.max():.4g}"


def pass_table(rows: Sequence[dict[str, Any]]) -> list[tuple[str, str, str, str, str]]:
    """(cell, expectation, passed/runs or 'gap', median detection latency, the monitor's
    first reports after the onset) per cell, in the spec's order."""
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in sorted(rows, key=lambda r: r["index"]):
        by[r["cell"]].append(r)
    out = []
    for cell, rs in by.items():
        judged = [r for r in rs if r["passed"] is not None]
        crashed = sum(r["status"] in ("timeout", "crashed") for r in rs)
        if not judged:
            rate = f"gap ({len(rs)} run{'s' if len(rs) > 1 else ''})"
        else:
            rate = f"{sum(bool(r['passed']) for r in judged)}/{len(judged)}"
            if crashed:
                rate += f" ({crashed} crashed/timed out)"
        lats = [r["detect_latency_s"] for r in rs if r["detect_latency_s"] is not None]
        lat = f"{np.median(lats):.3g}" if lats else "-"
        seen = sorted({r["first_event"] for r in rs if r["first_event"]})
        out.append((cell, rs[0]["expectation"], rate, lat, ", ".join(seen) or "none"))
    return out


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The pass table as Markdown (cell | expectation | passed/runs or gap | median
    detection latency s), for a README."""
    out = ["| cell (kind:target) | expectation | pass | latency s | first report |",
           "|---|---|---|---|---|"]
    out += [f"| `{c}` | {e} | {r} | {lat} | {f} |" for c, e, r, lat, f in pass_table(rows)]
    return "\n".join(out) + "\n"


def aggregate(rows: Sequence[dict[str, Any]]) -> str:
    """The printed summary: pass table per fault and device, then distributions."""
    lines = [f"{'cell (fault:target)':30s} {'expectation':36s} {'pass':>14s} {'lat s':>6s} "
             f"first report"]
    lines.append("-" * (len(lines[0]) + 10))
    for cell, exp, rate, lat, first in pass_table(rows):
        lines.append(f"{cell[:30]:30s} {exp[:36]:36s} {rate:>14s} {lat:>6s} {first}")
    judged = [r for r in rows if r["passed"] is not None]
    gaps = len({r["cell"] for r in rows if r["passed"] is None})
    lines.append(f"\n{sum(bool(r['passed']) for r in judged)} of {len(judged)} judged runs "
                 f"passed; {gaps} cell(s) without an expectation (gaps); "
                 f"{sum(r['status'] in ('timeout', 'crashed') for r in rows)} crashed or "
                 f"timed out")
    lines.append(f"sigma_x (m):           {_dist([r['sigma_x_m'] for r in rows])}")
    lines.append(f"DRR:                   {_dist([r['drr'] for r in rows])}")
    lines.append(f"detection latency (s): {_dist([r['detect_latency_s'] for r in rows])}")
    return "\n".join(lines)


def plot(rows: Sequence[dict[str, Any]], out: Path, name: str) -> list[Path]:
    """``<name>-latency.png`` (detection latency per fault kind, one box per kind) and
    ``<name>-sigma-onset.png`` (sigma_x against onset time, a marker per fault kind)."""
    from hil.plots import plt, save_figure

    cells = [r for r in rows if r["kind"] == "cell"]
    paths = []
    by: dict[str, list[float]] = defaultdict(list)
    for r in cells:
        if r["detect_latency_s"] is not None:
            by[r["fault_kind"]].append(r["detect_latency_s"])
    fig, ax = plt.subplots(figsize=(9, 4.5))
    kinds = sorted(by)
    if kinds:
        ax.boxplot([by[k] for k in kinds], showfliers=True)
        ax.set_xticks(range(1, len(kinds) + 1), kinds, rotation=30, ha="right")
    ax.set_ylabel("detection latency (s after onset)")
    ax.set_title(f"{name}: safety-monitor detection latency per fault kind")
    paths.append(save_figure(fig, out / f"{name}-latency.png"))
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for k in sorted({r["fault_kind"] for r in cells}):
        pts = [(r["onset_s"], r["sigma_x_m"]) for r in cells
               if r["fault_kind"] == k and r["sigma_x_m"] is not None]
        if pts:
            x, y = zip(*pts, strict=True)
            ax.plot(x, y, "o", label=k, alpha=0.7)
    ax.set_xlabel("fault onset (s)")
    ax.set_ylabel("sigma_x (m)")
    ax.set_yscale("log")
    ax.set_title(f"{name}: position std against onset time")
    if cells:
        ax.legend(fontsize=7, ncol=3)
    paths.append(save_figure(fig, out / f"{name}-sigma-onset.png"))
    return paths

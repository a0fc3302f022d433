"""Sweeps of closed-loop runs on Ray: a list of specs, or a sampled Monte Carlo design, run as
Ray tasks on the local machine (the default) or a cluster (``address="auto"`` or
``"ray://host:10001"``), streamed back as they finish, collected into one table.

A run's result depends only on its spec (every random draw is seeded by it), never on the
worker or the order: a sweep gives exactly the numbers of the same runs done one after the
other. A run that raises (a bad spec) or diverges is a row with that status; a worker that
dies is retried by Ray (``max_retries``) and, if it keeps dying, reported as such; the sweep
always finishes with every other row.
"""

from __future__ import annotations

import csv
import json
import sys
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence

from ._rac import monte_carlo_design_json, monte_carlo_json, run_json

#: The columns of a sweep's table, after the spec's own.
SUMMARY_COLUMNS = (
    "rms_mm",
    "max_mm",
    "max_deg",
    "saturated_pct",
    "peak_after_mm",
    "hf_torque_ratio",
    "diverged_s",
)
SPEC_COLUMNS = ("controller", "preset", "period", "seed", "payload", "noise")
#: "Bounded", as in ``cargo xtask verify``'s robustness report: the tool error stays within
#: this (mm) and the run does not diverge.
BOUND_MM = 5.0


def monte_carlo_design(**overrides: Any) -> Dict[str, Any]:
    """The robustness study's Monte Carlo design (``rac_experiment::MonteCarlo``) as a dict:
    ``uncertainty`` (mass, com, inertia, friction), ``payload``, ``noise``, ``overlap``,
    ``t_hit`` (ranges), ``duration``, ``period``; keyword arguments replace fields."""
    design = json.loads(monte_carlo_design_json(None))
    for k, v in overrides.items():
        if k not in design:
            raise ValueError(f"unknown design field `{k}` (known: {', '.join(design)})")
        design[k] = v
    return json.loads(monte_carlo_design_json(json.dumps(design)))


def monte_carlo(
    draws: int,
    seed: int = 1,
    controllers: Sequence[str] = ("ra_physical", "pd_gravity", "computed_torque"),
    design: Optional[Dict[str, Any]] = None,
) -> List[Dict[str, Any]]:
    """``draws`` seeded draws of ``design`` (default :func:`monte_carlo_design`), each run by
    every controller of ``controllers``: the specs, draw by draw, the same as
    ``cargo xtask verify``'s robustness scenario samples."""
    d = design if design is not None else monte_carlo_design()
    return json.loads(monte_carlo_json(json.dumps(d), int(draws), int(seed), list(controllers)))


def _row(index: int, spec: Dict[str, Any], status: str, result: Optional[Dict[str, Any]]) -> Dict[str, Any]:
    row: Dict[str, Any] = {"index": index}
    for k in SPEC_COLUMNS:
        row[k] = spec.get(k)
    row["status"] = status
    summary = (result or {}).get("summary", {})
    for k in SUMMARY_COLUMNS:
        row[k] = summary.get(k)
    return row


def _status(result: Dict[str, Any]) -> str:
    d = result["summary"].get("diverged_s")
    return "ok" if d is None else f"diverged at {d:.4g} s"


def run_sequential(specs: Iterable[Dict[str, Any]]) -> List[Dict[str, Any]]:
    """The rows of :func:`sweep`, computed one after the other in this process (no Ray)."""
    rows = []
    for i, spec in enumerate(specs):
        try:
            text, _ = run_json(json.dumps(spec))
        except ValueError as e:
            rows.append(_row(i, spec, f"error: {e}", None))
            continue
        result = json.loads(text)
        rows.append(_row(i, spec, _status(result), result))
    return rows


def sweep(
    specs: Sequence[Dict[str, Any]],
    address: Optional[str] = None,
    max_retries: int = 2,
    progress: bool = True,
    num_cpus: Optional[int] = None,
    task: Optional[Callable[[str], str]] = None,
) -> List[Dict[str, Any]]:
    """Runs ``specs`` as Ray tasks and returns one row per spec, in spec order.

    ``address``: ``None`` starts (or joins) a local Ray; ``"auto"`` or ``"ray://…"`` a
    cluster. Each row has the spec's ``controller, preset, period, seed, payload, noise``, a
    ``status`` (``ok``, ``diverged at … s``, ``error: …`` for a run that raised, ``worker
    died: …`` when Ray gave up on a task after ``max_retries``), and the summary's
    ``rms_mm, max_mm, max_deg, saturated_pct, peak_after_mm, hf_torque_ratio, diverged_s``.
    With ``progress`` a line per finished run goes to stderr. ``task`` replaces the function
    a worker applies to a spec's JSON text (default: rac's run, returning the result's JSON
    text), for instrumenting the runs or injecting faults; it must be picklable.
    """
    import ray  # optional dependency: `pip install ray`

    if not ray.is_initialized():
        ray.init(
            address=address,
            num_cpus=num_cpus,
            include_dashboard=False,
            log_to_driver=False,
            ignore_reinit_error=True,
        )

    @ray.remote(max_retries=max_retries)
    def run_one(spec_text: str) -> str:
        if task is not None:
            return task(spec_text)
        from rac._rac import run_json as run_remote

        text, _ = run_remote(spec_text)
        return text

    pending = {run_one.remote(json.dumps(s)): i for i, s in enumerate(specs)}
    rows: List[Optional[Dict[str, Any]]] = [None] * len(specs)
    done = 0
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1)
        for ref in ready:
            i = pending.pop(ref)
            try:
                result = json.loads(ray.get(ref))
                rows[i] = _row(i, specs[i], _status(result), result)
            except ray.exceptions.RayTaskError as e:
                cause = e.cause if getattr(e, "cause", None) is not None else e
                rows[i] = _row(i, specs[i], f"error: {cause}", None)
            except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError) as e:
                rows[i] = _row(i, specs[i], f"worker died: {type(e).__name__}", None)
            done += 1
            if progress:
                print(f"rac.sweep: {done}/{len(specs)} ({rows[i]['status']})", file=sys.stderr)
    return [r for r in rows if r is not None]


def write_table(rows: List[Dict[str, Any]], path: str) -> str:
    """Writes the rows as Parquet (``path`` with ``.parquet``) when pyarrow is installed, else
    as CSV (``.csv``); returns the path written."""
    stem = path.rsplit(".", 1)[0] if path.endswith((".parquet", ".csv")) else path
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        out = stem + ".csv"
        with open(out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["index"])
            w.writeheader()
            w.writerows(rows)
        return out
    out = stem + ".parquet"
    pq.write_table(pa.Table.from_pylist(rows), out)
    return out


def _sig(x: float, digits: int = 4) -> str:
    """As ``cargo xtask verify`` prints numbers: ``digits`` significant digits."""
    if x != x:
        return "n/a"
    if x == 0:
        return "0"
    import math

    mag = math.floor(math.log10(abs(x)))
    if not -4 <= mag < 6:
        return f"{x:.{digits - 1}e}"
    return f"{x:.{max(digits - 1 - mag, 0)}f}"


def _quantile(v: List[float], p: float) -> float:
    """Nearest rank, as verify's."""
    s = sorted(v)
    return s[round((len(s) - 1) * p)] if s else float("nan")


NAMES = {
    "pd_gravity": "PD + g",
    "computed_torque": "computed torque",
    "ra_nominal": "RA, no adaptation",
    "adaptive_only": "adaptation, no robust term",
    "ra_paper": "RA (paper est.)",
    "ra_physical": "RA (physical est.)",
    "ra_wrench": "RA (physical est. + wrench)",
}


def robustness_table(rows: List[Dict[str, Any]]) -> str:
    """The rows as the table of ``cargo xtask verify``'s robustness report (Markdown): per
    controller the median, p95 and worst of the RMS and max tool error, and how many runs
    stayed bounded (within :data:`BOUND_MM` mm, no divergence); failed runs are counted
    apart."""
    lines = [
        "| controller | RMS median mm | RMS p95 mm | RMS worst mm | max median mm | max p95 mm | max worst mm | bounded | failed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for ctl in dict.fromkeys(r["controller"] for r in rows):
        rs = [r for r in rows if r["controller"] == ctl]
        ok = [r for r in rs if r["rms_mm"] is not None]
        rms = [r["rms_mm"] for r in ok]
        mx = [r["max_mm"] for r in ok]
        bounded = sum(1 for r in ok if r["diverged_s"] is None and r["max_mm"] <= BOUND_MM)
        lines.append(
            f"| {NAMES.get(ctl, ctl)} | {_sig(_quantile(rms, 0.5))} | {_sig(_quantile(rms, 0.95))} | "
            f"{_sig(_quantile(rms, 1.0))} | {_sig(_quantile(mx, 0.5))} | {_sig(_quantile(mx, 0.95))} | "
            f"{_sig(_quantile(mx, 1.0))} | {bounded} of {len(rs)} | {len(rs) - len(ok)} |"
        )
    return "\n".join(lines) + "\n"


def _tuned_spec(controller: str, period: float, seed: int, preset: str, duration, loop_scale, ratio):
    from . import paper_cycle

    spec = paper_cycle(controller, period, seed)
    spec["preset"] = preset
    spec["tuning"] = {"loop_scale": float(loop_scale), "convergence_ratio": float(ratio)}
    if duration is not None:
        spec["duration"] = float(duration)
    return spec


def _score(specs: List[Dict[str, Any]], saturation_pct: float) -> Dict[str, Any]:
    """Mean RMS over the seeds' runs; infeasible (saturating, diverging or failing) runs
    score +inf. Uses the same `run_json` the sweeps use."""
    rms, mx, sat, status = [], [], [], "ok"
    for s in specs:
        try:
            text, _ = run_json(json.dumps(s))
        except ValueError as e:
            status = f"error: {e}"
            break
        summary = json.loads(text)["summary"]
        if summary.get("diverged_s") is not None:
            status = "diverged"
        rms.append(summary["rms_mm"])
        mx.append(summary["max_mm"])
        sat.append(summary["saturated_pct"])
    feasible = status == "ok" and len(rms) == len(specs) and max(sat) <= saturation_pct
    mean = sum(rms) / len(rms) if rms else float("inf")
    return {
        "rms_mm": mean,
        "max_mm": max(mx) if mx else float("inf"),
        "saturated_pct": max(sat) if sat else float("inf"),
        "status": status if status != "ok" or feasible else f"saturates more than {saturation_pct} %",
        "score": mean if feasible else float("inf"),
    }


def tune(
    controllers: Sequence[str] = ("pd_gravity", "computed_torque", "ra_physical"),
    period: float = 1e-3,
    seeds: Sequence[int] = (1,),
    loop_scales: Sequence[float] = (0.25, 0.5, 0.75, 1.0),
    convergence_ratios: Sequence[float] = (0.125, 0.25, 0.5, 1.0),
    preset: str = "suited",
    duration: Optional[float] = None,
    saturation_pct: float = 1.0,
    address: Optional[str] = None,
    storage_path: Optional[str] = None,
) -> List[Dict[str, Any]]:
    """A gain search with Ray Tune: for each controller, the gains (a loop rate up to the
    equal-feedback budget's, ``loop_scale ≤ 1``, and ``Λ_g/ω``) with the lowest mean RMS tool
    error over ``seeds`` on the paper cycle, among those where no joint saturates in more
    than ``saturation_pct`` % of ticks. A grid search (every combination is a trial), so the
    result is reproducible. Returns one row per controller: ``controller``, ``loop_scale``,
    ``convergence_ratio``, ``rms_mm``, ``max_mm``, ``saturated_pct``, ``trials``,
    ``feasible``. See :func:`tune_table`.
    """
    import tempfile

    import ray
    from ray import tune as rt

    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)

    def trial(config):
        specs = [
            _tuned_spec(
                config["controller"], period, seed, preset, duration, config["loop_scale"], config["convergence_ratio"]
            )
            for seed in seeds
        ]
        return _score(specs, saturation_pct)

    tuner = rt.Tuner(
        trial,
        param_space={
            "controller": rt.grid_search(list(controllers)),
            "loop_scale": rt.grid_search(list(loop_scales)),
            "convergence_ratio": rt.grid_search(list(convergence_ratios)),
        },
        tune_config=rt.TuneConfig(metric="score", mode="min"),
        run_config=rt.RunConfig(
            storage_path=storage_path or tempfile.mkdtemp(prefix="rac-tune-"),
            verbose=0,
        ),
    )
    grid = tuner.fit()
    trials = []
    for r in grid:
        if r.error is not None:
            trials.append({**r.config, "score": float("inf"), "status": f"error: {r.error}"})
        else:
            trials.append({**r.config, **r.metrics})
    rows = []
    for ctl in controllers:
        mine = [t for t in trials if t["controller"] == ctl]
        best = min(mine, key=lambda t: (t["score"], -t["loop_scale"], t["convergence_ratio"]))
        rows.append(
            {
                "controller": ctl,
                "loop_scale": best["loop_scale"],
                "convergence_ratio": best["convergence_ratio"],
                "rms_mm": best.get("rms_mm"),
                "max_mm": best.get("max_mm"),
                "saturated_pct": best.get("saturated_pct"),
                "trials": len(mine),
                "feasible": best["score"] != float("inf"),
            }
        )
    return rows


def tune_table(rows: List[Dict[str, Any]]) -> str:
    """The rows of :func:`tune` as a Markdown table: controller, best gains, RMS, max,
    saturation."""
    lines = [
        "| controller | loop rate / budget | Λ_g/ω | RMS mm | max mm | saturated % | trials |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {NAMES.get(r['controller'], r['controller'])} | {_sig(r['loop_scale'], 3)} | "
            f"{_sig(r['convergence_ratio'], 3)} | {_sig(r['rms_mm'])} | {_sig(r['max_mm'])} | "
            f"{_sig(r['saturated_pct'], 3)} | {r['trials']}{'' if r['feasible'] else ' (none feasible)'} |"
        )
    return "\n".join(lines) + "\n"

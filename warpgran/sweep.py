"""Multirun summary: a Hydra callback that gathers every job's metrics against the swept
parameters into ``summary.csv`` / ``summary.json`` and a plot, in the sweep directory.

A job that failed (``status.json`` says so, or it left no metrics) is listed with its message;
it does not stop the others (the entry point catches its error) and the summary names it.
"""

from __future__ import annotations

import csv
import json
import math
import os

from hydra.experimental.callback import Callback

# listed first, in this order, when present; every other scalar metric follows
SUMMARY_METRICS = ("E", "N_c", "N_w", "t_c", "t_w", "multi_c", "multi_w", "t_multi", "E_final")
_NOT_METRICS = {"steps", "wall_s", "steps_per_s", "status", "n_blocks"}


def _metric_columns(rows) -> list[str]:
    """Scalar metrics (numbers or short strings such as a regime label) found in the jobs."""
    seen = []
    for r in rows:
        for k, v in r.get("metrics", {}).items():
            if k in _NOT_METRICS or k.endswith("_err") or k in seen:
                continue
            if isinstance(v, (int, float, str)) and not isinstance(v, bool):
                seen.append(k)
    first = [m for m in SUMMARY_METRICS if m in seen]
    return first + [k for k in seen if k not in first]


def _parse_overrides(job_dir: str) -> dict:
    import yaml

    path = os.path.join(job_dir, ".hydra", "overrides.yaml")
    if not os.path.exists(path):
        return {}
    out = {}
    for item in yaml.safe_load(open(path)) or []:
        if "=" in item:
            k, v = item.split("=", 1)
            out[k.lstrip("+~")] = v
    return out


def collect(sweep_dir: str) -> list[dict]:
    """One record per job directory: overrides, status, message, metrics."""
    rows = []
    for name in sorted(os.listdir(sweep_dir), key=lambda s: (len(s), s)):
        job = os.path.join(sweep_dir, name)
        if not (os.path.isdir(job) and name.isdigit()):
            continue
        rec = {"job": int(name), "dir": job, "overrides": _parse_overrides(job), "status": "unknown", "message": ""}
        st = os.path.join(job, "status.json")
        if os.path.exists(st):
            rec.update(json.load(open(st)))
        met = os.path.join(job, "metrics.json")
        if os.path.exists(met):
            rec["metrics"] = json.load(open(met))
        elif rec["status"] in ("unknown", "complete"):
            rec["status"] = "failed"
            rec["message"] = rec["message"] or "no metrics.json (the job died)"
        rows.append(rec)
    return rows


def _numeric(v):
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _extra_run(run_dir: str, job: int) -> dict:
    """A finished single run (e.g. an event-driven one with run.replicas > 1) as a summary row."""
    met = os.path.join(run_dir, "metrics.json")
    if not os.path.exists(met):
        raise FileNotFoundError(f"{run_dir!r} has no metrics.json: give the directory of a finished run")
    with open(met) as fh:
        m = json.load(fh)
    k = "inf" if m.get("engine") == "event_driven" else ""
    return {"job": job, "dir": run_dir, "overrides": {"material.k_n": k} if k else {}, "status": m.get("status", ""),
            "message": "", "metrics": m, "extra": True}


def write_summary(sweep_dir: str, extra_runs: list[str] = ()) -> list[dict]:
    """summary.csv/json/png of a multirun (and hard_sphere_limit.png, see :func:`_hard_sphere_limit`);
    ``extra_runs``: directories of finished single runs added as rows (an event-driven run is the
    k_n = inf point)."""
    rows = collect(sweep_dir)
    rows += [_extra_run(d, 1000 + i) for i, d in enumerate(extra_runs)]
    keys = sorted({k for r in rows for k in r["overrides"]})
    swept = [k for k in keys if len({r["overrides"].get(k) for r in rows}) > 1] or keys
    with open(os.path.join(sweep_dir, "summary.csv"), "w", newline="") as fh:
        w = csv.writer(fh)
        cols = _metric_columns(rows)
        w.writerow(["job", *swept, "status", *cols, *(c + "_err" for c in cols), "message"])
        for r in rows:
            m = r.get("metrics", {})
            w.writerow([r["job"], *(r["overrides"].get(k, "") for k in swept), r["status"],
                        *(m.get(c, "") for c in cols), *(m.get(c + "_err", "") for c in cols), r["message"]])
    with open(os.path.join(sweep_dir, "summary.json"), "w") as fh:
        json.dump({"swept": swept, "jobs": rows,
                   "failed": [{"job": r["job"], "overrides": r["overrides"], "message": r["message"]}
                              for r in rows if r["status"] != "complete"]}, fh, indent=1, default=str)
    _plot(sweep_dir, rows, swept)
    _hard_sphere_limit(sweep_dir, rows)
    return rows


def _hard_sphere_limit(sweep_dir, rows) -> None:
    """A sweep over material.k_n that includes the event-driven hard-disk model (k_n = inf) also
    gets hard_sphere_limit.png (E, N_c, N_w with the 1/k_n -> 0 point) or, for the bouncing ball,
    bouncing_ball_limit.png (eqs. 4.3, 4.5); see :mod:`warpgran.analysis.chapter4`."""
    from .analysis import chapter4 as C4

    ok = [r for r in rows if r.get("status") == "complete" and "metrics" in r]
    if not ok:
        return
    if all("n_c" in r["metrics"] for r in ok):
        res = C4.bouncing_ball_limit_figure(rows, os.path.join(sweep_dir, "bouncing_ball_limit.png"))
    else:
        res = C4.hard_sphere_limit_figure(rows, os.path.join(sweep_dir, "hard_sphere_limit.png"))
    if res is not None:
        with open(os.path.join(sweep_dir, "hard_sphere_limit.json"), "w") as fh:
            json.dump(res, fh, indent=1, default=float)


def _plot(sweep_dir, rows, swept):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "complete" and "metrics" in r]
    if not ok or not swept:
        return
    par = swept[0]
    xs = [_numeric(r["overrides"].get(par)) for r in ok]
    if any(x is None for x in xs):
        return
    metrics = [m for m in _metric_columns(ok)
               if all(isinstance(r["metrics"].get(m), (int, float)) for r in ok)][:8]
    if not metrics:
        return
    inv = par.endswith("k_n")  # the thesis plots against 1/k_n
    if inv and any(math.isinf(x) for x in xs):  # k_n = inf (event-driven): hard_sphere_limit.png shows it
        keep = [i for i, x in enumerate(xs) if not math.isinf(x)]
        ok, xs = [ok[i] for i in keep], [xs[i] for i in keep]
        if not ok:
            return
    n = len(metrics)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.0), squeeze=False)
    for ax, m in zip(axes[0], metrics):
        order = sorted(range(len(ok)), key=lambda i: xs[i])
        x = [1.0 / xs[i] if inv else xs[i] for i in order]
        y = [ok[i]["metrics"][m] for i in order]
        err = [ok[i]["metrics"].get(m + "_err", 0.0) or 0.0 for i in order]
        err = [0.0 if (e is None or (isinstance(e, float) and math.isnan(e))) else e for e in err]
        ax.errorbar(x, y, yerr=err, marker="o", ms=3, lw=1, capsize=2)
        if all(v > 0 for v in x):
            ax.set_xscale("log")
        if all(isinstance(v, (int, float)) and v > 0 for v in y):
            ax.set_yscale("log")
        ax.set_xlabel(f"1/{par.split('.')[-1]}" if inv else par)
        ax.set_title(m)
    fig.tight_layout()
    fig.savefig(os.path.join(sweep_dir, "summary.png"), dpi=110)
    plt.close(fig)


class SummaryCallback(Callback):
    """Hydra callback: writes the summary when a multirun ends."""

    def on_multirun_end(self, config, **kwargs) -> None:
        sweep_dir = config.hydra.sweep.dir
        if os.path.isdir(sweep_dir):
            rows = write_summary(sweep_dir)
            failed = [r for r in rows if r["status"] != "complete"]
            print(f"warpgran: sweep summary in {sweep_dir}/summary.csv: {len(rows) - len(failed)} complete, "
                  f"{len(failed)} failed" + "".join(f"\n  job {r['job']} {r['overrides']}: {r['message']}"
                                                      for r in failed))


def main(argv=None) -> int:
    """``python -m warpgran.sweep SWEEP_DIR [--event-driven RUN_DIR ...]``: rewrite a sweep's summary,
    adding finished single runs (e.g. the event-driven hard-disk model with run.replicas > 1) as
    rows; a k_n sweep then shows them as the 1/k_n -> 0 point in hard_sphere_limit.png."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m warpgran.sweep", description=main.__doc__)
    ap.add_argument("sweep_dir")
    ap.add_argument("--event-driven", nargs="*", default=[], metavar="RUN_DIR")
    a = ap.parse_args(argv)
    rows = write_summary(a.sweep_dir, a.event_driven)
    print(f"summary of {len(rows)} jobs written to {a.sweep_dir}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Run an analysis on a finished (or interrupted) run directory, reusing its store.

    python -m warpgran.analysis RUN_DIR [--analysis NAME] [--param KEY=VALUE ...] [--out DIR]
    python -m warpgran.analysis RUN_DIR [RUN_DIR ...] --analysis STUDY [--param KEY=VALUE ...] [--out DIR]

The run's own configuration (``config.resolved.yaml``) is read, ``experiment.analysis`` and
``experiment.params`` are replaced by the arguments, and the analysis writes its figures into
``--out`` (default: RUN_DIR/analysis_NAME) with its metrics in ``metrics.json`` there; the run's
own metrics.json is left alone. This is how one long run serves several experiments: for
example the thesis-scale long slope (``clustering``) gives figure 5.2 with

    python -m warpgran.analysis outputs/runs/clustering/... --analysis micropolar_profile \\
        --param t_min=1000 --param t_max=1500 --param y_max=12

The analyses of several runs' stores (``dispersion``, ``kick_response``, ``onset_statistics``,
``mode_coarsening``, ``micropolar_fixed_fit``: :mod:`warpgran.analysis.studies`) need no
configuration and take one or more RUN_DIRs.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import sys
import tempfile


def _value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _enough(rs, store: str) -> None:
    from ..store import StoreError

    if rs.n_time < 2:
        raise StoreError(f"{store} holds {rs.n_time} complete rows: too few to analyse (allowed: at least 2)")


@contextlib.contextmanager
def _readable_store(run_dir: str, store: str, tries: int = 5):
    """(path, note) of the store to analyse, its rows checked to exist and decode (StoreError
    naming the file otherwise). A live run (another process holds its writer lock) is left
    untouched: its flushed rows are copied and the copy analysed. A dead one is cut to the
    rows all its arrays hold (a writer killed mid-flush), holding the lock meanwhile."""
    from ..store import RunLock, RunStore, StoreError, is_locked

    if not is_locked(run_dir):
        lock = RunLock(run_dir)
        try:
            lock.acquire()
        except OSError:  # a read-only run directory: read it as it is
            lock = None
        try:
            rs = RunStore.open(store, mode="r+" if lock else "r")
            note = ""
            if lock and rs.attrs.get("status") != "complete" and rs.repair():
                note = (f"{store} had arrays of unequal length (a writer killed mid-flush); cut to the "
                        f"{rs.n_time} rows all of them hold")
            rs.verify()
            _enough(rs, store)
            yield store, note
        finally:
            if lock:
                lock.release()
        return
    last = None
    for _ in range(tries):  # (a chunk or metadata file caught mid-write: copy again)
        with tempfile.TemporaryDirectory(prefix="warpgran-live-") as tmp:
            copy = os.path.join(tmp, "run.zarr")
            try:
                shutil.copytree(store, copy)
                rs = RunStore.open(copy, mode="r+")
                rs.repair()
                rs.verify()
            except (StoreError, OSError) as exc:
                last = exc
                continue
            _enough(rs, store)
            yield copy, (f"{run_dir} is being written by a live run: analysed a copy of its {rs.n_time} flushed "
                         "rows (its store is not changed)")
            return
    raise StoreError(f"{store} is live and could not be read consistently ({last})")


def main(argv=None) -> int:
    from omegaconf import OmegaConf

    from .. import config as C
    from ..material import ParameterError
    from . import ANALYSES, _register_chapters, run_analysis
    from .studies import STUDIES, run_study

    p = argparse.ArgumentParser(prog="python -m warpgran.analysis", description=__doc__.split("\n")[0])
    p.add_argument("run_dir", nargs="+", help="a run directory; several for " + ", ".join(STUDIES))
    p.add_argument("--analysis", default=None, help="analysis name (default: the run's own)")
    p.add_argument("--param", action="append", default=[], help="experiment.params entry, KEY=VALUE")
    p.add_argument("--out", default=None)
    a = p.parse_args(argv)
    # -- analyses of one or several stores, without a configuration (warpgran.analysis.studies)
    if a.analysis in STUDIES:
        return run_study(a.analysis, a.run_dir, a.param, a.out)
    if len(a.run_dir) != 1:
        p.error(f"several run directories are for --analysis {', '.join(STUDIES)}; the others take one")
    a.run_dir = a.run_dir[0]
    # --
    _register_chapters()
    cfg_path = os.path.join(a.run_dir, "config.resolved.yaml")
    store = os.path.join(a.run_dir, "run.zarr")
    if not (os.path.isfile(cfg_path) and os.path.isdir(store)):
        raise SystemExit(f"run_dir = {a.run_dir!r} is invalid: allowed a run directory holding "
                         "config.resolved.yaml and run.zarr")
    cfg = OmegaConf.load(cfg_path)
    name = a.analysis or cfg.experiment.analysis
    if name not in ANALYSES:
        raise SystemExit(f"--analysis = {name!r} is invalid: allowed {', '.join(sorted(ANALYSES) + sorted(STUDIES))}")
    OmegaConf.set_struct(cfg, False)
    cfg.experiment.analysis = name
    params = dict(cfg.experiment.get("params") or {}) if a.analysis is None else {}
    for kv in a.param:
        if "=" not in kv:
            raise SystemExit(f"--param {kv!r} is invalid: allowed KEY=VALUE")
        k, v = kv.split("=", 1)
        params[k] = _value(v)
    cfg.experiment.params = params
    out = a.out or os.path.join(a.run_dir, f"analysis_{name}")
    try:
        mat = C.make_material(cfg.material) if C.engine_of(cfg) == "dem" else None
    except ParameterError as exc:
        raise SystemExit(str(exc)) from None
    from ..store import StoreError

    made = not os.path.exists(out)
    try:
        with _readable_store(a.run_dir, store) as (path, note):
            if note:
                print(f"note: {note}", file=sys.stderr)
            os.makedirs(out, exist_ok=True)
            metrics = run_analysis(name, out, path, cfg, mat)
    except (StoreError, ParameterError) as exc:
        if made and os.path.isdir(out) and not os.listdir(out):
            os.rmdir(out)  # (the output folder this call made, still empty: bad input leaves nothing)
        print(f"python -m warpgran.analysis: {exc}", file=sys.stderr)
        return 2
    with open(os.path.join(out, "metrics.json"), "w") as fh:
        json.dump({"analysis": name, "params": params, "run_dir": os.path.abspath(a.run_dir), **metrics}, fh,
                  indent=1, default=lambda o: getattr(o, "tolist", lambda: str(o))())
    print(json.dumps({k: v for k, v in metrics.items() if not isinstance(v, (list, dict))}, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Typed configuration: the schema Hydra composes ``conf/`` into, and its translation into a
Scene, Materials and Simulation arguments (validated before any kernel runs).

Groups (``conf/<group>/*.yaml``): scenario, material, integrator, run, output, sweep; experiments
(``conf/experiment/*.yaml``) are ``# @package _global_`` overlays that select and override them.
A misspelt key or a wrong type fails at composition with Hydra's message, because every group
is typed by a dataclass below (registered in Hydra's ConfigStore as ``base_config``).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any, Optional


from . import material as M
from . import scene as S
from .material import ParameterError

SCENARIO_KINDS = ("slope", "binary_collision", "ball_on_floor", "gas")
ENGINES = ("dem", "event_driven")
INTEGRATORS = ("ab2", "gear3", "verlet")  # (warpgran.engine.INTEGRATORS; a test holds them equal)


# ------------------------------------------------------------ the key reference
@dataclass(frozen=True)
class Ref:
    """What one schema key means and which values it takes: the configuration reference
    (docs/configuration.md is generated from these, ``python -m warpgran.config --reference``)
    and the range :func:`check_schema` enforces before anything is written.

    ``type`` is float, int, bool, str, list or dict; a float may be +inf only where ``inf``;
    ``lo``/``hi`` bound a number (open where ``lo_open``/``hi_open``), ``choices`` a string;
    a list has ``length`` items (or at least ``min_len``), each checked by ``item``; ``null``
    admits None. ``allowed`` says the same in words, as the refusal prints it."""

    unit: str
    allowed: str
    meaning: str
    type: str = "float"
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    null: bool = False
    inf: bool = False
    length: int | None = None
    min_len: int = 0
    item: "Ref | None" = None
    pattern: str | None = None
    also: tuple = ()  # further values admitted outside the range (beta = -1)


def K(default, unit, allowed, meaning, **check):
    """A schema field with its reference entry (see :class:`Ref`)."""
    ref = Ref(unit, allowed, meaning, **check)
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: type(default)(default), metadata={"ref": ref})
    return field(default=default, metadata={"ref": ref})


_NUM = Ref("", "a finite number", "", "float")


def _pos(unit, meaning, null=False, name=None, **kw):
    allowed = f"{name} > 0" if name else "> 0"
    return Ref(unit, allowed + (" or null" if null else ""), meaning, "float", lo=0.0, lo_open=True, null=null, **kw)


@dataclass
class ScenarioConf:
    """What is simulated. ``kind`` picks the builder in :mod:`warpgran.scene`."""

    kind: str = K("slope", "-", ", ".join(SCENARIO_KINDS), "the scene builder (warpgran.scene)",
                  type="str", choices=SCENARIO_KINDS)
    name: str = K("collisional_flow", "-", "any text", "a label for logs and the store", type="str")
    # slope
    n_flowing: Optional[int] = K(50, "disks", ">= 1 (or null with scenario.rho)",
                                 "number of flowing disks per replica (slope, gas)", type="int", lo=1, null=True)
    rho: Optional[float] = K(None, "disks / sigma", "rho > 0 or null",
                             "linear density N / L; sets N = round(rho L) when given (section 6.2)",
                             lo=0.0, lo_open=True, null=True)
    # a batch over a grid: one replica per (sin_theta, rho) pair and trial (run.replicas trials)
    sin_theta_values: Optional[list] = K(None, "-", "null or a non-empty list of numbers in [-1, 1]",
                                         "a batch over slopes: one replica group per value (phase diagram)",
                                         type="list", null=True, min_len=1,
                                         item=Ref("", "[-1, 1]", "", lo=-1.0, hi=1.0))
    rho_values: Optional[list] = K(None, "disks / sigma", "null or a non-empty list of numbers > 0",
                                   "a batch over densities: one replica group per value (phase diagram)",
                                   type="list", null=True, min_len=1, item=Ref("", "> 0", "", lo=0.0, lo_open=True))
    floor: str = K("bumpy", "-", "bumpy, flat, none", "the floor: fixed disks (bumpy), a flat wall, or none",
                   type="str", choices=("bumpy", "flat", "none"))
    n_s: Optional[int] = K(50, "disks", "n_s >= 3 or null", "number of floor disks (bumpy floor: L = 1.002 n_s)",
                           type="int", lo=3, null=True)
    floor_mass: Optional[float] = K(1.0, "m", "floor_mass > 0 or null",
                                    "mass of a floor disk in a floor contact's reduced mass (bumpy floor, eq. 3.5): "
                                    "1 gives 2M = m (section 4.3.2's footnote 2); null: infinite, 2M = 2m",
                                    lo=0.0, lo_open=True, null=True)
    L: Optional[float] = K(None, "sigma", "L > 0 or null", "period along the slope (flat floor, gas; bumpy: from n_s)",
                           lo=0.0, lo_open=True, null=True)
    sin_theta: float = K(0.45, "-", "[-1, 1]", "sine of the slope angle theta (gravity g (sin theta, -cos theta))",
                         lo=-1.0, hi=1.0)
    diameters: list = K([1.0, 1.0], "sigma", "two numbers d_min, d_max with 0 < d_min <= d_max",
                        "diameter range of the flowing disks (uniform in [d_min, d_max])",
                        type="list", length=2, item=Ref("", "> 0", "", lo=0.0, lo_open=True))
    init: str = K("random_heights", "-", "random_heights, lattice, inhomogeneous",
                  "initial placement (eqs. 6.1-6.2; section 4.3.3; figure 6.6(e))", type="str",
                  choices=("random_heights", "lattice", "inhomogeneous"))
    alpha: float = K(3.5, "sigma", "alpha > 0", "height range of the random initial heights (eq. 6.1)",
                     lo=0.0, lo_open=True)
    u0: float = K(0.0, "sqrt(g sigma)", "u0 >= 0 (finite)",
                  "initial velocity of the flowing disks along the slope, u_i(0) (eq. 6.2: 0)", lo=0.0)
    omega0: float = K(0.0, "sqrt(g / sigma)", "a finite number",
                      "initial spin of the flowing disks, omega_i(0) (eq. 6.2: 0; rolling at u0: -2 u0 / d)",
                      type="float")
    rows: int = K(10, "rows", ">= 1", "rows of the lattice start (init = lattice)", type="int", lo=1)
    row_spacing: float = K(1.1, "sigma", "row_spacing > 0", "distance between the lattice start's rows",
                           lo=0.0, lo_open=True)
    # binary_collision
    v_rel: float = K(1.0, "sqrt(g sigma)", "v_rel > 0", "relative approach speed of the two disks",
                     lo=0.0, lo_open=True)
    impact_parameter: float = K(0.0, "contact distance", "-1 < b < 1", "impact parameter b over the contact distance",
                                lo=-1.0, hi=1.0, lo_open=True, hi_open=True)
    spin: list = K([0.0, 0.0], "sqrt(g / sigma)", "two finite numbers", "initial spins of the two disks",
                   type="list", length=2, item=_NUM)
    # ball_on_floor
    v0: float = K(1.0, "sqrt(g sigma)", "v0 > 0", "impact speed of the ball on the floor", lo=0.0, lo_open=True)
    height: Optional[float] = K(None, "sigma", "height >= 0 or null",
                                "drop height above contact (null: start at contact moving at v0)", lo=0.0, null=True)
    g: float = K(1.0, "g", "g >= 0", "gravity of the ball-on-floor scene", lo=0.0)
    # gas
    Ly: Optional[float] = K(None, "sigma", "Ly > 0 or null", "period in y of the gas box", lo=0.0, lo_open=True,
                            null=True)
    speed: float = K(1.0, "sqrt(g sigma)", "speed >= 0", "rms speed of the gas' initial velocities", lo=0.0)


@dataclass
class MaterialConf:
    """Either ``spec: restitution`` (e_n, beta, k_n, mu; eqs. 4.1, 3.22, 3.23) or
    ``spec: springs`` (k_n, eta_n, k_t, eta_t, mu)."""

    name: str = K("table_6_1", "-", "any text", "a label of the material", type="str")
    spec: str = K("restitution", "-", "restitution, springs",
                  "how the contact is given: restitution coefficients or spring/dashpot constants", type="str",
                  choices=("restitution", "springs"))
    k_n: float = K(5e4, "m g / sigma", "k_n > 0 (inf: the hard-disk limit, engine=event_driven)",
                   "normal spring constant (eq. 3.5)", lo=0.0, lo_open=True, inf=True)
    e_n: Optional[float] = K(0.7, "-", "0 < e_n <= 1 (null with spec=springs)",
                             "normal restitution coefficient (eq. 3.22)", lo=0.0, lo_open=True, hi=1.0, null=True)
    beta: Optional[float] = K(0.7, "-", "0 < beta <= 1, or beta = -1 for perfectly smooth disks (null with spec=springs)",
                              "tangential restitution coefficient (eq. 3.23)", lo=0.0, lo_open=True, hi=1.0,
                              null=True, also=(-1.0,))
    mu: float = K(0.5, "-", "mu >= 0", "Coulomb friction coefficient (eq. 3.7)", lo=0.0)
    eta_n: Optional[float] = K(None, "sqrt(m g / sigma) m", "eta_n >= 0 or null (and eta_n < sqrt(2 k_n))",
                               "normal dashpot (spec=springs; eq. 3.5)", lo=0.0, null=True)
    k_t: Optional[float] = K(None, "m g / sigma", "k_t >= 0 or null", "tangential spring (spec=springs; eq. 3.6)",
                             lo=0.0, null=True)
    eta_t: Optional[float] = K(None, "sqrt(m g / sigma) m", "eta_t >= 0 or null",
                               "tangential dashpot (spec=springs; eq. 3.6)", lo=0.0, null=True)


@dataclass
class IntegratorConf:
    name: str = K("gear3", "-", ", ".join(INTEGRATORS), "the time integrator (docs/design.md)",
                  type="str", choices=INTEGRATORS)
    sliding: str = K("literal", "-", "literal, cundall", "what a sliding contact does to its tangential spring",
                     type="str", choices=("literal", "cundall"))
    skin: float = K(0.3, "sigma", "skin > 0", "neighbour-list skin (lists rebuilt when a disk moved skin / 2)",
                    lo=0.0, lo_open=True)
    # null: decided from the material (off for mu = 0 or beta = -1: no u_t history, no spin)
    tangential: Optional[bool] = K(None, "-", "true, false or null (from the material)",
                                   "whether the tangential force (and spin) is integrated", type="bool", null=True)


@dataclass
class RunConf:
    t_end: float = K(100.0, "sqrt(sigma / g)", "t_end > 0 (finite)", "simulated time of the run", lo=0.0, lo_open=True)
    dt: Optional[float] = K(None, "sqrt(sigma / g)", "dt > 0 or null (and dt <= tau_c / 10 without run.force_dt)",
                            "time step; null: the thesis rule min(tau_c / 100, 1e-4)", lo=0.0, lo_open=True, null=True)
    force_dt: bool = K(False, "-", "true or false", "allow dt > tau_c / 10 (measured, not advised)", type="bool")
    t_avg_start: float = K(0.0, "sqrt(sigma / g)", "[0, t_end)", "start of the averaging window of the metrics", lo=0.0)
    seed: int = K(0, "-", "0 <= seed < 2**63", "seed of the random initial state (replica r: seed + r)", type="int",
                  lo=0, hi=2**63 - 1)
    device: str = K("cpu", "-", "cpu, cuda, cuda:N or cuda:auto (a free GPU of the host)",
                    "where the run computes", type="str", pattern=r"cpu|cuda|cuda:[0-9]+|cuda:auto")
    precision: str = K("float64", "-", "float64, float32", "floating-point precision of the state",
                       type="str", choices=("float64", "float32"))
    allow_coarse_float32: bool = K(False, "-", "true or false",
                                   "float32 where its positions cannot resolve a step (measured, not advised)",
                                   type="bool")
    replicas: int = K(1, "replicas", ">= 1", "independent copies with seeds seed, seed + 1, ... in one batch",
                      type="int", lo=1)
    block: int = K(100, "steps", ">= 1", "steps per launch (or per captured graph)", type="int", lo=1)
    # engine path: auto (fused per-system kernel for small replicas, else the per-disk graph),
    # graph or fused; see docs/design.md
    path: str = K("auto", "-", "auto, graph, fused", "engine path (docs/design.md)", type="str",
                  choices=("auto", "graph", "fused"))
    # fused kernel (path fused): auto (= loop), loop, lane or grid (CUDA; on the CPU one step
    # per launch); the lane/grid kernel's threads per block (null: lane, the smallest multiple of
    # 32 holding the largest replica; grid, Simulation.GRID_BLOCK)
    fused: str = K("auto", "-", "auto, lane, loop, grid", "the fused kernel (run.path = fused)", type="str",
                   choices=("auto", "lane", "loop", "grid"))
    fused_block: Optional[int] = K(None, "threads", "null or a multiple of 32 from 32 to 1024",
                                   "threads per block of the lane/grid kernel", type="int", null=True, lo=32, hi=1024)
    # stop before t_end: "none", or "phase_decided" (every replica accelerated, E > e_accelerated,
    # or stopped, E < e_stopped; section 6.2's rule, so the outcome is certain)
    stop_when: str = K("none", "-", "none, phase_decided", "stop before t_end once every replica's phase is decided "
                       "(section 6.2)", type="str", choices=("none", "phase_decided"))
    # worker processes for a batch of replicas on the CPU (warpgran.workers)
    workers: Optional[int] = K(None, "processes", "null (automatic) or an integer >= 1",
                               "worker processes sharing a CPU batch's replicas; null: min(replicas, usable "
                               "cores) for a batch big enough to pay their start, 1: one process",
                               type="int", lo=1, null=True)


@dataclass
class OutputConf:
    every: float = K(1.0, "sqrt(sigma / g)", "> 0 (finite)", "time between time-series rows (and progress lines)",
                     lo=0.0, lo_open=True)
    snapshot_every: float = K(50.0, "sqrt(sigma / g)", ">= 0 (finite; 0: first and last only)",
                              "time between snapshots (rounded to a multiple of output.every)", lo=0.0)
    bin_width: float = K(5.01, "sigma", "> 0 (finite)", "width of the density bins along x", lo=0.0, lo_open=True)
    flush_every_s: float = K(10.0, "s (wall clock)", "> 0 (finite)", "wall-clock seconds between store flushes",
                             lo=0.0, lo_open=True)
    checkpoint_every_s: float = K(60.0, "s (wall clock)", "> 0 (finite)", "wall-clock seconds between checkpoints",
                                  lo=0.0, lo_open=True)
    progress: str = K("auto", "-", "auto, bar, log, none", "progress display (auto: a bar on a terminal, else log lines)",
                      type="str", choices=("auto", "bar", "log", "none"))
    log_every_s: float = K(30.0, "s (wall clock)", "> 0 (finite)", "wall-clock seconds between progress log lines",
                           lo=0.0, lo_open=True)


@dataclass
class PerturbConf:
    """A finite perturbation of the density mode m given once, between two steps, at time ``t``
    (warpgran.perturb): ``kind=velocity``, the wave v_x += A cos(2 pi m x / L + phase) less the
    replica's mean (u-bar unchanged; by continuity, eq. 5.1, it drives the density mode), or
    ``kind=density``, the displacement that makes the density n (1 + A cos(2 pi m x / L + phase)).
    Replica r takes A = amplitude[r % len(amplitude)]: one batch probes several amplitudes, each
    with the seeds of its own replicas. Whether the mode then decays at the linear damping rate
    or grows into a cluster separates a linear instability from a finite-amplitude (subcritical)
    one (docs/results.md, "Finite-amplitude response")."""

    t: Optional[float] = K(None, "sqrt(sigma / g)", "null (no perturbation) or 0 <= t < run.t_end",
                           "time of the kick", lo=0.0, null=True)
    kind: str = K("velocity", "-", "velocity, density", "what the kick perturbs", type="str",
                  choices=("velocity", "density"))
    mode: int = K(1, "-", "an integer >= 1, below half the density bins", "mode number m: wavelength L / m",
                  type="int", lo=1)
    # cycled over the replicas (density: |A| < 1)
    amplitude: list = K([0.0], "sqrt(g sigma) (velocity) or - (density)",
                        "a non-empty list of finite numbers; |A| <= 50 (velocity) or |A| < 1 (density)",
                        "kick amplitudes, cycled over the replicas", type="list", min_len=1, item=_NUM)
    phase: float = K(0.0, "rad", "a finite number", "phase of the kick's wave")
    # paired: the replicas come in sets of len(amplitude) sharing one seed (replica r: seed
    # run.seed + r // len(amplitude)), so every kicked replica has an unkicked twin (amplitude 0,
    # which the list must hold) with the same trajectory up to the kick; the analysis subtracts it
    paired: bool = K(False, "-", "true or false (true: amplitude holds 0 and run.replicas is a multiple of its length)",
                     "replicas in sets sharing one seed, each kicked one with an unkicked twin", type="bool")


@dataclass
class SweepConf:
    name: str = K("none", "-", "any text", "the sweep's name (conf/sweep)", type="str")
    description: str = K("", "-", "any text", "what the sweep varies", type="str")


@dataclass
class EventDrivenConf:
    """The inelastic hard-disk model's own parameters (``engine=event_driven``; see
    :class:`warpgran.event_driven.HardDiskModel`, docs/event_driven.md). e_n, beta, mu come from
    the material group."""

    e_w: Optional[float] = K(None, "-", "0 <= e_w <= 1 or null (the DEM's k_n -> inf limit)",
                             "floor restitution", lo=0.0, hi=1.0, null=True)
    beta_w: Optional[float] = K(None, "-", "-1 <= beta_w <= 1 or null (the DEM's limit)",
                                "floor tangential restitution", lo=-1.0, hi=1.0, null=True)
    t_c: float = K(1.0e-3, "sqrt(sigma / g)", "t_c > 0",
                   "TC model time (Luding & McNamara 1998) and collapse-detection window", lo=0.0, lo_open=True)
    tc_model: bool = K(True, "-", "true or false", "false: the pure hard-disk model, a collapse stops the run",
                       type="bool")
    collapse_count: int = K(10, "collisions", ">= 1", "consecutive collisions within t_c that make a collapse episode",
                            type="int", lo=1)
    v_rest: float = K(1.0e-3, "sqrt(g sigma)", "v_rest >= 0",
                      "below this take-off speed a disk stays on the flat floor (or rests in a pocket)", lo=0.0)
    pocket_tol: float = K(1.0e-3, "sigma", "pocket_tol >= 0",
                          "how close to a pocket's equilibrium a collapsing disk is put at rest", lo=0.0)
    step_unit: float = K(1.0e-6, "sqrt(sigma / g)", "step_unit > 0", "time unit of the store's step counters (its dt)",
                         lo=0.0, lo_open=True)


@dataclass
class ExperimentConf:
    name: str = K("adhoc", "-", "any text", "the experiment's name (conf/experiment; the run directory's parent)",
                  type="str")
    description: str = K("a run composed from the groups, without an experiment file", "-", "any text",
                         "what the experiment does", type="str")
    thesis: str = K("", "-", "any text", "the thesis section or figure it reproduces", type="str")
    analysis: str = K("generic", "-", "a registered analysis (python -m warpgran.analysis --help)",
                      "the analysis run on the store at the end", type="str")
    # parameters of the analysis (thresholds, times)
    params: dict = K({}, "-", "a mapping", "parameters of the analysis (thresholds, times)", type="dict")


@dataclass
class Config:
    scenario: ScenarioConf = field(default_factory=ScenarioConf)
    material: MaterialConf = field(default_factory=MaterialConf)
    integrator: IntegratorConf = field(default_factory=IntegratorConf)
    run: RunConf = field(default_factory=RunConf)
    output: OutputConf = field(default_factory=OutputConf)
    perturb: PerturbConf = field(default_factory=PerturbConf)
    sweep: SweepConf = field(default_factory=SweepConf)
    experiment: ExperimentConf = field(default_factory=ExperimentConf)
    # dem: soft disks (warpgran.engine); event_driven: inelastic hard disks (warpgran.event_driven).
    # material.k_n=inf (the hard-sphere limit) runs on event_driven.
    engine: str = K("dem", "-", "dem, event_driven", "soft disks (warpgran.engine) or inelastic hard disks "
                    "(warpgran.event_driven; material.k_n = inf selects it)", type="str", choices=ENGINES)
    event_driven: EventDrivenConf = field(default_factory=EventDrivenConf)
    scale: str = K("ci", "-", "ci, quick, thesis (those the experiment defines)",
                   "the experiment's size preset (scales)", type="str", choices=("ci", "quick", "thesis"))
    # scale name -> overrides, merged by apply_scale
    scales: dict = K({}, "-", "a mapping scale -> overrides", "the experiment's presets per scale", type="dict")
    resume: Optional[str] = K(None, "-", "null or a run directory holding run.zarr and checkpoint.npz",
                              "continue that run from its last checkpoint", type="str", null=True)
    # with resume: continue the run (an interrupted or a complete one) to this later t_end
    extend: Optional[float] = K(None, "sqrt(sigma / g)", "null or extend > the run's t_end (with resume=)",
                                "continue a resumed run to this later t_end", lo=0.0, lo_open=True, null=True)
    # the command line's overrides (they beat the scale's)
    overrides: list = K([], "-", "a list of key=value strings", "the command line's overrides (set by the entry point)",
                        type="list")
    fail: bool = K(False, "-", "true or false", "for tests of the sweep machinery: the job raises before running",
                   type="bool")


def _sections():
    """(section name or "", dataclass) of the schema, the top level first."""
    import dataclasses

    yield "", Config
    for f in dataclasses.fields(Config):
        if isinstance(f.default_factory, type) and dataclasses.is_dataclass(f.default_factory):
            yield f.name, f.default_factory


def references():
    """(key, Ref) of every schema key, in the order of the dataclasses."""
    import dataclasses

    for sec, cls in _sections():
        for f in dataclasses.fields(cls):
            if "ref" in f.metadata:
                yield (f"{sec}.{f.name}" if sec else f.name), f.metadata["ref"]


def _fmt(v) -> str:
    from omegaconf import OmegaConf

    if OmegaConf.is_config(v):
        v = OmegaConf.to_container(v, resolve=False)
    return repr(v) if isinstance(v, str) else str(v)


def _bad(key: str, v, ref: Ref, why: str = "") -> ParameterError:
    kind = "allowed range is" if ref.type in ("float", "int") else "allowed"
    return ParameterError(f"{key} = {_fmt(v)} is invalid{why}: {kind} {ref.allowed}")


def check_value(key: str, v, ref: Ref, shown=None) -> None:
    """Refuse ``v`` for ``key`` unless it is of ``ref``'s type and range (ParameterError naming
    the key and the allowed values)."""
    import re

    from omegaconf import OmegaConf

    shown = v if shown is None else shown
    if v is None:
        if ref.null:
            return
        raise _bad(key, shown, ref)
    if ref.type == "bool":
        if not isinstance(v, bool):
            raise _bad(key, shown, ref)
        return
    if ref.type == "str":
        if not isinstance(v, str):
            raise _bad(key, shown, ref)
        if ref.choices and v not in ref.choices:
            raise _bad(key, shown, ref)
        if ref.pattern and not re.fullmatch(ref.pattern, v):
            raise _bad(key, shown, ref)
        return
    if ref.type == "dict":
        if not (OmegaConf.is_dict(v) or isinstance(v, dict)):
            raise _bad(key, shown, ref)
        return
    if ref.type == "list":
        if not (OmegaConf.is_list(v) or isinstance(v, (list, tuple))):
            raise _bad(key, shown, ref)
        items = list(v)
        if (ref.length is not None and len(items) != ref.length) or len(items) < ref.min_len:
            raise _bad(key, shown, ref)
        if ref.item is not None:
            for x in items:
                try:
                    check_value(key, x, ref.item, shown)
                except ParameterError:
                    raise _bad(key, shown, ref) from None
        return
    # numbers (a bool is not one)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _bad(key, shown, ref)
    if ref.type == "int" and not isinstance(v, int):
        raise _bad(key, shown, ref)
    if v in ref.also:
        return
    if math.isnan(v) or (math.isinf(v) and not (ref.inf and v > 0)):
        raise _bad(key, shown, ref)
    if ref.lo is not None and (v < ref.lo or (ref.lo_open and v == ref.lo)):
        raise _bad(key, shown, ref)
    if ref.hi is not None and (v > ref.hi or (ref.hi_open and v == ref.hi)):
        raise _bad(key, shown, ref)


def analysis_params() -> dict:
    """The experiment.params an analysis reads that the schema checks before anything runs:
    {analysis name: {param: Ref}}. (The analysis checks them again when it is run on a store
    with ``--param``.)"""
    from .analysis.profiles import LAYER_CONVENTIONS

    return {
        "micropolar_profile": {  # warpgran.analysis.chapter5
            "layers": Ref("-", " or ".join(map(repr, LAYER_CONVENTIONS)),
                          "the layer convention of the profiles' fit (layers centred on integer heights or with "
                          "edges there)", type="str", choices=LAYER_CONVENTIONS),
            "n_windows": Ref("-", "an integer >= 1 (1: no sub-windows)",
                             "disjoint sub-windows of the averaging window, each fitted on its own", type="int", lo=1),
        },
    }


def check_analysis_params(cfg) -> None:
    """experiment.params of the selected experiment.analysis against :func:`analysis_params`
    (ParameterError naming ``experiment.params.KEY`` and the allowed values); a key that is
    absent takes the analysis' default."""
    exp = cfg.get("experiment")
    if exp is None or not hasattr(exp, "keys"):
        return
    analysis = exp.get("analysis", "generic")
    refs = analysis_params().get(analysis)
    params = exp.get("params")
    if params is None or not hasattr(params, "keys"):
        return
    if analysis == "frictional_flow":
        # the steady-part selection's keys and presets (section 4.3.3), checked by the analysis'
        # own parser (k_n only sets footnote 3's automatic exception, not what is allowed)
        from omegaconf import OmegaConf

        from .analysis.chapter4.flow import frictional_selection

        try:
            plain = OmegaConf.to_container(params, resolve=True)
        except Exception as exc:  # noqa: BLE001 - an interpolation that does not resolve
            raise ParameterError(f"experiment.params is invalid: {exc}") from None
        frictional_selection(plain, math.inf)
    for name, ref in (refs or {}).items():
        if name not in params:
            continue
        key = f"experiment.params.{name}"
        try:
            v = params[name]
        except Exception as exc:  # noqa: BLE001 - an interpolation that does not resolve
            raise ParameterError(f"{key} is invalid: {exc}") from None
        check_value(key, v, ref)


def check_schema(cfg) -> None:
    """Every key of the schema against its :class:`Ref` (type, finiteness, range, choices, list
    length), and the analysis' parameters (:func:`check_analysis_params`), before anything is
    built or written; a key the schema does not have stops too."""
    check_known_keys(cfg)
    for key, ref in references():
        sec, _, name = key.rpartition(".")
        node = cfg.get(sec) if sec else cfg
        if node is None or not hasattr(node, "keys") or name not in node:
            continue
        try:
            v = node[name]
        except Exception as exc:  # noqa: BLE001 - an interpolation that does not resolve
            raise ParameterError(f"{key} is invalid: {exc}") from None
        check_value(key, v, ref)
    if int(cfg.run.fused_block or 32) % 32:
        raise _bad("run.fused_block", cfg.run.fused_block, dict(references())["run.fused_block"])
    check_analysis_params(cfg)


def reference_markdown() -> str:
    """docs/configuration.md: every schema key with its unit, allowed values and meaning."""
    lines = [
        "# Configuration reference",
        "",
        "Every key of warpgran's configuration schema (`warpgran/config.py`), with its unit, the values it",
        "takes and what it means. Units are the thesis' nondimensional ones: lengths in sigma (the largest",
        "disk diameter), time in sqrt(sigma / g), masses in m; wall-clock settings are in seconds.",
        "A value outside its range stops the run before anything is written (exit status 2), with a",
        "message naming the key. Cross-key rules (eta_n < sqrt(2 k_n), dt <= tau_c / 10, t_avg_start <",
        "t_end, ...) are checked by the builders and named the same way.",
        "",
        "Generated by `python -m warpgran.config --reference > docs/configuration.md`; a test holds the",
        "file equal to the generator's output.",
    ]
    cur = None
    for key, ref in references():
        sec = key.rpartition(".")[0] or "top level"
        if sec != cur:
            cur = sec
            lines += ["", f"## {sec}", "", "| key | unit | allowed | meaning |", "|---|---|---|---|"]
        cell = lambda s: s.replace("|", "\\|")  # noqa: E731
        lines.append(f"| `{key}` | {cell(ref.unit)} | {cell(ref.allowed)} | {cell(ref.meaning)} |")
    from .analysis.chapter4.flow import FRICTIONAL_DEFAULTS, SELECTIONS

    lines += ["", "## experiment.params, per analysis", "",
              "The parameters an experiment's analysis (`experiment.analysis`) reads, checked with the schema",
              "before the run; `python -m warpgran.analysis RUN_DIR --param KEY=VALUE` takes the same keys.", "",
              "| analysis | key | unit | allowed | meaning |", "|---|---|---|---|---|"]
    for analysis, refs in analysis_params().items():
        for name, ref in refs.items():
            lines.append(f"| `{analysis}` | `experiment.params.{name}` | {cell(ref.unit)} | {cell(ref.allowed)} "
                         f"| {cell(ref.meaning)} |")
    keys = ", ".join(f"`{k}`" for k in FRICTIONAL_DEFAULTS)
    lines.append(f"| `frictional_flow` | {keys} | - | `selection`: {' or '.join(map(repr, SELECTIONS))}; the "
                 "others as `warpgran.analysis.chapter4.flow.frictional_selection` checks them | the steady-part "
                 "selection of section 4.3.3 (`thesis`) or every flowing sample's whole window (`flowing`) |")
    return "\n".join(lines) + "\n"


def register_configs() -> None:
    """Register the schema with Hydra's ConfigStore (called by the entry point and tests)."""
    from hydra.core.config_store import ConfigStore

    cs = ConfigStore.instance()
    cs.store(name="base_config", node=Config)


# ----------------------------------------------------------------------- scales
def apply_scale(cfg) -> Any:
    """Merge ``cfg.scales[cfg.scale]`` into cfg (an OmegaConf DictConfig) and return the result.

    The experiment's scale presets sit between its file and the command line: a key given on
    the command line (recorded in ``cfg.overrides``) keeps its command-line value.
    """
    from omegaconf import OmegaConf

    scales = cfg.get("scales") or {}
    if cfg.scale not in ("ci", "quick", "thesis"):
        raise ParameterError(f"scale = {cfg.scale!r} is invalid: allowed values are ci, quick, thesis")
    if scales and cfg.scale not in scales:
        raise ParameterError(f"scale = {cfg.scale!r} is not defined by this experiment: it has {sorted(scales)}")
    over = scales.get(cfg.scale, {}) if scales else {}
    if not over:
        return cfg
    merged = OmegaConf.merge(cfg, over)
    for item in cfg.get("overrides") or []:
        key = item.split("=", 1)[0].lstrip("+~")
        if "=" not in item or key.startswith("hydra"):
            continue
        value = OmegaConf.select(cfg, key)
        # value overrides (run.t_end=5, scenario.rho_values=[0.8,1.0]: lists too) win; a group
        # choice (+experiment=x, integrator=ab2) selected a whole node, which the scale refines
        if value is not None and not OmegaConf.is_dict(value):
            OmegaConf.update(merged, key, value, merge=False)
    return merged


# ------------------------------------------------------------------- translation
def make_material(mc) -> M.Material:
    if mc.spec == "restitution":
        for name in ("e_n", "beta"):
            if mc.get(name) is None:
                raise ParameterError(f"material.{name} is missing: spec=restitution needs e_n, beta, k_n, mu")
        try:
            return M.from_restitution(float(mc.e_n), float(mc.beta), float(mc.k_n), float(mc.mu))
        except ParameterError as exc:
            raise ParameterError(f"material.{exc}") from None
    if mc.spec == "springs":
        for name in ("eta_n", "k_t", "eta_t"):
            if mc.get(name) is None:
                raise ParameterError(f"material.{name} is missing: spec=springs needs k_n, eta_n, k_t, eta_t, mu")
        try:
            return M.from_springs(float(mc.k_n), float(mc.eta_n), float(mc.k_t), float(mc.eta_t), float(mc.mu))
        except ParameterError as exc:
            raise ParameterError(f"material.{exc}") from None
    raise ParameterError(f"material.spec = {mc.spec!r} is invalid: allowed values are restitution, springs")



def _floor_mass(sc) -> float:
    """scenario.floor_mass as the scene builders take it (null: an infinite mass)."""
    m = sc.get("floor_mass", 1.0)
    return math.inf if m is None else float(m)

def make_scene(sc, seed: int) -> S.Scene:
    if sc.kind not in SCENARIO_KINDS:
        raise ParameterError(f"scenario.kind = {sc.kind!r} is invalid: allowed values are {', '.join(SCENARIO_KINDS)}")
    try:
        if sc.kind == "slope":
            n = sc.n_flowing
            if sc.rho is not None:
                L = sc.L if sc.floor != "bumpy" else (1.0 + S.FLOOR_GAP) * sc.n_s
                if not sc.rho > 0:
                    raise ParameterError(f"rho = {sc.rho} is invalid: allowed range is rho > 0")
                n = int(round(sc.rho * L))
            if n is None or n < 1:
                raise ParameterError(f"n_flowing = {n} is invalid: allowed range is >= 1")
            return S.slope(
                int(n), float(sc.sin_theta), floor=sc.floor, n_s=sc.n_s, L=sc.L, diameters=tuple(sc.diameters),
                init=sc.init, alpha=float(sc.alpha), rows=int(sc.rows), row_spacing=float(sc.row_spacing),
                seed=seed, name=sc.name, u0=float(sc.u0), omega0=float(sc.omega0),
                floor_mass=_floor_mass(sc),
            )
        if sc.kind == "binary_collision":
            return S.binary_collision(v_rel=float(sc.v_rel), b=float(sc.impact_parameter), spin=tuple(sc.spin),
                                      diameters=tuple(sc.diameters))
        if sc.kind == "ball_on_floor":
            return S.ball_on_floor(v0=float(sc.v0), floor=sc.floor, height=sc.height, g=float(sc.g),
                                   diameter=float(sc.diameters[1]), n_s=int(sc.n_s or 20), floor_mass=_floor_mass(sc))
        for name in ("n_flowing", "L", "Ly"):
            if sc.get(name) is None:
                raise ParameterError(f"{name} is missing: scenario.kind = gas needs n_flowing, L and Ly")
        return S.gas(int(sc.n_flowing), float(sc.L), float(sc.Ly), speed=float(sc.speed),
                     diameters=tuple(sc.diameters), seed=seed)
    except ParameterError as exc:
        msg = str(exc)
        head = msg.split(" ", 1)[0]
        if head in {f.name for f in dataclasses.fields(ScenarioConf)}:
            raise ParameterError(f"scenario.{msg}") from None
        # a geometry that cannot be built: name the keys that make it
        keys = {"slope": ("n_flowing", "rho", "floor", "n_s", "L", "alpha", "init", "rows", "diameters"),
                "gas": ("n_flowing", "L", "Ly", "diameters"), "binary_collision": ("impact_parameter", "diameters"),
                "ball_on_floor": ("floor", "n_s", "height", "diameters")}[sc.kind]
        given = ", ".join(f"scenario.{k} = {_fmt(sc.get(k))}" for k in keys)
        raise ParameterError(f"scenario (kind = {sc.kind}): {msg} ({given})") from None


def replica_table(cfg) -> list[dict]:
    """One row per replica: sin_theta, rho (None: n_flowing) and seed. A grid given by
    scenario.sin_theta_values x scenario.rho_values, each point with run.replicas trials of seeds
    seed, seed + 1, ... (the phase diagram's batch); otherwise run.replicas copies."""
    sc, run = cfg.scenario, cfg.run

    def values(name, single):
        given = sc.get(name)
        if given is None:
            return [sc.get(single)]
        vals = list(given)
        if not vals:
            raise ParameterError(f"scenario.{name} = [] is invalid: allowed a non-empty list of numbers "
                                 f"(or null: scenario.{single} alone)")
        try:
            return [float(v) for v in vals]
        except (TypeError, ValueError):
            raise ParameterError(f"scenario.{name} = {vals} is invalid: allowed a list of numbers") from None

    thetas = values("sin_theta_values", "sin_theta")
    rhos = values("rho_values", "rho")
    rows = []
    for st in thetas:
        for rho in rhos:
            for k in range(int(run.replicas)):
                rows.append({"sin_theta": float(st), "rho": None if rho is None else float(rho),
                             "seed": int(run.seed) + k})
    pt = cfg.get("perturb")
    if pt is not None and pt.get("t") is not None:
        amp = perturb_amplitudes(pt)
        for r, row in enumerate(rows):
            row["perturb_amplitude"] = amp[r % len(amp)]
            if pt.get("paired"):
                row["seed"] = int(run.seed) + r // len(amp)
    return rows


#: the largest velocity-kick amplitude accepted
VELOCITY_KICK_MAX = 50.0


def perturb_amplitudes(pt) -> list[float]:
    """perturb.amplitude as a list of finite floats (ParameterError naming it otherwise)."""
    raw = pt.get("amplitude")
    items = [raw] if isinstance(raw, (int, float, str)) or raw is None else list(raw)
    try:
        amp = [float(v) for v in items]
    except (TypeError, ValueError):
        raise ParameterError(f"perturb.amplitude = {raw} is invalid: allowed a list of numbers") from None
    if not amp or not all(math.isfinite(v) for v in amp):
        raise ParameterError(f"perturb.amplitude = {raw} is invalid: allowed a non-empty list of finite numbers")
    kind = pt.get("kind", "velocity")
    if kind == "velocity" and not all(abs(v) <= VELOCITY_KICK_MAX for v in amp):
        raise ParameterError(f"perturb.amplitude = {raw} is invalid for kind=velocity: allowed |A| <= "
                             f"{VELOCITY_KICK_MAX:g} (the flows here move at ~3-10; a larger kick is a new flow, "
                             "not a perturbation of this one)")
    if kind == "density" and not all(abs(v) < 1 for v in amp):
        raise ParameterError(f"perturb.amplitude = {raw} is invalid for kind=density: allowed |A| < 1 (the relative "
                             "density amplitude; at |A| >= 1 the displacement folds the flow over itself)")
    return amp


def check_perturb(cfg, scene) -> dict | None:
    """The perturbation's settings checked against the run (None when perturb.t is null)."""
    pt = cfg.get("perturb")
    if pt is None or pt.get("t") is None:
        return None
    t = float(pt.t)
    if not (math.isfinite(t) and 0 <= t < float(cfg.run.t_end)):
        raise ParameterError(f"perturb.t = {pt.t} is invalid: allowed range is 0 <= t < run.t_end = {cfg.run.t_end}")
    m = pt.get("mode", 1)
    n_bins = max(1, int(round(scene.L / float(cfg.output.bin_width))))
    m_max = max(1, (n_bins - 1) // 2)  # below the density bins' Nyquist mode, which has no phase
    if not (int(m) == m and 1 <= int(m) <= m_max):
        raise ParameterError(f"perturb.mode = {m} is invalid: allowed integers 1 ... {m_max} "
                             f"(below half the {n_bins} density bins of L = {scene.L:.6g})")
    if cfg.run.get("stop_when", "none") != "none":
        raise ParameterError(f"perturb.t is invalid with run.stop_when = {cfg.run.stop_when}: a run that may stop "
                             "before its kick, or freeze replicas that the kick would wake; allowed: run.stop_when=none")
    if cfg.scenario.get("sin_theta_values") is not None or cfg.scenario.get("rho_values") is not None:
        raise ParameterError("perturb.t is invalid with scenario.sin_theta_values or rho_values: a kicked batch's "
                             "replicas must share their physics (they are grouped by amplitude only); allowed: "
                             "run.replicas copies of one scene")
    kind = pt.get("kind", "velocity")
    if kind not in ("velocity", "density"):
        raise ParameterError(f"perturb.kind = {kind!r} is invalid: allowed velocity, density")
    phase = float(pt.get("phase", 0.0))
    if not math.isfinite(phase):
        raise ParameterError(f"perturb.phase = {pt.phase} is invalid: allowed a finite number (radians)")
    if engine_of(cfg) != "dem":
        raise ParameterError("perturb.t is invalid with engine=event_driven: the kick is built for the soft-disk "
                             "engine; allowed: perturb.t=null, or engine=dem")
    if kind == "density" and cfg.scenario.kind == "gas":
        raise ParameterError("perturb.kind = density is invalid for scenario.kind = gas (periodic in y, which its "
                             "overlap pushes do not handle); allowed: kind=velocity, or a slope")
    if cfg.scenario.kind not in ("slope", "gas"):
        raise ParameterError(f"perturb.t is invalid for scenario.kind = {cfg.scenario.kind}: allowed only for the "
                             "many-disk scenes (slope, gas)")
    amp = perturb_amplitudes(pt)
    paired = bool(pt.get("paired", False))
    if paired and (0.0 not in amp or int(cfg.run.replicas) % len(amp)):
        raise ParameterError(
            f"perturb.paired = true is invalid with perturb.amplitude = {amp} and run.replicas = {cfg.run.replicas}: "
            "allowed when the amplitudes include 0 (the unkicked twin) and run.replicas is a multiple of their number")
    return {"t": t, "kind": kind, "mode": int(m), "amplitude": amp, "phase": phase, "paired": paired}


def engine_of(cfg) -> str:
    """The engine a config runs on: ``engine`` (dem | event_driven); material.k_n = inf is the
    hard-disk limit and selects event_driven (an explicit ``engine=dem`` with it is refused)."""
    eng = cfg.get("engine", "dem") or "dem"
    if eng not in ENGINES:
        raise ParameterError(f"engine = {eng!r} is invalid: allowed values are {', '.join(ENGINES)}")
    k_n = cfg.get("material", {}).get("k_n")
    if k_n is not None and math.isinf(float(k_n)):
        if float(k_n) < 0:
            raise ParameterError(f"material.k_n = {k_n} is invalid: allowed range is k_n > 0")
        explicit = [o for o in (cfg.get("overrides") or []) if o.lstrip("+~").startswith("engine=")]
        if eng == "dem" and any(o.split("=", 1)[1] == "dem" for o in explicit):
            raise ParameterError("material.k_n = inf is invalid for engine=dem: the soft-disk engine needs a finite "
                                 "k_n; allowed: engine=event_driven (the hard-disk model is the k_n -> inf limit)")
        return "event_driven"
    return eng


def check_known_keys(cfg) -> None:
    """A key added with Hydra's ``+`` (``+perturb.amp=1``) that no schema section has stops here,
    named, instead of being ignored."""
    import dataclasses

    top = {f.name: f for f in dataclasses.fields(Config)}
    for name, f in top.items():
        node = cfg.get(name)
        schema = f.default_factory if f.default_factory is not dataclasses.MISSING else None
        if node is None or not (isinstance(schema, type) and dataclasses.is_dataclass(schema)) or not hasattr(node, "keys"):
            continue
        if schema in (ExperimentConf,):  # (an experiment's own keys: params, analysis, ...)
            continue
        allowed = {g.name for g in dataclasses.fields(schema)}
        unknown = sorted(set(node.keys()) - allowed)
        if unknown:
            raise ParameterError(f"{name}.{unknown[0]} is not a setting: allowed keys of {name} are "
                                 f"{', '.join(sorted(allowed))}")


#: an upper estimate of the memory one disk costs (state, neighbour lists, contact history,
#: snapshot buffers), for refusing runs that cannot fit before anything is allocated
BYTES_PER_DISK = 4096


def _memory_bytes() -> int:
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 2**40


def size_estimate(cfg) -> dict:
    """Replicas, disks, density bins and the bytes they need, from the config alone (nothing
    is built): what :func:`check_size` compares with the machine's memory."""
    sc, run = cfg.scenario, cfg.run
    groups = len(sc.get("sin_theta_values") or [0]) * len(sc.get("rho_values") or [0])
    R = groups * int(run.replicas)
    floor_n = int(sc.n_s or 0) if sc.floor == "bumpy" else 0
    if sc.kind == "slope":
        L = (1.0 + S.FLOOR_GAP) * int(sc.n_s or 0) if sc.floor == "bumpy" else float(sc.L or 0.0)
        rhos = [float(r) for r in (sc.get("rho_values") or [sc.rho])] if (sc.get("rho_values") or sc.rho) else []
        n = max([int(round(r * L)) for r in rhos], default=int(sc.n_flowing or 0))
    elif sc.kind == "gas":
        L, n, floor_n = float(sc.L or 0.0), int(sc.n_flowing or 0), 0
    elif sc.kind == "binary_collision":
        L, n, floor_n = 4.0, 2, 0
    else:
        L, n, floor_n = float(S.FLOOR_GAP + 1.0) * int(sc.n_s or 20), 1, int(sc.n_s or 20)
    bins = max(1, int(math.floor(L / float(cfg.output.bin_width)))) if L > 0 else 1
    disks = R * (n + floor_n)
    need = disks * BYTES_PER_DISK + R * bins * 8 * 4  # (a row's density and flux, buffered and stored)
    return {"replicas": R, "disks": disks, "bins": bins, "bytes": need}


def check_size(cfg) -> None:
    """Refuse a run whose replicas x disks or density bins cannot fit in this machine's memory
    (estimated from the config, before anything is allocated), naming the key that makes it large."""
    est = size_estimate(cfg)
    have = _memory_bytes()
    if est["bytes"] <= have:
        return
    disk_part = est["disks"] * BYTES_PER_DISK
    if disk_part < est["bytes"] - disk_part:
        key, value = "output.bin_width", cfg.output.bin_width
    elif int(cfg.run.replicas) > 1 and est["replicas"] >= est["disks"] / max(1, est["replicas"]):
        key, value = "run.replicas", cfg.run.replicas
    else:
        key, value = ("scenario.rho" if cfg.scenario.get("rho") is not None else "scenario.n_flowing",
                      cfg.scenario.get("rho") if cfg.scenario.get("rho") is not None else cfg.scenario.n_flowing)
    raise ParameterError(
        f"{key} = {value} is invalid here: the run needs about {est['bytes'] / 2**30:.3g} GiB ({est['replicas']} "
        f"replicas, {est['disks']} disks at ~{BYTES_PER_DISK} B, {est['bins']} density bins per replica), more than "
        f"this machine's {have / 2**30:.3g} GiB; allowed: a smaller run (fewer replicas or disks, wider bins)")


#: the most steps allowed between two time-series rows (each row is a progress line)
MAX_STEPS_PER_ROW = 10**8


def check_cadence(cfg, dt: float, steps: bool = True) -> None:
    """The output cadence in steps of ``dt``: refuse one whose first row (and first progress
    line) lies more than MAX_STEPS_PER_ROW steps away (``steps``: the DEM's; the event-driven
    engine's dt is a counter unit), and a run too short for its analysis (fewer than three
    rows, or fewer than two in the averaging window)."""
    every, t_end = float(cfg.output.every), float(cfg.run.t_end)
    total = int(round(t_end / dt))
    n_every = max(1, int(round(every / dt)))
    first = min(n_every, total)
    if steps and first > MAX_STEPS_PER_ROW:
        key = "output.every" if n_every <= total else "run.t_end"
        raise ParameterError(
            f"{key} = {cfg.output.every if key == 'output.every' else cfg.run.t_end} is invalid: the first row (and "
            f"progress line) would come after {first:.3g} steps of dt = {dt:g}; allowed range is <= "
            f"{MAX_STEPS_PER_ROW:.0e} steps between rows (output.every <= {MAX_STEPS_PER_ROW * dt:.3g})")
    if total < 1:
        raise ParameterError(f"run.t_end = {cfg.run.t_end} is invalid: shorter than one step (dt = {dt:g}); allowed "
                             f"range is t_end >= dt")
    analysis = cfg.experiment.get("analysis", "generic")
    if analysis == "none":
        return
    steps = list(range(0, total + 1, n_every))
    if steps[-1] != total:
        steps.append(total)
    in_window = [k for k in steps if k * dt >= float(cfg.run.t_avg_start)]
    if len(steps) < 3 or len(in_window) < 2:
        raise ParameterError(
            f"run.t_end = {cfg.run.t_end} is invalid: too short to analyse ({len(steps)} rows of output.every = "
            f"{cfg.output.every}, {len(in_window)} from run.t_avg_start = {cfg.run.t_avg_start}); allowed: at least "
            "3 rows and 2 in the averaging window (a longer run.t_end, a smaller output.every, or "
            "experiment.analysis=none)")


def check_analysis(cfg) -> None:
    """experiment.analysis must name a registered analysis."""
    from .analysis import ANALYSES, _register_chapters

    _register_chapters()
    name = cfg.experiment.get("analysis", "generic")
    if name not in ANALYSES:
        raise ParameterError(f"experiment.analysis = {name!r} is invalid: allowed values are "
                             f"{', '.join(sorted(ANALYSES))}")


def build(cfg):
    """(scene, materials, simulation kwargs) from a composed, scaled config. Raises
    ParameterError naming the parameter, before anything is allocated on a device.
    For ``engine=event_driven`` the material is None (the hard-disk model is built by
    :func:`warpgran.event_driven.from_config`, which calls this for the scene)."""
    check_schema(cfg)
    run, integ = cfg.run, cfg.integrator
    if not 0 <= run.t_avg_start < run.t_end:
        raise ParameterError(f"run.t_avg_start = {run.t_avg_start} is invalid: allowed range is [0, t_end)")
    check_size(cfg)
    from .workers import check_workers

    check_workers(run.get("workers"))
    mat = make_material(cfg.material) if engine_of(cfg) == "dem" else None
    table = replica_table(cfg)
    scenes = []
    for row in table:
        sc = cfg.scenario.copy()
        sc.sin_theta, sc.rho = row["sin_theta"], row["rho"]
        scenes.append(make_scene(sc, row["seed"]))
    scene = scenes[0] if len(scenes) == 1 else S.Scene.stack(scenes)
    kwargs = dict(
        integrator=integ.name, dt=run.dt, device=run.device, precision=run.precision, sliding=integ.sliding,
        skin=float(integ.skin), block=int(run.block), force_dt=bool(run.force_dt),
        allow_coarse_float32=bool(run.get("allow_coarse_float32", False)),
        path=str(run.get("path", "auto")), tangential=integ.get("tangential"),
        fused=str(run.get("fused", "auto")),
        fused_block=None if run.get("fused_block") is None else int(run.fused_block),
    )
    return scene, mat, kwargs


def to_container(cfg) -> dict:
    from omegaconf import OmegaConf

    return OmegaConf.to_container(cfg, resolve=True)


def main(argv=None) -> int:
    """``python -m warpgran.config --reference``: print docs/configuration.md."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m warpgran.config", description="warpgran's configuration schema")
    p.add_argument("--reference", action="store_true", help="print the configuration reference (Markdown)")
    a = p.parse_args(argv)
    if not a.reference:
        p.print_help()
        return 0
    print(reference_markdown(), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

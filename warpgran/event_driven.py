"""The inelastic hard-disk model (thesis section 3.2) simulated event by event.

Disks are rigid; collisions are instantaneous and follow the binary rule of eqs. 3.9-3.15 (e_n,
beta, mu with the switch at gamma_0), evaluated by :func:`warpgran.analysis.ihs.impulse_core`,
the same function the chapter 4 oracle uses. Between events every disk moves on an exact
parabola under its replica's gravity g (sin theta, -cos theta) (section 4.3). Scenes are the
DEM's :class:`warpgran.scene.Scene` objects (flat floor y = 0, the bumpy floor of fixed disks,
no floor; periodic in x with period L, optionally in y; polydisperse; replicas), so the same
scene runs in both engines.

Events (a heap, ``heapq``, with lazy invalidation: each disk carries an event counter that every
change of its trajectory increments; a popped event whose counters differ from the disks' is
stale and dropped):

* disk-disk collision. Gravity is common to two free disks, so their relative motion is linear
  and the contact time is the root of a quadratic, ``|d + dv t| = (sigma_i + sigma_j)/2``. When
  one of them is in a sustained-contact state (below) its acceleration differs and the distance
  condition is a quartic in t;
* disk - flat floor: ``y(t) = r`` (quadratic);
* disk - fixed floor disk: ``|d + v t + g t^2/2| = r + r_f``, a quartic. It is solved by
  :func:`_quartic_entry`: the real roots of the cubic f'(t) (closed form) cut t > 0 into pieces on
  which f is monotone; the first piece where f falls from >= 0 to < 0 brackets the contact, which
  a safeguarded Newton iteration (bisection fallback) converges to round-off. This is exact up to
  round-off (no time step, no sampling) and ~10x faster than ``numpy.roots`` (40 us a call).
  Bodies in contact (f(0) <= 0, round-off) that part come back when f returns to f(0)
  (:func:`_cubic_entry`), and a disk pressed into a bump leaves it at >= LIFT |g| t_c, so that
  a contact is never missed and micro-bounces never stall the clock; a safety net
  (:meth:`EventDrivenSimulation._check`) stops the run if a disk is ever below or inside the floor;
* cell crossing. Cells of width >= the largest contact distance tile the periodic x (and y if
  periodic; open y rows are hashed in a dict). A disk is predicted against the disks of the 3 x 3
  cells around it; when it crosses into a new cell only the newly adjacent row of cells is
  added. Every event then costs O(log N) (heap) plus O(number of neighbours): the scheme of
  M. Isobe, Int. J. Mod. Phys. C 10, 1281 (1999) (thesis ref. [12]), with delayed states:
  a disk's state is stored at the time of its last event and advanced only when it is touched;
* the end of sliding of a disk in sustained contact with the flat floor (below).

Inelastic collapse (section 4.2) and what is done about it:

* **Detection.** Each disk counts its consecutive collisions that follow its previous one by less
  than ``t_c``. When the count reaches ``collapse_count`` the disk is in a collapse: an episode is
  recorded (time, the disks and floor bodies involved, number of collisions) and logged; it
  grows while the disk keeps colliding that fast. With ``tc_model=False`` (the pure hard-disk
  model) the run stops with :class:`InelasticCollapse` (a :class:`SimulationError`), as the
  thesis' event-driven runs did: "the dynamics cannot go beyond this point without additional
  assumption" (section 3.2).
* **TC model** (S. Luding and S. McNamara, Granular Matter 1, 113 (1998)): a disk-disk collision
  in which one of the partners collided less than ``t_c`` before is elastic in the normal
  direction (e_n -> 1); a floor collision is elastic (e_w -> 1) when the disk collided with the
  same floor body (the flat floor, floor disk k) less than t_c before, so that a disk in TC
  contact with floor disk k strikes floor disk k+1 with e_w, a new contact, as in the DEM
  (:meth:`EventDrivenSimulation._tc_contact`). The tangential rule (beta, mu) is kept, so a disk
  that bounces ever faster on a bump keeps its normal bounce (it cannot collapse) while its
  contact-point slip decays, i.e. it rolls; Luding and McNamara used smooth spheres, for which
  this is their rule. t_c plays the part of a contact duration (the DEM's tau_c): the model is
  the hard-disk model for t_c -> 0.
* **Sustained contact on the flat floor.** A floor collision that leaves the disk with a normal
  speed below ``v_rest``, or that follows a flat-floor collision of the same disk by less than
  t_c (a bounce the TC model would make elastic for ever), puts it on the floor (y = r, v_y = 0; the lost energy is at most
  m v_rest^2 / 2): it then slides under gravity with Coulomb friction mu m g cos theta opposing
  the slip s = v_x + r omega, until s = 0 (an event), then rolls (a = 2/3 g sin theta) if
  |tan theta| <= 3 mu, else keeps sliding; all closed-form parabolas. A collision that gives it
  v_y > 0 launches it; one that pushes it into the floor is followed at once by a floor collision.
* **Rest in a pocket of the bumpy floor.** A disk in a collapse episode whose recent partners are
  two neighbouring floor disks, whose kinetic energy is below m v_rest^2 / 2 and which lies
  within ``pocket_tol`` of the pocket's equilibrium point is put at rest there (when the tilt is
  inside the cone of the two contact normals, so that the pocket holds it without friction). It
  stays until a collision moves it.

Observables are those of the DEM (``docs/store.md``), with the step counter in units of
``step_unit`` (the store's ``dt``): a collision counts once for each disk of a pair
(``begun_pp``) or once against the floor (``begun_floor``); contact "steps" are time spent in
sustained contact with the floor plus the intervals shorter than t_c between two collisions of a
disk (TC contacts), in units of step_unit; ``energy_sum`` is the exact time integral of each
disk's kinetic energy (eq. 6.4, translational + rotational) over the parabolas, / step_unit. So
``E = d energy_steps / (N d step)`` and ``N_c = d collisions_pp / (N d time)`` read the same as for
a DEM run, and :mod:`warpgran.analysis.chapter4` works on both.

Units: sigma = m = g = 1 (largest disk), masses d^2, I = m d^2 / 8, as the DEM.
"""

from __future__ import annotations

import dataclasses
import heapq
import json
import logging
import math
import time as _time

import numpy as np

from .analysis.ihs import impulse_core, wall_reduced_masses
from .engine import Observables as _EngineObservables
from .engine import SimulationError
from .material import ParameterError, WallCollision, from_restitution
from .scene import Scene

__all__ = [
    "HardDiskModel",
    "EventDrivenSimulation",
    "InelasticCollapse",
    "Observables",
    "ANALYSES_SUPPORTED",
    "from_config",
    "benchmark",
]

log = logging.getLogger("warpgran")

INF = math.inf
FREE, SLIDE, ROLL, POCKET = 0, 1, 2, 3
MODE_NAMES = ("free", "sliding on the floor", "rolling on the floor", "at rest in a pocket")
EV_PP, EV_FLAT, EV_FDISK, EV_CROSS, EV_SLIP = 0, 1, 2, 3, 4
FLAT = -1  # partner code of the flat floor; floor disk k is -2 - k

#: analyses that read only what the event-driven store provides
ANALYSES_SUPPORTED = ("none", "generic", "stiffness_metrics", "collisional_flow", "single_particle", "bouncing_ball")


class InelasticCollapse(SimulationError):
    """The pure hard-disk model met inelastic collapse (``tc_model=False``). ``episode`` holds the
    report: time, disks, partners, number of collisions."""

    def __init__(self, message: str, episode: dict):
        super().__init__(message)
        self.episode = episode


def _require(cond: bool, name: str, value, allowed: str) -> None:
    if not cond:
        raise ParameterError(f"{name} = {value!r} is invalid: allowed range is {allowed}")


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


@dataclasses.dataclass(frozen=True)
class HardDiskModel:
    """Parameters of the inelastic hard-disk model (section 3.2) and of its collapse remedy.

    Attributes:
        e_n: normal restitution of disk-disk collisions, 0 <= e_n <= 1 (eq. 3.9).
        beta: tangential restitution, -1 <= beta <= 1 (eq. 3.12); -1 with mu = 0: smooth disks.
        mu: Coulomb friction of a collision (eq. 3.10) and of sustained floor contact, >= 0.
        e_w: normal restitution against the floor, 0 <= e_w <= 1; None: the DEM's own floor
            restitution in its hard-sphere limit at this e_n, beta (Appendix B; k_n-independent:
            0.778 for e_n = beta = 0.7 on the flat floor and on a floor disk of the same mass),
            per disk mass for a bumpy floor.
        beta_w: tangential restitution against the floor, -1 <= beta_w <= 1; None: the DEM's
            (:func:`warpgran.material.wall_collision`).
        t_c: the TC model's time (Luding and McNamara 1998), > 0: a collision within t_c of a
            partner's previous one is elastic in the normal direction; also the window of the
            collapse detection.
        tc_model: False: the pure hard-disk model; a detected collapse stops the run.
        collapse_count: consecutive collisions closer than t_c that make a collapse episode, >= 2.
        v_rest: flat floor: below this normal take-off speed the disk stays on the floor
            (sustained contact); bumpy floor: the speed scale of rest in a pocket; >= 0 (0: never).
        pocket_tol: largest distance from a pocket's equilibrium point at which a disk is put
            at rest there, >= 0 (0: never).
        step_unit: the time unit of the store's step counters (its ``dt``), > 0.
    """

    e_n: float
    beta: float
    mu: float
    e_w: float | None = None
    beta_w: float | None = None
    t_c: float = 1e-3
    tc_model: bool = True
    collapse_count: int = 10
    v_rest: float = 1e-3
    pocket_tol: float = 1e-3
    step_unit: float = 1e-6

    #: the hard-disk model is the k_n -> inf limit: no contact duration
    k_n = math.inf
    tau_c = 0.0
    tau_w = 0.0
    eta_n = None

    def __post_init__(self):
        p = "event_driven."
        for name in ("e_n", "beta", "mu"):
            _require(_finite(getattr(self, name)), "material." + name, getattr(self, name), "a finite number")
        _require(0.0 <= self.e_n <= 1.0, "material.e_n", self.e_n, "0 <= e_n <= 1 (eq. 3.9)")
        _require(-1.0 <= self.beta <= 1.0, "material.beta", self.beta, "-1 <= beta <= 1 (eq. 3.12)")
        _require(self.mu >= 0.0, "material.mu", self.mu, "mu >= 0 (eq. 3.10)")
        if self.e_w is not None:
            _require(_finite(self.e_w) and 0.0 <= self.e_w <= 1.0, p + "e_w", self.e_w, "0 <= e_w <= 1, or null")
        if self.beta_w is not None:
            _require(_finite(self.beta_w) and -1.0 <= self.beta_w <= 1.0, p + "beta_w", self.beta_w,
                     "-1 <= beta_w <= 1, or null")
        if self.e_w is None and self.e_n == 0.0:
            raise ParameterError(f"{p}e_w = None is invalid for e_n = 0: the DEM floor restitution needs e_n > 0; "
                                 "allowed: give e_w in [0, 1]")
        if self.beta_w is None and not (self.beta == -1.0 or 0.0 < self.beta <= 1.0):
            raise ParameterError(f"{p}beta_w = None is invalid for beta = {self.beta}: the DEM's floor restitution "
                                 "exists for 0 < beta <= 1 or beta = -1 (eq. 3.23); allowed: give beta_w in [-1, 1]")
        _require(_finite(self.t_c) and self.t_c > 0.0, p + "t_c", self.t_c,
                 "t_c > 0 (the TC model's time; e.g. 1e-3, far below the flight times)")
        _require(isinstance(self.tc_model, bool), p + "tc_model", self.tc_model, "true or false")
        _require(isinstance(self.collapse_count, int) and self.collapse_count >= 2, p + "collapse_count",
                 self.collapse_count, "an integer >= 2")
        _require(_finite(self.v_rest) and self.v_rest >= 0.0, p + "v_rest", self.v_rest, "v_rest >= 0")
        _require(_finite(self.pocket_tol) and self.pocket_tol >= 0.0, p + "pocket_tol", self.pocket_tol,
                 "pocket_tol >= 0")
        _require(_finite(self.step_unit) and 0.0 < self.step_unit <= 1e-2, p + "step_unit", self.step_unit,
                 "0 < step_unit <= 1e-2 (the store's counters count time in this unit)")

    # ---- what the analyses read from a "material" ------------------------------------------
    def wall_coefficients(self, m_i: float = 1.0, m_f: float | None = None) -> tuple[float, float]:
        """(e_w, beta_w) of a disk of mass m_i against the flat floor (m_f None) or a floor disk of
        nominal mass m_f: the given values, or the DEM's k_n -> inf limit (material.wall_collision,
        which does not depend on k_n at fixed e_n, beta)."""
        if self.e_w is not None and self.beta_w is not None:
            return float(self.e_w), float(self.beta_w)
        dem = from_restitution(self.e_n, self.beta, 1.0, self.mu)
        w = dem.wall(m_i=m_i, m_f=m_f)
        return (float(self.e_w) if self.e_w is not None else w.e,
                float(self.beta_w) if self.beta_w is not None else w.beta)

    def wall(self, m_i: float = 1.0, m_f: float | None = None) -> WallCollision:
        """The floor collision of a unit disk, as :meth:`warpgran.material.Material.wall` (tau = 0)."""
        e, b = self.wall_coefficients(m_i, m_f)
        return WallCollision(tau=0.0, e=e, beta=b, q=1.0 if m_f is None else 2.0 * m_f / (m_i + m_f))

    @property
    def v_c(self) -> float:
        """The flat-floor rest threshold: the part the DEM's critical impact velocity (Appendix B)
        plays, here a parameter."""
        return self.v_rest

    def store_attrs(self) -> dict:
        e_w, b_w = self.wall_coefficients()
        return {"model": "inelastic hard disks (event-driven)", "k_n": None, "eta_n": None, "k_t": None,
                "eta_t": None, "mu": self.mu, "e_n": self.e_n, "beta": self.beta, "tau_c": 0.0, "tau_w": 0.0,
                "e_w": e_w, "beta_w": b_w, "e_w_given": self.e_w, "beta_w_given": self.beta_w, "t_c": self.t_c,
                "tc_model": self.tc_model, "collapse_count": self.collapse_count, "v_rest": self.v_rest,
                "pocket_tol": self.pocket_tol}

    def describe(self) -> str:
        e_w, b_w = self.wall_coefficients()
        return (f"hard disks: e_n={self.e_n:.6g} beta={self.beta:.6g} mu={self.mu:.6g} e_w={e_w:.6g} "
                f"beta_w={b_w:.6g} t_c={self.t_c:.3g} tc_model={self.tc_model} v_rest={self.v_rest:.3g}")


Observables = _EngineObservables  # the same per-disk accumulators as the DEM's


def _fold(d: float, period: float) -> float:
    """Minimum image of a coordinate difference (|d| < period on entry), as kernels.fold."""
    if d > 0.5 * period:
        return d - period
    if d < -0.5 * period:
        return d + period
    return d


# ----------------------------------------------------------------------------- root finding
def _sign(v: float) -> float:
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def _cross_time(C: float, B: float, A: float, up: bool) -> float:
    """First t > 0 at which p(t) = C + B t + A t^2 crosses 0 upwards (up) or downwards; 0 if p is
    at or already past 0 (round-off) and moving on across; inf if never."""
    if up:
        if C >= 0.0 and (B > 0.0 or (B == 0.0 and A > 0.0)):
            return 0.0
    elif C <= 0.0 and (B < 0.0 or (B == 0.0 and A < 0.0)):
        return 0.0
    if A == 0.0:
        if B == 0.0:
            return INF
        t = -C / B
        return t if t > 0.0 and ((B > 0.0) == up) else INF
    D = B * B - 4.0 * A * C
    if D < 0.0:
        return INF
    sq = math.sqrt(D)
    q = -0.5 * (B + (sq if B >= 0.0 else -sq))
    best = INF
    for t in ((q / A), (C / q if q != 0.0 else INF)):
        if 0.0 < t < best:
            d = 2.0 * A * t + B
            if (d > 0.0) if up else (d < 0.0):
                best = t
    return best


def _cubic_roots(a: float, b: float, c: float, d: float) -> list:
    """Real roots of a t^3 + b t^2 + c t + d (a != 0), closed form (trigonometric / Cardano)."""
    b, c, d = b / a, c / a, d / a
    q = (3.0 * c - b * b) / 9.0
    r = (9.0 * b * c - 27.0 * d - 2.0 * b * b * b) / 54.0
    disc = q * q * q + r * r
    sh = -b / 3.0
    if disc > 0.0:
        s = math.sqrt(disc)
        return [sh + math.copysign(abs(r + s) ** (1.0 / 3.0), r + s) + math.copysign(abs(r - s) ** (1.0 / 3.0), r - s)]
    if q == 0.0:
        return [sh]
    th = math.acos(max(-1.0, min(1.0, r / math.sqrt(-q * q * q))))
    m = 2.0 * math.sqrt(-q)
    return [sh + m * math.cos(th / 3.0), sh + m * math.cos((th + 2.0 * math.pi) / 3.0),
            sh + m * math.cos((th + 4.0 * math.pi) / 3.0)]


def _quartic_entry(c4: float, c3: float, c2: float, c1: float, c0: float) -> float:
    """First t > 0 at which f(t) = c4 t^4 + c3 t^3 + c2 t^2 + c1 t + c0 (c4 > 0) falls through 0,
    i.e. two bodies whose squared distance minus contact distance squared is f come into contact;
    0 if they overlap (round-off) and approach; inf if never.

    The real roots of f' (a cubic, :func:`_cubic_roots`) cut t > 0 into pieces on which f is
    monotone; the first piece whose ends have f >= 0 and f < 0 holds the root, found by Newton
    steps kept inside the bracket (bisection when a step leaves it). Beyond the last critical
    point f grows (c4 > 0), so no later contact exists.
    """
    if c0 <= 0.0:
        if c1 < 0.0:
            return 0.0
        # In contact (c0 < 0: overlap by round-off, as after a collision) and not approaching.
        # The test below "f falls from >= 0" would miss the return when the bodies part by less
        # than |c0| (a normal speed below ~1e-8, a disk nearly resting on a bump): the disk then
        # passed through the floor disk. Measure from the present depth instead: f = c0 + t h(t).
        if c1 == 0.0:
            if c2 < 0.0 or (c2 == 0.0 and c3 < 0.0):
                return 0.0
            return _cross_time(c2, c3, c4, up=False)  # h / t = c2 + c3 t + c4 t^2
        return _cubic_entry(c4, c3, c2, c1)
    crit = sorted(t for t in _cubic_roots(4.0 * c4, 3.0 * c3, 2.0 * c2, c1) if t > 0.0)
    a, fa = 0.0, c0
    for b in crit:
        fb = (((c4 * b + c3) * b + c2) * b + c1) * b + c0
        if fa >= 0.0 and fb < 0.0:
            t = a
            lo, hi = a, b
            for _ in range(60):
                f = (((c4 * t + c3) * t + c2) * t + c1) * t + c0
                if f > 0.0:
                    lo = t
                else:
                    hi = t
                    if f == 0.0:
                        break
                fp = ((4.0 * c4 * t + 3.0 * c3) * t + 2.0 * c2) * t + c1
                tn = t - f / fp if fp < 0.0 else 0.5 * (lo + hi)
                if not (lo < tn < hi):
                    tn = 0.5 * (lo + hi)
                if abs(tn - t) <= 4e-16 * max(abs(t), 1e-300) or hi - lo <= 4e-16 * hi:
                    t = tn
                    break
                t = tn
            return t
        a, fa = b, fb
    return INF


def _cubic_entry(c3: float, c2: float, c1: float, c0: float) -> float:
    """First t > 0 at which h(t) = c3 t^3 + c2 t^2 + c1 t + c0 (c3 > 0, h(0) = c0 > 0) falls
    through 0, or inf: :func:`_quartic_entry`'s bracketing, with the roots of the quadratic h'."""
    A, B, C = 3.0 * c3, 2.0 * c2, c1
    D = B * B - 4.0 * A * C
    crit = []
    if D > 0.0:
        sq = math.sqrt(D)
        q = -0.5 * (B + (sq if B >= 0.0 else -sq))
        crit = sorted(t for t in (q / A, C / q if q != 0.0 else -1.0) if t > 0.0)
    a, fa = 0.0, c0
    for b in crit:
        fb = ((c3 * b + c2) * b + c1) * b + c0
        if fa >= 0.0 and fb < 0.0:
            t, lo, hi = a, a, b
            for _ in range(60):
                f = ((c3 * t + c2) * t + c1) * t + c0
                if f > 0.0:
                    lo = t
                else:
                    hi = t
                    if f == 0.0:
                        break
                fp = (3.0 * c3 * t + 2.0 * c2) * t + c1
                tn = t - f / fp if fp < 0.0 else 0.5 * (lo + hi)
                if not (lo < tn < hi):
                    tn = 0.5 * (lo + hi)
                if abs(tn - t) <= 4e-16 * max(abs(t), 1e-300) or hi - lo <= 4e-16 * hi:
                    t = tn
                    break
                t = tn
            return t
        a, fa = b, fb
    return INF


def _contact_time(dx, dy, dvx, dvy, dax, day, R):
    """Time until two bodies at relative position (dx, dy), velocity (dvx, dvy) and constant
    relative acceleration (dax, day) come to the distance R (approaching), or inf."""
    if dax == 0.0 and day == 0.0:
        b = dx * dvx + dy * dvy
        if b >= 0.0:
            return INF
        c = dx * dx + dy * dy - R * R
        if c <= 0.0:
            return 0.0
        a = dvx * dvx + dvy * dvy
        disc = b * b - a * c
        if disc <= 0.0:
            return INF
        return c / (-b + math.sqrt(disc))
    sx, sy = 0.5 * dax, 0.5 * day
    return _quartic_entry(sx * sx + sy * sy, 2.0 * (dvx * sx + dvy * sy),
                          dvx * dvx + dvy * dvy + 2.0 * (dx * sx + dy * sy), 2.0 * (dx * dvx + dy * dvy),
                          dx * dx + dy * dy - R * R)


# ----------------------------------------------------------------------------- the engine
class EventDrivenSimulation:
    """Hard disks of a :class:`~warpgran.scene.Scene`, event by event (see the module docstring).

    The read-out follows :class:`warpgran.engine.Simulation` (``run(steps)``, ``time``, ``step``,
    ``dt``, ``state()``, ``kinetic_energy()``, ``observables()``, ``checkpoint()``/``restore()``,
    ``wall_time``, ``physics``) so that :func:`warpgran.run.simulate` drives both; ``dt`` is
    ``model.step_unit``, the unit of the step counter, not a time step. ``run_until(t)`` advances
    to a time. ``collapses`` lists the collapse episodes; ``report()`` the event statistics.

    Args:
        scene: initial condition; disks must not overlap each other or the floor.
        model: :class:`HardDiskModel`.
        log_collisions: keep (time, i, partner) of every collision in ``collision_log``
            (partner >= 0 a disk, -1 the flat floor, -2 - k floor disk k); for tests.
    """

    def __init__(self, scene: Scene, model: HardDiskModel, log_collisions: bool = False):
        if not isinstance(model, HardDiskModel):
            raise ParameterError("model must be a HardDiskModel")
        self.scene, self.model = scene, model
        n = scene.n
        self.n = n
        self.L = float(scene.L)
        self.Ly = None if scene.Ly is None else float(scene.Ly)
        fl = scene.floor
        self.floor_kind = fl.kind
        d = scene.diameter.astype(float)
        self.r = (0.5 * d).tolist()
        self.sig = d.tolist()
        self.m = scene.mass.astype(float).tolist()
        self.I = scene.inertia.astype(float).tolist()
        self.rep = scene.replica.astype(int).tolist()
        grav = scene.gravity[scene.replica]
        self.gx = grav[:, 0].astype(float).tolist()
        self.gy = grav[:, 1].astype(float).tolist()
        self.g_abs = np.hypot(grav[:, 0], grav[:, 1]).astype(float).tolist()
        if fl.kind != "none" and np.any(grav[:, 1] >= 0):
            raise ParameterError("gravity must point into the floor (g_y < 0) for a scene with a floor")
        if scene.overlaps(tol=1e-12):
            i, j, o = scene.overlaps(tol=1e-12)[0]
            raise ParameterError(f"hard disks may not overlap: disk {i} and {'the floor' if j < 0 else j} by {o:.3g}")
        # walls: per disk (e_w, beta_w, M, M'), eq. 3.14 with the floor's mass -> inf
        self.ew, self.bw = [], []
        mf = fl.mass if fl.kind == "bumpy" else None
        for i in range(n):
            e, b = model.wall_coefficients(self.m[i], mf)
            self.ew.append(e)
            self.bw.append(b)
        Mw, Mpw = wall_reduced_masses(np.asarray(self.m), d, np.asarray(self.I))
        self.Mw, self.Mpw = np.asarray(Mw, float).tolist(), np.asarray(Mpw, float).tolist()
        # cells
        reach = float(d.max())
        if fl.kind == "bumpy":
            reach = max(reach, 0.5 * (float(d.max()) + fl.diameter))
        self.ncx = int(math.floor(self.L / reach))
        if self.ncx < 4:
            raise ParameterError(f"L = {self.L} is invalid for the event-driven engine: allowed L >= 4 x the largest "
                                 f"contact distance ({4 * reach:.4g}), so that neighbouring cells see one image")
        self.w = self.L / self.ncx
        if self.Ly is not None:
            self.ncy = int(math.floor(self.Ly / reach))
            if self.ncy < 4:
                raise ParameterError(f"Ly = {self.Ly} is invalid for the event-driven engine: allowed Ly >= "
                                     f"{4 * reach:.4g}")
            self.h = self.Ly / self.ncy
        else:
            self.ncy, self.h = 0, reach
        # floor disks by column (all at y = 0, row 0)
        self.fx = []
        self.fr = 0.5 * fl.diameter if fl.kind == "bumpy" else 0.0
        self.fcol: dict[int, list] = {}
        if fl.kind == "bumpy":
            self.fx = fl.disk_positions()[:, 0].astype(float).tolist()
            self.fspacing = float(fl.spacing)
            for k, xk in enumerate(self.fx):
                self.fcol.setdefault(int(xk // self.w) % self.ncx, []).append(k)
        self._init_state(scene.x[:, 0].astype(float), scene.x[:, 1].astype(float), scene.v[:, 0].astype(float),
                         scene.v[:, 1].astype(float), scene.omega.astype(float))
        self.log_collisions = log_collisions
        self.collision_log: list = []
        self.wall_time = 0.0
        self.physics = {"engine": "event_driven", "floor": fl.kind, "tc_model": model.tc_model, "t_c": model.t_c,
                        "tangential": bool(model.mu > 0 and model.beta != -1.0), "precision": "float64",
                        "integrator": "none (exact parabolas between events)"}
        self.device = "cpu (pure Python event-driven)"
        self.precision = "float64"
        self.dt = float(model.step_unit)
        self._rebuild()

    # ------------------------------------------------------------------ state
    def _init_state(self, x, y, vx, vy, om):
        n = self.n
        self.t = 0.0
        self.t0 = [0.0] * n
        self.x, self.y = list(map(float, np.mod(x, self.L))), list(map(float, y))
        if self.Ly is not None:
            self.y = list(map(float, np.mod(y, self.Ly)))
        self.vx, self.vy, self.om = list(map(float, vx)), list(map(float, vy)), list(map(float, om))
        self.ax, self.ay = list(self.gx), list(self.gy)
        self.al = [0.0] * n
        self.mode = [FREE] * n
        self.nwrap = [0] * n
        self.cnt = [0] * n
        self.tlast = [-INF] * n
        self.plast = [None] * n
        self.tpair = [{} for _ in range(n)]
        self.nq = [0] * n
        self.hist = [[] for _ in range(n)]
        self.ep_of = [None] * n
        self.collapses: list = []
        self.c_pp = [0] * n
        self.c_fl = [0] * n
        self.t_pp = [0.0] * n
        self.t_fl = [0.0] * n
        self.t_multi = [0.0] * n
        self.e_int = [0.0] * n
        self.n_events = 0
        self.n_collisions = 0
        self.n_stale = 0
        self.n_tc = 0
        self.n_rest = 0
        self.t_first_rest = None
        self.n_pocket = 0
        self.n_lift = 0
        self.n_crossings = 0
        self.steps_done = 0

    def _rebuild(self):
        """Cells and the event queue from the current (synchronised) state. A cell is a dict
        used as an insertion-ordered set, so that its members' order, and with it the order in
        which events are predicted and pushed (their tie-breaking sequence numbers), can be
        checkpointed and restored exactly."""
        self.cells: dict = {}
        self.cx = [0] * self.n
        self.cy = [0] * self.n
        for i in range(self.n):
            cx = int(self.x[i] // self.w) % self.ncx
            cy = int(math.floor(self.y[i] / self.h))
            if self.Ly is not None:
                cy %= self.ncy
            self.cx[i], self.cy[i] = cx, cy
            self.cells.setdefault((self.rep[i], cx, cy), {})[i] = None
        self.heap: list = []
        self.seq = 0
        for i in range(self.n):
            if self.mode[i] in (SLIDE, ROLL):
                self._set_floor_mode(i)
            self._predict(i)

    @property
    def step(self) -> int:
        return self.steps_done

    @property
    def time(self) -> float:
        return self.steps_done * self.dt

    def _sync(self, i: int, t: float) -> None:
        """Advance disk i along its parabola to time t (exact), accumulating its integrals."""
        dt = t - self.t0[i]
        if dt == 0.0:
            return
        vx, vy, om, ax, ay, al = self.vx[i], self.vy[i], self.om[i], self.ax[i], self.ay[i], self.al[i]
        m, I = self.m[i], self.I[i]
        dt2 = dt * dt
        self.e_int[i] += 0.5 * m * ((vx * vx + vy * vy) * dt + (vx * ax + vy * ay) * dt2
                                    + (ax * ax + ay * ay) * dt2 * dt / 3.0) \
            + 0.5 * I * (om * om * dt + om * al * dt2 + al * al * dt2 * dt / 3.0)
        self.x[i] += vx * dt + 0.5 * ax * dt2
        self.y[i] += vy * dt + 0.5 * ay * dt2
        self.vx[i] = vx + ax * dt
        self.vy[i] = vy + ay * dt
        self.om[i] = om + al * dt
        if self.mode[i] != FREE:
            self.t_fl[i] += dt
        self.t0[i] = t

    def _push(self, t, kind, i, j):
        self.seq += 1
        heapq.heappush(self.heap, (t, self.seq, kind, i, j, self.cnt[i], self.cnt[j] if kind == EV_PP else 0))

    # ------------------------------------------------------------------ prediction
    def _pair(self, i: int, j: int, now: float) -> None:
        ti, tj = now - self.t0[i], now - self.t0[j]
        dx = (self.x[i] + (self.vx[i] + 0.5 * self.ax[i] * ti) * ti) - (self.x[j] + (self.vx[j] + 0.5 * self.ax[j] * tj) * tj)
        dy = (self.y[i] + (self.vy[i] + 0.5 * self.ay[i] * ti) * ti) - (self.y[j] + (self.vy[j] + 0.5 * self.ay[j] * tj) * tj)
        dx = _fold(dx, self.L)
        if self.Ly is not None:
            dy = _fold(dy, self.Ly)
        t = _contact_time(dx, dy, (self.vx[i] + self.ax[i] * ti) - (self.vx[j] + self.ax[j] * tj),
                          (self.vy[i] + self.ay[i] * ti) - (self.vy[j] + self.ay[j] * tj),
                          self.ax[i] - self.ax[j], self.ay[i] - self.ay[j], self.r[i] + self.r[j])
        if t < INF:
            self._push(now + t, EV_PP, i, j)

    def _floor_disk(self, i: int, k: int, now: float) -> None:
        ti = now - self.t0[i]
        dx = self.x[i] + (self.vx[i] + 0.5 * self.ax[i] * ti) * ti - self.fx[k]
        dx = _fold(dx, self.L)
        dy = self.y[i] + (self.vy[i] + 0.5 * self.ay[i] * ti) * ti
        t = _contact_time(dx, dy, self.vx[i] + self.ax[i] * ti, self.vy[i] + self.ay[i] * ti, self.ax[i], self.ay[i],
                          self.r[i] + self.fr)
        if t < INF:
            self._push(now + t, EV_FDISK, i, k)

    def _cells_around(self, i, dxs=(-1, 0, 1), dys=(-1, 0, 1)):
        rep, cx, cy = self.rep[i], self.cx[i], self.cy[i]
        ncx, ncy = self.ncx, self.ncy
        cells = self.cells
        for ddx in dxs:
            X = (cx + ddx) % ncx
            for ddy in dys:
                Y = cy + ddy
                if ncy:
                    Y %= ncy
                c = cells.get((rep, X, Y))
                if c:
                    yield c

    def _predict(self, i: int, dxs=(-1, 0, 1), dys=(-1, 0, 1), full: bool = True) -> None:
        """Push the events of disk i (whose state is at time self.t0[i]) with the disks of the
        cells (dxs x dys around its own), the floor and (full) its next cell crossing."""
        now = self.t0[i]
        mode = self.mode[i]
        for c in self._cells_around(i, dxs, dys):
            for j in c:
                if j != i and not (mode == POCKET and self.mode[j] == POCKET):
                    self._pair(i, j, now)
        if mode == POCKET:
            return
        if self.floor_kind == "bumpy" and not self.ncy:
            cy = self.cy[i]
            if -1 <= cy <= 1:
                ys = [cy + d for d in dys]
                if 0 in ys:
                    for ddx in dxs:
                        for k in self.fcol.get((self.cx[i] + ddx) % self.ncx, ()):
                            self._floor_disk(i, k, now)
        if not full:
            return
        if self.floor_kind == "flat" and mode == FREE:
            t = _cross_time(self.y[i] - self.r[i], self.vy[i], 0.5 * self.ay[i], up=False)
            if t < INF:
                self._push(now + t, EV_FLAT, i, 0)
        # next cell crossing
        lo = self.cx[i] * self.w
        A = 0.5 * self.ax[i]
        best, code = INF, 0
        t = _cross_time(self.x[i] - (lo + self.w), self.vx[i], A, up=True)
        if t < best:
            best, code = t, 1
        t = _cross_time(self.x[i] - lo, self.vx[i], A, up=False)
        if t < best:
            best, code = t, 2
        if mode == FREE:
            lo = self.cy[i] * self.h
            A = 0.5 * self.ay[i]
            t = _cross_time(self.y[i] - (lo + self.h), self.vy[i], A, up=True)
            if t < best:
                best, code = t, 3
            t = _cross_time(self.y[i] - lo, self.vy[i], A, up=False)
            if t < best:
                best, code = t, 4
        if best < INF:
            self._push(now + best, EV_CROSS, i, code)
        if mode == SLIDE:
            s = self.vx[i] + self.r[i] * self.om[i]
            sd = self.ax[i] + self.r[i] * self.al[i]
            if s * sd < 0.0:
                self._push(now - s / sd, EV_SLIP, i, 0)

    # ------------------------------------------------------------------ sustained floor contact
    def _set_floor_mode(self, i: int) -> None:
        """Disk i on the flat floor (y = r, v_y = 0): sliding with Coulomb friction mu m g_n
        against the slip s = v_x + r omega, or rolling (s = 0, a = 2/3 g_x) when friction can
        hold it (|g_x| <= 3 mu g_n)."""
        r, m, I = self.r[i], self.m[i], self.I[i]
        gx, gn = self.gx[i], -self.gy[i]
        mu = self.model.mu if self.bw[i] != -1.0 else 0.0
        self.y[i], self.vy[i], self.ay[i] = r, 0.0, 0.0
        s = self.vx[i] + r * self.om[i]
        if mu == 0.0:
            self.mode[i], self.ax[i], self.al[i] = SLIDE, gx, 0.0
            return
        rollable = abs(gx) * I / (I + m * r * r) <= mu * gn  # |tan theta| <= 3 mu for a disk
        if abs(s) <= 1e-12 * (abs(self.vx[i]) + 1e-12) and rollable:
            self.om[i] = -self.vx[i] / r
            F = -m * gx * I / (I + m * r * r)  # keeps s = 0: s' = g_x + F (1/m + r^2/I) = 0
            self.mode[i], self.ax[i], self.al[i] = ROLL, gx + F / m, r * F / I
            return
        sgn = _sign(s) if s != 0.0 else _sign(gx)
        F = -mu * m * gn * sgn
        self.mode[i], self.ax[i], self.al[i] = SLIDE, gx + F / m, r * F / I

    def _release(self, i: int) -> None:
        """Disk i leaves a sustained-contact state: free flight under gravity."""
        self.mode[i] = FREE
        self.ax[i], self.ay[i], self.al[i] = self.gx[i], self.gy[i], 0.0

    # ------------------------------------------------------------------ collisions
    def _bookkeep(self, i: int, partner: int, t: float) -> bool:
        """Collision counters, TC contacts and collapse detection for disk i; returns whether
        the collision follows i's previous one by less than t_c."""
        dt = t - self.tlast[i]
        quick = dt < self.model.t_c
        if quick:
            prev = self.plast[i]
            disk_now, disk_prev = partner >= 0, prev is not None and prev >= 0
            if disk_now and disk_prev:
                self.t_pp[i] += dt
                if partner != prev:
                    self.t_multi[i] += dt
            elif not disk_now and not disk_prev:
                self.t_fl[i] += dt
            else:
                self.t_pp[i] += dt
                self.t_fl[i] += dt
                self.t_multi[i] += dt
            self.nq[i] += 1
        else:
            self.nq[i] = 0
            self.ep_of[i] = None
        if partner < 0:  # the last collision with each floor body (TC contacts with the floor)
            tp = self.tpair[i]
            tp[partner] = t
            if len(tp) > 4:  # keep the floor bodies of the last t_c only
                self.tpair[i] = {p: s for p, s in tp.items() if t - s < self.model.t_c}
        h = self.hist[i]
        h.append((partner, t))
        if len(h) > self.model.collapse_count:
            del h[0]
        self.tlast[i] = t
        self.plast[i] = partner
        if self.nq[i] >= self.model.collapse_count - 1:
            self._collapse(i, partner, t)
        if self.log_collisions:
            self.collision_log.append((t, i, partner))
        return quick

    def _tc_contact(self, i: int, partner: int, t: float) -> bool:
        """Whether the TC model makes disk i's collision with partner at t elastic in the normal
        direction. Disk-disk (partner >= 0): either disk collided, with anything, less than t_c
        before (Luding and McNamara's rule). Floor (FLAT, floor disk -2 - k): disk i collided
        with this same floor body less than t_c before, i.e. the contact is a micro-bounce of a
        disk in sustained contact with it (t_c plays the DEM's contact duration, and a floor
        contact is one dashpot). A disk that rolls over floor disk k in TC contact and then
        strikes floor disk k+1 makes a new contact, which dissipates with e_w as the DEM's does.
        With the per-disk rule there, that impact (the hardest of each bump passage: v_n = -0.46
        at sin theta = 0.13) was elastic, and the single particle ran at <v_x> = 0.19 with a v_y
        period of 5.5 against the DEM's 0.24 and 4.2 at every k_n from 5e4 to 1.3e10
        (docs/event_driven.md, section "Single particle")."""
        t_c = self.model.t_c
        if partner >= 0:
            return t - self.tlast[i] < t_c or t - self.tlast[partner] < t_c
        return t - self.tpair[i].get(partner, -INF) < t_c

    def _collapse(self, i: int, partner: int, t: float) -> None:
        ep = self.ep_of[i]
        if ep is None:
            hist = self.hist[i]
            ep = {"t": t, "t_last": t, "disks": sorted({i} | {p for p, _ in hist if p >= 0}),
                  "floor": sorted({("flat" if p == FLAT else f"floor_disk_{-2 - p}") for p, _ in hist if p < 0}),
                  "n_collisions": len(hist), "window": t - hist[0][1]}
            self.collapses.append(ep)
            self.ep_of[i] = ep
            where = ", ".join([f"disk {d}" for d in ep["disks"]] + ep["floor"])
            # the first few at INFO, the rest at DEBUG (a run counts them all: report()'s "collapses")
            log.log(logging.INFO if len(self.collapses) <= 3 else logging.DEBUG,
                    "inelastic collapse at t = %.9g: %s (%d collisions within %.3g)%s%s", t, where,
                    ep["n_collisions"], ep["window"],
                    "; TC model: collisions within t_c are elastic" if self.model.tc_model else "",
                    "; later episodes are logged at DEBUG and counted in the metrics' collapses"
                    if len(self.collapses) == 3 else "")
            if not self.model.tc_model:
                raise InelasticCollapse(
                    f"inelastic collapse at t = {t:.9g}: {where} made {ep['n_collisions']} collisions in "
                    f"{ep['window']:.3g} (each within t_c = {self.model.t_c:g} of the previous); the hard-disk "
                    "model cannot go on (thesis sections 3.2, 4.2). Allowed: event_driven.tc_model=true "
                    "(the TC model of Luding and McNamara)", ep)
        else:
            ep["n_collisions"] += 1
            ep["t_last"] = t
            if partner >= 0 and partner not in ep["disks"]:
                ep["disks"] = sorted(set(ep["disks"]) | {partner})
            elif partner < 0:
                name = "flat" if partner == FLAT else f"floor_disk_{-2 - partner}"
                if name not in ep["floor"]:
                    ep["floor"] = sorted(set(ep["floor"]) | {name})

    def _collide_pp(self, i: int, j: int, t: float) -> None:
        self._sync(i, t)
        self._sync(j, t)
        dx, dy = self.x[i] - self.x[j], self.y[i] - self.y[j]
        dx = _fold(dx, self.L)
        if self.Ly is not None:
            dy = _fold(dy, self.Ly)
        dist = math.sqrt(dx * dx + dy * dy)
        nx, ny = dx / dist, dy / dist
        tx, ty = -ny, nx
        dcx, dcy = self.vx[i] - self.vx[j], self.vy[i] - self.vy[j]
        v_n = nx * dcx + ny * dcy
        if v_n < 0.0:
            ri, rj = self.r[i], self.r[j]
            v_t = tx * dcx + ty * dcy - (ri * self.om[i] + rj * self.om[j])  # eqs. 3.8, 3.3
            e = self.model.e_n
            if self.model.tc_model and self._tc_contact(i, j, t) and e < 1.0:
                e = 1.0
                self.n_tc += 1
            mi, mj, Ii, Ij = self.m[i], self.m[j], self.I[i], self.I[j]
            M = mi * mj / (mi + mj)
            Mp = 1.0 / (1.0 / M + ri * ri / Ii + rj * rj / Ij)  # eq. 3.14 with sigma^2/4 = r^2
            j_n, j_t = impulse_core(v_n, v_t, M, Mp, e, self.model.beta, self.model.mu, min, abs, _sign)
            Jx, Jy = j_n * nx + j_t * tx, j_n * ny + j_t * ty
            self.vx[i] += Jx / mi
            self.vy[i] += Jy / mi
            self.vx[j] -= Jx / mj
            self.vy[j] -= Jy / mj
            self.om[i] -= ri * j_t / Ii
            self.om[j] -= rj * j_t / Ij
            self.c_pp[i] += 1
            self.c_pp[j] += 1
            self.n_collisions += 1
            self._bookkeep(i, j, t)
            self._bookkeep(j, i, t)
        self.cnt[i] += 1
        self.cnt[j] += 1
        for k in (i, j):
            self._after_kick(k, t)

    def _after_kick(self, k: int, t: float) -> None:
        """Re-predict disk k after its velocity changed; a disk in sustained contact leaves it,
        or meets the floor at once when pushed into it."""
        mode = self.mode[k]
        if mode in (SLIDE, ROLL):
            if self.vy[k] > 0.0:
                self._release(k)
            elif self.vy[k] < 0.0:
                self._release(k)
                self._collide_flat(k, t)
                return
            else:
                self._set_floor_mode(k)
        elif mode == POCKET:
            if self.vx[k] == 0.0 and self.vy[k] == 0.0 and self.om[k] == 0.0:
                return  # not hit (a partner's event without approach): it stays at rest
            self._release(k)
        self._predict(k)

    def _collide_flat(self, i: int, t: float) -> None:
        self._sync(i, t)
        self.y[i] = self.r[i]
        v_n = self.vy[i]
        if v_n < 0.0:
            v_t = -self.vx[i] - self.r[i] * self.om[i]  # t = (-1, 0), eq. 3.8
            quick = t - self.tlast[i] < self.model.t_c
            e = self.ew[i]
            if self.model.tc_model and self._tc_contact(i, FLAT, t) and e < 1.0:
                e = 1.0
                self.n_tc += 1
            j_n, j_t = impulse_core(v_n, v_t, self.Mw[i], self.Mpw[i], e, self.bw[i], self.model.mu, min, abs, _sign)
            m = self.m[i]
            self.vx[i] -= j_t / m
            self.vy[i] += j_n / m
            self.om[i] -= self.r[i] * j_t / self.I[i]
            self.c_fl[i] += 1
            self.n_collisions += 1
            prev = self.plast[i]
            self._bookkeep(i, FLAT, t)
            # rest: a slow take-off, or (TC) a second flat-floor bounce within t_c
            if self.gy[i] < 0.0 and (self.vy[i] < self.model.v_rest
                                     or (quick and prev == FLAT and self.model.v_rest > 0.0)):
                self._set_floor_mode(i)
                self.n_rest += 1
                if self.t_first_rest is None:
                    self.t_first_rest = t
        self.cnt[i] += 1
        self._predict(i)

    def _collide_fdisk(self, i: int, k: int, t: float) -> None:
        self._sync(i, t)
        dx = self.x[i] - self.fx[k]
        dx = _fold(dx, self.L)
        dy = self.y[i]
        dist = math.sqrt(dx * dx + dy * dy)
        nx, ny = dx / dist, dy / dist
        v_n = nx * self.vx[i] + ny * self.vy[i]
        if v_n < 0.0:
            tx, ty = -ny, nx
            v_t = tx * self.vx[i] + ty * self.vy[i] - self.r[i] * self.om[i]
            e = self.ew[i]
            if self.model.tc_model and self._tc_contact(i, -2 - k, t) and e < 1.0:
                e = 1.0
                self.n_tc += 1
            j_n, j_t = impulse_core(v_n, v_t, self.Mw[i], self.Mpw[i], e, self.bw[i], self.model.mu, min, abs, _sign)
            m = self.m[i]
            self.vx[i] += (j_n * nx + j_t * tx) / m
            self.vy[i] += (j_n * ny + j_t * ty) / m
            self.om[i] -= self.r[i] * j_t / self.I[i]
            # Minimum bounce: a take-off slower than v_lift = LIFT |g| t_c from a bump that gravity
            # presses the disk into leaves at v_lift (energy gained <= m v_lift^2 / 2 = 1e-9 m at
            # t_c = 1e-3; each bounce then lasts >= 2 LIFT t_c = t_c / 10, a TC contact). Without
            # it the normal speed of a disk rolling over a bump decays to round-off and the bounces
            # (each 2 v_n / g_n long) stall the clock (Zeno), or, before the fix of
            # _quartic_entry, the disk passed through the bump.
            vr = self.LIFT * self.model.t_c * self.g_abs[i]
            if nx * self.gx[i] + ny * self.gy[i] < 0.0:
                v_out = nx * self.vx[i] + ny * self.vy[i]
                if v_out < vr:
                    self.vx[i] += (vr - v_out) * nx
                    self.vy[i] += (vr - v_out) * ny
                    self.n_lift += 1
            self.c_fl[i] += 1
            self.n_collisions += 1
            self._bookkeep(i, -2 - k, t)
            if self.ep_of[i] is not None:
                self._try_pocket(i)
        self.cnt[i] += 1
        self._predict(i)

    def _try_pocket(self, i: int) -> None:
        """Put disk i at rest in the pocket between floor disks k and k+1 if it collapses there
        (see the module docstring)."""
        tol = self.model.pocket_tol
        if tol <= 0.0:
            return
        ks = {-2 - p for p, _ in self.hist[i] if p < FLAT}
        if len(ks) != 2:
            return
        a, b = sorted(ks)
        ns = len(self.fx)
        if b - a == 1:
            k = a
        elif a == 0 and b == ns - 1:
            k = b
        else:
            return
        m, r = self.m[i], self.r[i]
        ke = 0.5 * m * (self.vx[i] ** 2 + self.vy[i] ** 2) + 0.5 * self.I[i] * self.om[i] ** 2
        if ke > 0.5 * m * self.model.v_rest ** 2:
            return
        R = r + self.fr
        half = 0.5 * self.fspacing
        if half >= R:
            return
        xp = self.fx[k] + half
        yp = math.sqrt(R * R - half * half)
        dx = self.x[i] - xp
        dx -= self.L * round(dx / self.L)
        if math.hypot(dx, self.y[i] - yp) > tol:
            return
        tilt = math.atan2(self.gx[i], -self.gy[i])
        if abs(tilt) >= math.asin(half / R):
            return  # the pocket cannot hold it without friction: TC contacts go on
        self.x[i], self.y[i] = xp % self.L, yp
        self.vx[i] = self.vy[i] = self.om[i] = 0.0
        self.ax[i] = self.ay[i] = self.al[i] = 0.0
        self.mode[i] = POCKET
        self.n_pocket += 1
        self._move_cell(i)

    def _move_cell(self, i: int) -> None:
        cx = int(self.x[i] // self.w) % self.ncx
        cy = int(math.floor(self.y[i] / self.h))
        if self.ncy:
            cy %= self.ncy
        if (cx, cy) != (self.cx[i], self.cy[i]):
            self.cells[(self.rep[i], self.cx[i], self.cy[i])].pop(i, None)
            self.cx[i], self.cy[i] = cx, cy
            self.cells.setdefault((self.rep[i], cx, cy), {})[i] = None

    def _cross(self, i: int, code: int, t: float) -> None:
        self._sync(i, t)
        key = (self.rep[i], self.cx[i], self.cy[i])
        self.cells[key].pop(i, None)
        if code <= 2:
            d = 1 if code == 1 else -1
            cx = self.cx[i] + d
            if cx == self.ncx:
                cx = 0
                self.x[i] -= self.L
                self.nwrap[i] += 1
            elif cx < 0:
                cx = self.ncx - 1
                self.x[i] += self.L
                self.nwrap[i] -= 1
            self.cx[i] = cx
            dxs, dys = (d,), (-1, 0, 1)
        else:
            d = 1 if code == 3 else -1
            cy = self.cy[i] + d
            if self.ncy:
                if cy == self.ncy:
                    cy = 0
                    self.y[i] -= self.Ly
                elif cy < 0:
                    cy = self.ncy - 1
                    self.y[i] += self.Ly
            self.cy[i] = cy
            dxs, dys = (-1, 0, 1), (d,)
        self.cells.setdefault((self.rep[i], self.cx[i], self.cy[i]), {})[i] = None
        self.n_crossings += 1
        # only the newly adjacent row of cells (offset d from the new cell); earlier predictions stay valid
        self._predict(i, dxs, dys, full=False)
        self._predict_crossing_only(i)

    def _predict_crossing_only(self, i: int) -> None:
        """The next cell crossing of i (its other events are unchanged)."""
        now = self.t0[i]
        lo = self.cx[i] * self.w
        A = 0.5 * self.ax[i]
        best, code = INF, 0
        t = _cross_time(self.x[i] - (lo + self.w), self.vx[i], A, up=True)
        if t < best:
            best, code = t, 1
        t = _cross_time(self.x[i] - lo, self.vx[i], A, up=False)
        if t < best:
            best, code = t, 2
        if self.mode[i] == FREE:
            lo = self.cy[i] * self.h
            A = 0.5 * self.ay[i]
            t = _cross_time(self.y[i] - (lo + self.h), self.vy[i], A, up=True)
            if t < best:
                best, code = t, 3
            t = _cross_time(self.y[i] - lo, self.vy[i], A, up=False)
            if t < best:
                best, code = t, 4
        if best < INF:
            self._push(now + best, EV_CROSS, i, code)

    def _slip_end(self, i: int, t: float) -> None:
        self._sync(i, t)
        self.om[i] = -self.vx[i] / self.r[i]
        self._set_floor_mode(i)
        self.cnt[i] += 1
        self._predict(i)

    # ------------------------------------------------------------------ running
    def run_until(self, t_end: float) -> None:
        """Process every event up to time t_end, then bring all disks to t_end."""
        t_wall = _time.perf_counter()
        heap, cnt = self.heap, self.cnt
        pop = heapq.heappop
        same = 0
        try:
            while heap and heap[0][0] <= t_end:
                t, _, kind, i, j, ci, cj = pop(heap)
                if ci != cnt[i] or (kind == EV_PP and cj != cnt[j]):
                    self.n_stale += 1
                    continue
                if t == self.t:
                    same += 1
                    if same > self.STALL_EVENTS:
                        raise SimulationError(
                            f"event-driven run stalled at t = {t:.12g}: {same} events at one instant (last: disk {i}, "
                            f"{'disk ' + str(j) if kind == EV_PP else 'event kind ' + str(kind)})")
                else:
                    same = 0
                self.t = t
                self.n_events += 1
                if kind == EV_CROSS:
                    self._cross(i, j, t)
                elif kind == EV_PP:
                    self._collide_pp(i, j, t)
                    self._check(j, t)
                elif kind == EV_FDISK:
                    self._collide_fdisk(i, j, t)
                elif kind == EV_FLAT:
                    self._collide_flat(i, t)
                else:
                    self._slip_end(i, t)
                self._check(i, t)
            for i in range(self.n):
                self._sync(i, t_end)
            self.t = t_end
        finally:
            self.wall_time += _time.perf_counter() - t_wall

    #: the slowest take-off from a floor disk that presses a disk, in units of |g| t_c
    LIFT = 0.05
    #: events at one instant after which the run is stopped as stalled (a Zeno cascade)
    STALL_EVENTS = 100_000
    #: relative overlap with a floor body beyond round-off that stops the run
    OVERLAP_TOL = 1e-6

    def _check(self, i: int, t: float) -> None:
        """The safety net, after every event of disk i (its state is at t): a non-finite state, a
        disk below the floor (y < 0) or inside a floor body stops the run with a SimulationError
        (as the DEM's check), so a missed contact cannot go on as a disk in free fall."""
        x, y = self.x[i], self.y[i]
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(self.vx[i]) and math.isfinite(self.vy[i])
                and math.isfinite(self.om[i]) and math.isfinite(t)):
            raise SimulationError(f"run stopped at t = {t:.9g}: disk {i} (replica {self.rep[i]}) has a non-finite "
                                  f"state (x = {x}, y = {y}, v = ({self.vx[i]}, {self.vy[i]}), omega = {self.om[i]})")
        kind = self.floor_kind
        if kind == "none" or self.Ly is not None:
            return
        if y < 0.0:
            raise SimulationError(f"run stopped at t = {t:.9g}: disk {i} (replica {self.rep[i]}) went below the floor "
                                  f"(y = {y:.6g} < 0): a missed floor contact")
        r, tol = self.r[i], self.OVERLAP_TOL
        if kind == "flat":
            if y < r * (1.0 - tol):
                raise SimulationError(f"run stopped at t = {t:.9g}: disk {i} (replica {self.rep[i]}) is inside the "
                                      f"flat floor (y = {y:.9g} < r = {r:.6g}): a missed floor contact")
            return
        R = r + self.fr
        if y >= R:
            return
        ns = len(self.fx)
        k0 = int(math.floor(x / self.fspacing))
        for k in (k0 - 1, k0, k0 + 1, k0 + 2):
            k %= ns
            dx = _fold(x - self.fx[k], self.L)
            d2 = dx * dx + y * y
            if d2 < (R * (1.0 - tol)) ** 2:
                raise SimulationError(f"run stopped at t = {t:.9g}: disk {i} (replica {self.rep[i]}) is inside floor "
                                      f"disk {k} (distance {math.sqrt(d2):.9g} < {R:.6g}): a missed floor contact")

    def run(self, steps: int, check_every: int = 1) -> None:
        """Advance by ``steps`` units of dt (= step_unit), as :meth:`warpgran.engine.Simulation.run`."""
        if steps < 0:
            raise ParameterError(f"steps = {steps} is invalid: allowed range is >= 0")
        self.steps_done += int(steps)
        self.run_until(self.steps_done * self.dt)

    # ------------------------------------------------------------------ read-out
    def state(self) -> dict[str, np.ndarray]:
        """Positions (x wrapped into [0, L)), velocities and spins at the current time."""
        for i in range(self.n):
            self._sync(i, self.t)
        x = np.mod(np.asarray(self.x), self.L)
        return {"x": np.stack([x, np.asarray(self.y)], 1), "v": np.stack([np.asarray(self.vx), np.asarray(self.vy)], 1),
                "omega": np.asarray(self.om)}

    def kinetic_energy(self) -> np.ndarray:
        """Per disk, 1/2 m v^2 + 1/2 I omega^2 (eq. 6.4)."""
        s = self.state()
        m, I = np.asarray(self.m), np.asarray(self.I)
        return 0.5 * m * (s["v"] ** 2).sum(1) + 0.5 * I * s["omega"] ** 2

    def total_energy(self) -> float:
        """Kinetic + gravitational potential energy of all disks (potential -m g . r, with x unwrapped
        so that it is continuous along the slope)."""
        self.state()
        m = np.asarray(self.m)
        xu = np.asarray(self.x) + self.L * np.asarray(self.nwrap)
        pot = -m * (np.asarray(self.gx) * xu + np.asarray(self.gy) * np.asarray(self.y))
        return float(self.kinetic_energy().sum() + pot.sum())

    def mean_energy(self) -> np.ndarray:
        e = self.kinetic_energy()
        counts = np.bincount(self.rep, minlength=self.scene.n_replicas)
        return np.bincount(self.rep, weights=e, minlength=self.scene.n_replicas) / counts

    def modes(self) -> np.ndarray:
        """Per disk: 0 free, 1 sliding on the flat floor, 2 rolling on it, 3 at rest in a pocket."""
        return np.asarray(self.mode)

    def observables(self, reset: bool = False) -> Observables:
        if reset:
            raise ParameterError("reset=True is not supported by the event-driven engine (cumulative counters)")
        u = self.dt
        return Observables(
            steps=self.steps_done, dt=u, steps_pp=np.asarray(self.t_pp) / u, steps_floor=np.asarray(self.t_fl) / u,
            steps_multi=np.asarray(self.t_multi) / u, begun_pp=np.asarray(self.c_pp, np.int64),
            begun_floor=np.asarray(self.c_fl, np.int64), energy_sum=np.asarray(self.e_int) / u)

    def report(self) -> dict:
        """Event statistics and the collapse report (for metrics.json)."""
        w = self.wall_time
        eps = [{k: (v if not isinstance(v, float) else float(v)) for k, v in ep.items()} for ep in self.collapses[:50]]
        return {"engine": "event_driven", "events": self.n_events, "collisions": self.n_collisions,
                "events_per_s": (self.n_events - getattr(self, "_events0", 0)) / w if w > 0 else math.nan,
                "stale_events": self.n_stale,
                "cell_crossings": self.n_crossings, "tc_collisions": self.n_tc, "rest_on_floor": self.n_rest,
                "rest_in_pocket": self.n_pocket, "min_bounces": self.n_lift, "collapses": len(self.collapses), "collapse_episodes": eps,
                "t_c_model": self.model.t_c, "tc_model": self.model.tc_model,
                "first_collapse_t": self.collapses[0]["t"] if self.collapses else None,
                "t_first_rest": self.t_first_rest}

    # ------------------------------------------------------------------ checkpoints
    _LISTS = ("t0", "x", "y", "vx", "vy", "om", "ax", "ay", "al", "mode", "nwrap", "tlast", "nq", "c_pp", "c_fl", "t_pp",
              "t_fl", "t_multi", "e_int")

    def checkpoint(self) -> dict[str, np.ndarray]:
        """The whole engine state: every disk's state at its own last update (t0: the engine is
        lazy, and the checkpoint leaves it so), the counters, the cells with their members in
        order, the event queue as it is (times, sequence numbers, validity counters) and which
        collapse episode each disk is in. A restored run continues bit for bit as the run would
        have, and taking a checkpoint changes nothing in the run."""
        d = {"ed_" + k: np.asarray(getattr(self, k), dtype=float) for k in self._LISTS}
        heap = self.heap
        d["ed_heap_t"] = np.asarray([e[0] for e in heap], dtype=float)
        d["ed_heap_int"] = np.asarray([e[1:] for e in heap], dtype=np.int64).reshape(len(heap), 6)
        d["ed_cnt"] = np.asarray(self.cnt, dtype=np.int64)
        d["ed_cell"] = np.asarray([self.cx, self.cy], dtype=np.int64)
        keys = list(self.cells)
        d["ed_cell_keys"] = np.asarray(keys, dtype=np.int64).reshape(len(keys), 3)
        d["ed_cell_members"] = np.asarray([len(self.cells[k]) for k in keys] + [i for k in keys for i in self.cells[k]],
                                          dtype=np.int64)
        index = {id(ep): k for k, ep in enumerate(self.collapses)}
        d["ed_ep_of"] = np.asarray([-1 if ep is None else index[id(ep)] for ep in self.ep_of], dtype=np.int64)
        d["ed_plast"] = np.asarray([(-10**9 if p is None else p) for p in self.plast], dtype=np.int64)
        d["ed_scalars"] = np.asarray(json.dumps({
            "t": self.t, "steps_done": self.steps_done, "n_events": self.n_events, "n_collisions": self.n_collisions,
            "n_stale": self.n_stale, "n_tc": self.n_tc, "n_rest": self.n_rest, "n_pocket": self.n_pocket, "n_lift": self.n_lift,
            "t_first_rest": self.t_first_rest, "n_crossings": self.n_crossings, "collapses": self.collapses, "hist": self.hist,
            "tpair": [list(tp.items()) for tp in self.tpair], "seq": self.seq}, default=float))
        d["signature"] = np.asarray(f"event_driven n={self.n} L={self.L}")
        return d

    def restore(self, data: dict) -> None:
        if str(data.get("signature", "")) != f"event_driven n={self.n} L={self.L}":
            raise ParameterError("checkpoint does not belong to this event-driven scene")
        for k in self._LISTS:
            v = np.asarray(data["ed_" + k]).tolist()
            if k in ("mode", "nwrap", "nq", "c_pp", "c_fl"):
                v = [int(a) for a in v]
            setattr(self, k, v)
        self.plast = [None if p == -10**9 else int(p) for p in np.asarray(data["ed_plast"]).tolist()]
        s = json.loads(str(data["ed_scalars"]))
        for k in ("t", "steps_done", "n_events", "n_collisions", "n_stale", "n_tc", "n_rest", "n_pocket",
                  "t_first_rest", "n_crossings", "collapses", "hist"):
            setattr(self, k, s[k])
        self.n_lift = int(s.get("n_lift", 0))
        self._events0 = self.n_events  # events/s counts this segment's events over its wall time
        self.hist = [[(int(p), float(t)) for p, t in h] for h in self.hist]
        if "tpair" in s:
            self.tpair = [{int(p): float(t) for p, t in tp} for tp in s["tpair"]]
        else:  # a checkpoint of an earlier version: the floor bodies of the recent history
            self.tpair = [{p: t for p, t in h if p < 0} for h in self.hist]
        if "ed_heap_t" not in data:  # a checkpoint of an earlier version (synchronised, no queue): re-predict
            self.ep_of = [None] * self.n
            self.cnt = [0] * self.n
            self._rebuild()
            return
        self.seq = int(s["seq"])
        self.cnt = [int(c) for c in np.asarray(data["ed_cnt"]).tolist()]
        cxy = np.asarray(data["ed_cell"]).tolist()
        self.cx, self.cy = [int(c) for c in cxy[0]], [int(c) for c in cxy[1]]
        keys = [tuple(int(v) for v in k) for k in np.asarray(data["ed_cell_keys"]).tolist()]
        members = [int(v) for v in np.asarray(data["ed_cell_members"]).tolist()]
        sizes, flat = members[:len(keys)], members[len(keys):]
        self.cells, at = {}, 0
        for k, m in zip(keys, sizes):
            self.cells[k] = dict.fromkeys(flat[at:at + m])
            at += m
        ts = np.asarray(data["ed_heap_t"], dtype=float).tolist()
        ints = np.asarray(data["ed_heap_int"], dtype=np.int64).tolist()
        self.heap = [(t, *(int(v) for v in e)) for t, e in zip(ts, ints)]  # a heap list stays a heap
        self.ep_of = [None if k < 0 else self.collapses[k] for k in np.asarray(data["ed_ep_of"]).tolist()]


# ----------------------------------------------------------------------------- config
def from_config(cfg):
    """(scene, model, simulation) of a composed, scaled config with ``engine = event_driven``.

    Uses the material's e_n, beta, mu and the ``event_driven`` group (e_w, beta_w, t_c, tc_model,
    collapse_count, v_rest, pocket_tol, step_unit). DEM-only settings given on the command line
    (material.k_n other than inf, the springs spec, run.dt, run.force_dt, the integrator,
    float32, a GPU) are refused with a ParameterError: the hard-disk model has none of them.
    """
    from . import config as C

    over = [o.split("=", 1)[0].lstrip("+~") for o in (cfg.get("overrides") or []) if "=" in o]
    mc = cfg.material
    if mc.spec != "restitution":
        raise ParameterError(f"material.spec = {mc.spec!r} is invalid for engine=event_driven: allowed restitution "
                             "(the hard-disk model takes e_n, beta, mu)")
    k_n = mc.get("k_n")
    if "material.k_n" in over and k_n is not None and math.isfinite(float(k_n)):
        raise ParameterError(f"material.k_n = {k_n} is invalid for engine=event_driven: the hard-disk model is the "
                             "k_n -> inf limit; allowed: inf, or leave it out")
    for name in ("eta_n", "k_t", "eta_t"):
        if mc.get(name) is not None:
            raise ParameterError(f"material.{name} = {mc.get(name)} is invalid for engine=event_driven: a DEM spring "
                                 "parameter; allowed: null")
    run = cfg.run
    if run.get("dt") is not None:
        raise ParameterError(f"run.dt = {run.dt} is invalid for engine=event_driven: there is no time step "
                             "(events are exact); allowed: null (the step counter's unit is event_driven.step_unit)")
    if run.get("force_dt"):
        raise ParameterError("run.force_dt = true is invalid for engine=event_driven: there is no time step")
    for key in ("integrator", "integrator.name", "integrator.sliding", "integrator.skin"):
        if key in over:
            raise ParameterError(f"{key} is invalid for engine=event_driven: the hard-disk model has no integrator "
                                 "(exact parabolas between events)")
    if run.get("precision", "float64") != "float64":
        raise ParameterError(f"run.precision = {run.precision!r} is invalid for engine=event_driven: allowed float64")
    if str(run.get("device", "cpu")) != "cpu":
        raise ParameterError(f"run.device = {run.device!r} is invalid for engine=event_driven: allowed cpu "
                             "(pure Python)")
    analysis = cfg.experiment.get("analysis", "generic")
    if analysis not in ANALYSES_SUPPORTED:
        raise ParameterError(f"experiment.analysis = {analysis!r} is not available for engine=event_driven: allowed "
                             f"{', '.join(ANALYSES_SUPPORTED)} (experiments collisional_flow, single_particle, "
                             "bouncing_ball, ...)")
    ed = cfg.get("event_driven") or {}
    e_n, beta = mc.get("e_n"), mc.get("beta")
    if e_n is None or beta is None:
        raise ParameterError("material.e_n and material.beta are required for engine=event_driven")
    model = HardDiskModel(
        e_n=float(e_n), beta=float(beta), mu=float(mc.mu),
        e_w=None if ed.get("e_w") is None else float(ed.e_w),
        beta_w=None if ed.get("beta_w") is None else float(ed.beta_w),
        t_c=float(ed.get("t_c", 1e-3)), tc_model=bool(ed.get("tc_model", True)),
        collapse_count=int(ed.get("collapse_count", 10)), v_rest=float(ed.get("v_rest", 1e-3)),
        pocket_tol=float(ed.get("pocket_tol", 1e-3)), step_unit=float(ed.get("step_unit", 1e-6)))
    scene, _, _ = C.build(cfg)
    return scene, model, EventDrivenSimulation(scene, model)


# ----------------------------------------------------------------------------- benchmark
def benchmark(t_sim: float = 200.0, t_warm: float = 50.0, k_n: float = 1.6e6, t_dem: float = 2.0, seed: int = 0,
              t_c: float = 1e-3) -> dict:
    """Events per second of this engine on the collisional-flow scene (section 4.3.2: 50 disks on
    a bumpy slope of 50 floor disks, sin theta = 0.45, e_n = beta = 0.7, mu = 0.5) against the
    DEM's wall time for the same simulated time at stiffness k_n (AB2 as chapter 4,
    dt = min(tau_c/100, 1e-4), ``warpgran.engine.Simulation`` on the CPU).

    The event-driven run first runs ``t_warm`` (to leave the transient from rest), then is timed
    over ``t_sim``. The DEM is timed over ``t_dem`` from a warm start (its cost per step does not
    depend on the state in this dilute flow; kernels compiled beforehand) and its wall time is
    scaled to ``t_sim``. Returns a dict record (all numbers, plus the device and the setting).
    """
    import platform

    from . import material as Mat
    from . import scene as S
    from .engine import Simulation, thesis_dt

    sc = S.slope(50, 0.45, floor="bumpy", n_s=50, seed=seed, name="collisional_flow")
    model = HardDiskModel(e_n=0.7, beta=0.7, mu=0.5, t_c=t_c)
    ed = EventDrivenSimulation(sc, model)
    ed.run_until(t_warm)
    ev0, col0, w0 = ed.n_events, ed.n_collisions, ed.wall_time
    ed.run_until(t_warm + t_sim)
    ev, col, wall = ed.n_events - ev0, ed.n_collisions - col0, ed.wall_time - w0
    mat = Mat.from_restitution(0.7, 0.7, float(k_n), 0.5)
    dt = thesis_dt(mat)
    dem = Simulation(sc, mat, integrator="ab2", dt=dt, device="cpu")
    dem.run(max(1, int(round(1.0 / dt))))  # compile and warm up
    w_dem0 = dem.wall_time
    steps = max(1, int(round(t_dem / dt)))
    dem.run(steps)
    w_dem = dem.wall_time - w_dem0
    dem_for_t = w_dem * (t_sim / (steps * dt))
    return {
        "scene": "collisional_flow (N = 50, L = 50.1, sin theta = 0.45)", "device": f"CPU ({platform.processor() or platform.machine()})",
        "t_sim": t_sim, "t_warm": t_warm, "ed_events": ev, "ed_collisions": col, "ed_wall_s": wall,
        "ed_events_per_s": ev / wall if wall > 0 else math.nan,
        "ed_collisions_per_s": col / wall if wall > 0 else math.nan,
        "ed_stale_fraction": ed.n_stale / max(1, ed.n_stale + ed.n_events), "ed_tc_collisions": ed.n_tc,
        "ed_collapses": len(ed.collapses), "ed_E": float(ed.mean_energy().mean()), "t_c": t_c,
        "dem_k_n": float(k_n), "dem_dt": dt, "dem_steps_timed": steps, "dem_wall_s_timed": w_dem,
        "dem_steps_per_s": steps / w_dem if w_dem > 0 else math.nan, "dem_wall_s_for_t_sim": dem_for_t,
        "speedup": dem_for_t / wall if wall > 0 else math.nan,
    }

"""The swimming simulator: a planar rigid fish body with a 10-segment flexible caudal fin, driven by
an electromagnetic actuator (paper section 2; equations in docs/model.md).

Public API (SI units throughout):

    simulate(design, duration_s=10.0, dt_s=None, reference=False, record=False, model=None) -> SimulationResult
    evaluate_batch(genes, duration_s=10.0, dt_s=None, model=None, periodic=True) -> BatchResult
    electrical_power_w(pwr) -> W

`model` is a fishfab.simulation.models.Model (default: the "paper" model); `params` instead takes a
bare ModelParameters (a research what-if; the result then names the model "custom").

Speed is |r_CM(T) − r_CM(T/2)| / (T/2) [m/s] (the paper: last 5 s of a 10 s run); power is
P_max · PWR [W] (paper eq. 5). The fast path ends a run once its drive period repeats (its
displacement per period settled to fast.PERIODIC_TOL) and takes the rest of it as that period
repeated, the transient left extrapolated (docs/model.md, section 8).
"""

from __future__ import annotations

import math
import multiprocessing
import threading
from dataclasses import dataclass

import numpy as np

from ..designs import GENE_NAMES, Design
from ..errors import DesignError, SimulationError
from . import fast
from . import reference as ref
from .actuator import electrical_power_w as _power
from .chain import joint_positions
from .models import CUSTOM_MODEL_NAME, DEFAULT_MODEL, DEFAULT_PARAMETERS, Model
from .parameters import I_NSEG, ModelParameters, derived_parameters

#: Spacing of recorded samples [s] when record=True (the fast path records every step up to this).
RECORD_INTERVAL_S = 2.0e-3

#: Longest simulated time [s] the CLI and the evolution accept without --allow-out-of-range (the paper
#: simulates 10 s; six times that is room for longer looks, at a few hundred ms per design).
DURATION_LIMIT_S = 60.0
#: Shortest simulated time [s]: two of the fast path's smallest steps (a shorter run has no step to take;
#: 3e-179 s once reached a division by zero through a step count of 0)
MIN_DURATION_S = 2.0 * fast.MIN_DT_S
#: Most fast-path steps one simulation may take, whatever the options (about 20 s on one core): bounds
#: the time of a run with --allow-out-of-range and of a very small --dt.
MAX_STEPS = 2_000_000
#: Fewest steps per drive period 1/f: a coarser step skips over the actuator's pulses, and the
#: "speed" it returns means nothing (Table 1's 5 Hz at the largest step, 0.01 s, is exactly 20).
MIN_STEPS_PER_PERIOD = 20
#: Most recorded samples of one run (record=True, the --plot figure): 200 s or more of simulated time
#: (samples are RECORD_INTERVAL_S or one step apart), a few tens of MB of time series.
MAX_RECORDED_SAMPLES = 100_000


@dataclass(frozen=True)
class SimulationResult:
    """One simulated run: mean speed [m/s] over the second half, electrical power [W], and, when
    recorded, the time series t_s (n,) [s], com_m (n, 2) [m], heading_rad (n,), base_angle_rad (n,)
    (actuator θ0 relative to the body) and joints_m (n, N+1, 2) [m] (fin joint points root → tip)."""

    design: Design
    speed_m_s: float
    power_w: float
    duration_s: float
    solver: str
    dt_s: float | None
    t_s: np.ndarray | None = None
    com_m: np.ndarray | None = None
    heading_rad: np.ndarray | None = None
    base_angle_rad: np.ndarray | None = None
    joints_m: np.ndarray | None = None
    velocity_m_s: np.ndarray | None = None  # (n, 2) body centre-of-mass velocity [m/s], when recorded
    model: str = "paper"  # name of the Model simulated with ("paper", "tank", "file:NAME.json"), or "custom"


@dataclass(frozen=True)
class BatchResult:
    """Results of evaluate_batch: speed [m/s] (NaN where diverged), power [W], diverged flags, each (n,)."""

    speed_m_s: np.ndarray
    power_w: np.ndarray
    diverged: np.ndarray


def electrical_power_w(pwr, params: ModelParameters = DEFAULT_PARAMETERS):
    """Return the average electrical power [W] = P_max · PWR (paper eq. 5), for a float or an array;
    the one home of the power law is actuator.electrical_power_w."""
    return _power(pwr, params)


def _check_physical(genes: np.ndarray, duration_s: float) -> None:
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise DesignError(f"duration must be a positive number of seconds, got {duration_s!r}")
    if duration_s < MIN_DURATION_S:
        raise DesignError(f"duration must be at least {MIN_DURATION_S:g} s (two of the simulator's smallest steps), "
                          f"got {duration_s!r}")
    g = np.atleast_2d(genes)
    for i, name in enumerate(GENE_NAMES):
        col = g[:, i]
        if not np.all(np.isfinite(col)):
            raise DesignError(f"{name} must be finite")
        if name == "pwr":
            if np.any((col < 0) | (col > 1)):
                raise DesignError(f"pwr must lie in 0 to 1, got {col[(col < 0) | (col > 1)][0]!r}")
        elif np.any(col <= 0):
            raise DesignError(f"{name} must be greater than zero, got {col[col <= 0][0]!r}")


def _check_steps(frequency_hz, n_steps, h, duration_s: float) -> None:
    """Raise DesignError when a run would take more than MAX_STEPS steps or fewer than MIN_STEPS_PER_PERIOD per drive period."""
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    n = np.atleast_1d(n_steps)
    h = np.atleast_1d(h)
    if np.any(n > MAX_STEPS):
        i = int(np.argmax(n))
        raise DesignError(f"{duration_s:g} s at a step of {h[i]:.3g} s is {int(n[i]):,} steps, more than the "
                          f"{MAX_STEPS:,} one simulation may take: shorten --duration or use a larger --dt "
                          f"(at least {duration_s / MAX_STEPS:.3g} s)")
    per_period = 1.0 / (f * h)
    if np.any(per_period < MIN_STEPS_PER_PERIOD):
        i = int(np.argmin(per_period))
        raise DesignError(f"frequency {f[i]:g} Hz: a drive period of {1.0 / f[i]:.3g} s is only {per_period[i]:.3g} "
                          f"steps of {h[i]:.3g} s; the simulator needs at least {MIN_STEPS_PER_PERIOD} per period, so "
                          f"at most {1.0 / (MIN_STEPS_PER_PERIOD * h[i]):.4g} Hz at this step"
                          + (" (or a smaller --dt)" if h[i] > fast.MIN_DT_S else ""))


def _steps(prows, duration_s: float, dt_s: float | None):
    """Return per-row (n_steps, step [s]): the adaptive default, or exactly dt_s when given."""
    if dt_s is None:
        return fast.default_steps(prows, duration_s)
    dt = float(dt_s)
    if not (math.isfinite(dt) and 0 < dt <= fast.MAX_DT_S):
        raise DesignError(f"time step (--dt) must lie in 0 to {fast.MAX_DT_S:g} s, got {dt_s!r}: coarser steps "
                          "cannot follow the actuator's strokes")
    if duration_s / dt > MAX_STEPS:  # before counting them: 1e-300 s would not even fit an integer
        raise DesignError(f"time step (--dt) {dt:g} s makes {duration_s / dt:.3g} steps of {duration_s:g} s, more "
                          f"than the {MAX_STEPS:,} one simulation may take: at least {duration_s / MAX_STEPS:.3g} s")
    n, h = fast.n_steps_for(duration_s, min(dt, 0.5 * duration_s))
    k = len(np.atleast_2d(prows))
    return np.full(k, n, dtype=np.int64), np.full(k, h)


def _coarse_m(dt_s: float | None, periodic: bool = True) -> int:
    """Return fast.run's coarse_m for a run: 0 (the default rule) or 1 (every step a whole step) where a
    step is given (--dt, dt_s [s]) or the run is a whole one (periodic=False, the fits' smooth response:
    a coarse step's length is a discrete choice that moves with the actuator coefficients)."""
    return 0 if (dt_s is None and periodic) else 1


def _model_params(model: Model | None, params) -> tuple:
    """Return (parameters, model name) of a call given a Model, a bare ModelParameters, or neither."""
    if model is not None and params is not None:
        raise DesignError("give a model or bare params, not both")
    if model is not None:
        return model.params, model.name
    if params is None:
        return DEFAULT_MODEL.params, DEFAULT_MODEL.name
    return params, CUSTOM_MODEL_NAME


def simulate(design: Design, duration_s: float = 10.0, dt_s: float | None = None, reference: bool = False,
             record: bool = False, params: ModelParameters | None = None,
             mirror: bool = False, model: Model | None = None) -> SimulationResult:
    """Return the SimulationResult of one design swum from rest for duration_s [s].

    dt_s is the fast path's step [s] (default fast.default_step_s); reference=True uses the scipy Radau
    reference instead. mirror=True inverts the drive pulse (model check). model is the Model to swim
    with (default: "paper"); params a bare ModelParameters instead. Table 1 is not enforced
    (callers validate); non-physical genes raise DesignError; a diverging run raises SimulationError.
    """
    params, model_name = _model_params(model, params)
    genes = design.genes()
    _check_physical(genes, duration_s)
    prow = derived_parameters(genes, params, sign=-1.0 if mirror else 1.0)[0]
    power = electrical_power_w(design.pwr, params)
    nseg = int(prow[I_NSEG])
    n = nseg + 3
    if reference:
        t_eval = None
        if record:
            nrec = int(round(duration_s / RECORD_INTERVAL_S)) + 1
            if nrec > MAX_RECORDED_SAMPLES:
                raise DesignError(f"recording {duration_s:g} s (for the figure) would keep {nrec:,} samples, more "
                                  f"than {MAX_RECORDED_SAMPLES:,}: at most "
                                  f"{MAX_RECORDED_SAMPLES * RECORD_INTERVAL_S:.4g} s with a figure")
            t_eval = np.linspace(0.0, duration_s, nrec)
        try:
            res = ref.integrate(prow, duration_s, t_eval=t_eval)
        except RuntimeError as exc:
            raise SimulationError(f"design {design.label}: {exc}") from None
        d = res["y_end"][:2] - res["y_half"][:2]
        speed = math.hypot(*d) / (0.5 * duration_s)
        rec = (res["t"], res["y"][:, :n], res["y"][:, n:]) if record else None
        used_dt = None
    else:
        ns, hs = _steps(prow[None, :], duration_s, dt_s)
        _check_steps(design.frequency_hz, ns, hs, duration_s)
        n_steps, h = int(ns[0]), float(hs[0])
        every = max(1, int(round(RECORD_INTERVAL_S / h))) if record else 0
        nrec = n_steps // every + 1 if record else 1
        if nrec > MAX_RECORDED_SAMPLES:
            raise DesignError(f"recording {duration_s:g} s (for the figure) would keep {nrec:,} samples, more than "
                              f"{MAX_RECORDED_SAMPLES:,}: at most {MAX_RECORDED_SAMPLES * every * h:.4g} s with a figure")
        rq = np.zeros((nrec, n))
        rv = np.zeros((nrec, n))
        # ring_k 0 (the default rule) passed explicitly: the same argument types as the batch kernels' call
        # of fast.run, so a first `simulate` and a first batch (the interval) share one compilation
        xh, yh, xe, ye, div, _t_run, _work = fast.run(prow, h, n_steps, every, rq, rv, np.zeros(n), 0, fast.PERIODIC_TOL,
                                               _coarse_m(dt_s))
        if div:
            raise SimulationError(f"design {design.label}: the simulation diverged (non-finite or runaway state); "
                                  f"try a smaller --dt than {h:g} s or the --reference solver")
        speed = math.hypot(xe - xh, ye - yh) / (0.5 * n_steps * h)
        rec = (np.arange(nrec) * every * h, rq, rv) if record else None
        used_dt = h
    if not math.isfinite(speed) or speed > fast.DIVERGED_SPEED_M_S:
        raise SimulationError(f"design {design.label}: the simulation diverged (speed {speed!r} m/s)")
    extra = {}
    if record:
        t, qs, vs = rec
        extra = dict(t_s=t, com_m=qs[:, :2].copy(), heading_rad=qs[:, 2].copy(), base_angle_rad=qs[:, 3].copy(),
                     joints_m=np.array([joint_positions(qi, prow) for qi in qs]), velocity_m_s=vs[:, :2].copy())
    return SimulationResult(design=design, speed_m_s=float(speed), power_w=float(power), duration_s=float(duration_s),
                            solver="reference" if reference else "fast", dt_s=used_dt, model=model_name, **extra)


_parallel_lock = threading.Lock()


def _may_use_threads() -> bool:
    """numba's thread pool is used only from the main thread of the main process (workers run serially,
    which is what a process pool or dask worker wants, and it avoids nested/forked thread pools)."""
    return multiprocessing.parent_process() is None and threading.current_thread() is threading.main_thread()


def _kernel_rows(g: np.ndarray, params) -> tuple[np.ndarray, np.ndarray]:
    """Return (kernel rows, electrical power per row [W]) for genes g (n, 5) and one ModelParameters or
    one per row."""
    if isinstance(params, ModelParameters):
        return derived_parameters(g, params), electrical_power_w(g[:, 1], params)
    params = list(params)
    if len(params) != len(g):
        raise DesignError(f"one ModelParameters per design: got {len(params)} for {len(g)} designs")
    groups: dict[int, list[int]] = {}
    for i, p in enumerate(params):  # rows that share a parameter set are derived together
        groups.setdefault(id(p), []).append(i)
    rows = None
    power_w = np.empty(len(g))
    for idx in groups.values():
        block = derived_parameters(g[idx], params[idx[0]])
        if rows is None:
            rows = np.empty((len(g), block.shape[1]))
        rows[idx] = block
        power_w[idx] = electrical_power_w(g[idx, 1], params[idx[0]])
    return rows, power_w


def evaluate_batch(genes, duration_s: float = 10.0, dt_s: float | None = None,
                   params=None, parallel: bool | None = None, model: Model | None = None,
                   periodic: bool = True) -> BatchResult:
    """Return the BatchResult of an (n, 5) gene array [SI, GENE_NAMES order] with the fast path.

    model is the Model of every row (default: "paper"); params instead a bare ModelParameters, or a
    sequence of n of them, one per row (a model's coefficient samples in one batched call).
    Never raises for finite genes with positive f, L, H, K_s and PWR in [0, 1] (Table 1 and the fin
    constraint are not enforced): diverged runs get diverged=True and speed NaN. Uses all cores via
    numba prange when called from the main process's main thread (parallel=None), else one thread.
    periodic=False integrates every run to duration_s instead of ending it once it is periodic
    (fast.PERIODIC_TOL), in whole steps (no coarse steps, fast.run's coarse_m): speeds then vary
    smoothly with the coefficients, which a finite-difference Jacobian (the model fits) wants.
    """
    if model is not None and params is not None:
        raise DesignError("give a model or bare params, not both")
    params = (model or DEFAULT_MODEL).params if params is None else params
    g = np.atleast_2d(np.asarray(genes, dtype=float))
    if g.ndim != 2 or g.shape[1] != len(GENE_NAMES):
        raise DesignError(f"genes must be an (n, {len(GENE_NAMES)}) array in order {', '.join(GENE_NAMES)}; "
                          f"got shape {np.shape(genes)}")
    _check_physical(g, duration_s)
    prows, power_w = _kernel_rows(g, params)
    n_steps, h = _steps(prows, duration_s, dt_s)
    _check_steps(g[:, 0], n_steps, h, duration_s)
    tol = fast.PERIODIC_TOL if periodic else 0.0
    coarse = _coarse_m(dt_s, periodic)
    use_threads = _may_use_threads() if parallel is None else bool(parallel)
    if use_threads and len(g) > 1:
        with _parallel_lock:
            speed, div = fast.speeds_parallel(prows, h, n_steps, periodic_tol=tol, coarse_m=coarse)
    else:
        speed, div = fast.speeds_serial(prows, h, n_steps, periodic_tol=tol, coarse_m=coarse)
    div = div | ~np.isfinite(speed) | (speed > fast.DIVERGED_SPEED_M_S)
    speed = np.where(div, np.nan, speed)
    return BatchResult(speed_m_s=speed, power_w=power_w, diverged=div)

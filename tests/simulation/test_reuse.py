"""What makes a step cheaper without changing what it solves: the mass matrix times a vector in O(N)
(chain.mass_times), the segment tangents turned by series (chain.small_cos_sin), and a BDF3 step solved
with an earlier step's factor by iterative refinement (fast._reused_step, fast._turned); docs/model.md,
section 8, item 10."""

import math

import numpy as np
import pytest

from fishfab.designs import get_design
from fishfab.simulation import DEFAULT_PARAMETERS, chain, fast
from fishfab.simulation.models import MODELS
from fishfab.simulation.parameters import I_CLAMP_BODY, derived_parameters

N = DEFAULT_PARAMETERS.n_segments
NDOF = chain.n_dof(N)


def _row(design="best_speed", model="paper"):
    return derived_parameters(get_design(design).genes(), MODELS[model].params)[0]


def _assembled(q, v, p):
    """(M, F, P, chi) of assemble_fast at (q, v)."""
    M, F = np.zeros((NDOF, NDOF)), np.zeros(NDOF)
    P, VP, AB, chi, chid, *_ = chain.chain_scratch(N)
    chain.assemble_fast(q, v, p, M, F, P, VP, AB, chi, chid, np.zeros((N + 1, chain._NS)))
    return M, F, P, chi


@pytest.mark.parametrize("model", ["paper", "tank"])
def test_mass_times_is_the_assembled_mass_matrix_times_the_vector(model):
    rng = np.random.default_rng(3)
    p = _row("best_energy", model)
    for _ in range(6):
        q, v = rng.normal(size=NDOF) * 0.6, rng.normal(size=NDOF)
        M, _F, P, chi = _assembled(q, v, p)
        x = rng.normal(size=NDOF) * np.logspace(-3, 1, NDOF)  # entries of every size
        out = np.zeros(NDOF)
        chain.mass_times(q, p, x, out, P, chi, np.zeros((N + 1, 4)))
        want = M @ x
        assert np.allclose(out, want, rtol=1e-12, atol=1e-14 * np.abs(M).max() * np.abs(x).max())
        # a unit vector picks a column
        e = np.zeros(NDOF)
        e[5] = 1.0
        chain.mass_times(q, p, e, out, P, chi, np.zeros((N + 1, 4)))
        assert np.allclose(out, M[:, 5], rtol=1e-12, atol=1e-12 * np.abs(M[:, 5]).max())


def test_series_sine_and_cosine_are_those_of_the_library_to_rounding():
    x = np.linspace(-chain.SMALL_JOINT_RAD, chain.SMALL_JOINT_RAD, 20001)
    cs = np.array([chain.small_cos_sin(a) for a in x])
    assert np.max(np.abs(cs[:, 0] - np.cos(x))) <= 2.3e-16
    assert np.max(np.abs(cs[:, 1] - np.sin(x))) <= 1.2e-16


def test_turned_tangents_are_those_of_the_summed_angles_for_small_and_large_joints():
    rng = np.random.default_rng(5)
    p = _row()
    for scale in (0.05, 0.4, 1.5):  # joints all inside the series' range, at its edge, and beyond it
        q, v = rng.normal(size=NDOF) * scale, rng.normal(size=NDOF)
        P, VP, AB, chi, chid, *_ = chain.chain_scratch(N)
        chain.kinematics(q, v, p, P, VP, AB, chi, chid)
        ang = q[2] + math.pi + q[3] + np.concatenate([[0.0], np.cumsum(q[4:])])
        assert np.allclose(chi[:, 0], ang, rtol=0, atol=1e-14)
        # (to the rounding of the summed angle itself, up to ~10 rad)
        assert np.max(np.abs(chi[:, 1] - np.cos(ang))) < 5e-15
        assert np.max(np.abs(chi[:, 2] - np.sin(ang))) < 5e-15


def test_turned_is_the_largest_change_of_a_segment_angle():
    qa = np.zeros(NDOF)
    qb = np.zeros(NDOF)
    qb[2] = 0.01  # the body turns: every segment with it
    assert fast._turned(qb, qa, N) == pytest.approx(0.01, rel=1e-12)
    qb[3] = -0.01  # the magnet turns back: the fin is where it was ...
    qb[6] = 0.03  # ... but for the joint at segment 3: segments 3 to 5 turn by 0.03 ...
    qb[9] = -0.05  # ... and from segment 6 on by 0.03 - 0.05
    assert fast._turned(qb, qa, N) == pytest.approx(0.03, rel=1e-12)
    qb[9] = -0.08
    assert fast._turned(qb, qa, N) == pytest.approx(0.05, rel=1e-12)
    assert fast._turned(qa, qb, N) == fast._turned(qb, qa, N)


class _Step:
    """One BDF3-like step of a swimming design: history terms and a predictor from a recorded run."""

    def __init__(self, model="tank", row=200):
        self.p = np.ascontiguousarray(_row("best_energy", model))
        n, h = fast.default_steps(self.p[None], 10.0)
        self.h = float(h[0])
        rq, rv = np.zeros((row + 4, NDOF)), np.zeros((row + 4, NDOF))
        # (every argument as simulate passes it: no compilation of run beyond the one it needs)
        fast.run(self.p, self.h, row + 3, 1, rq, rv, np.zeros(NDOF), 0, 0.0, 1, -1)
        q0, q1, q2 = rq[row], rq[row - 1], rq[row - 2]
        v0, v1, v2 = rv[row], rv[row - 1], rv[row - 2]
        self.qh = (18 * q0 - 9 * q1 + 2 * q2) / 11
        self.vh = (18 * v0 - 9 * v1 + 2 * v2) / 11
        self.qt = 3 * (q0 - q1) + q2
        self.vt = 3 * (v0 - v1) + v2
        self.th, self.om = rq[row + 1, 3], rv[row + 1, 3]
        self.gam = 6 * self.h / 11
        self.K, self.C = np.zeros(NDOF), np.zeros(NDOF)
        chain.linear_diagonal(self.p, self.K, self.C)

    def scratch(self):
        P, VP, AB, chi, chid, *_ = chain.chain_scratch(N)
        return dict(P=P, VP=VP, AB=AB, chi=chi, chid=chid, S=np.zeros((N + 1, chain._NS)))

    def full(self, qt=None):
        """(q, v, M holding the factor) of _implicit_step at the predictor qt (default the step's own)."""
        sc = self.scratch()
        q, v, M = np.zeros(NDOF), np.zeros(NDOF), np.zeros((NDOF, NDOF))
        qt = (self.qt if qt is None else qt).copy()
        ok = fast._implicit_step(self.p, qt, self.vt.copy(), self.qh, self.vh, self.gam, self.th, self.om, q, v, M,
                                 np.zeros(NDOF), self.K, self.C, np.zeros(NDOF), sc["P"], sc["VP"], sc["AB"],
                                 sc["chi"], sc["chid"], sc["S"], 0, np.zeros(NDOF), np.zeros(NDOF))
        assert ok
        return q, v, M

    def reused(self, L, refine, vt=None):
        sc = self.scratch()
        q, v = np.zeros(NDOF), np.zeros(NDOF)
        fast._reused_step(self.p, self.qt.copy(), (self.vt if vt is None else vt).copy(), self.qh, self.vh, self.gam,
                          self.th, self.om, q, v, L, np.zeros(NDOF), self.K, self.C, np.zeros(NDOF), sc["P"], sc["VP"],
                          sc["AB"], sc["chi"], sc["chid"], sc["S"], np.zeros((N + 1, 4)), np.zeros(NDOF), refine)
        return q, v


def test_a_reused_step_with_its_own_factor_is_the_full_step():
    st = _Step()
    q, v, L = st.full()
    q1, v1 = st.reused(L, 1)
    scale = np.abs(v).max()
    assert np.max(np.abs(v1 - v)) <= 1e-12 * scale
    assert np.max(np.abs(q1 - q)) <= 1e-12 * np.abs(q).max()
    assert v1[3] == st.om and q1[3] == st.th  # the actuator stays prescribed


@pytest.mark.parametrize("model", ["paper", "tank"])
def test_a_stale_factor_converges_to_the_full_step_and_leaves_an_error_of_the_predictors_order(model):
    st = _Step(model)
    q, v, _L = st.full()
    gap = np.max(np.abs(st.vt - v))  # how far the predictor is from the step's solution
    ratios = []
    for turn in (fast.REUSE_TURN_RAD, 4 * fast.REUSE_TURN_RAD):
        # the factor of the matrix at a configuration whose segments are turned by up to `turn`
        turned = st.qt.copy()
        turned[4:] += turn / (N - 1)
        _q, _v, L_old = st.full(turned)
        assert fast._turned(turned, st.qt, N) == pytest.approx(turn, rel=1e-9)
        err = [np.max(np.abs(st.reused(L_old, k)[1] - v)) for k in (1, 2, 3)]
        ratios.append(err[0] / gap)
        # each pass leaves a fraction (at most |I - L⁻¹A|) of the error before it, the first of the predictor's
        assert err[0] < 0.1 * gap and err[1] < 0.1 * err[0] and err[2] < 0.1 * err[1]
    assert ratios[1] > 2 * ratios[0]  # and the fraction it leaves grows with the drift


def test_a_clamped_body_stays_clamped_in_a_reused_step():
    st = _Step()
    st.p = st.p.copy()
    st.p[I_CLAMP_BODY] = 1.0
    for a in (st.qh, st.vh, st.qt, st.vt):
        a[:3] = 0.0
    q, v, L = st.full()
    q1, v1 = st.reused(L, 1)
    assert np.all(v1[:3] == 0.0) and np.all(q1[:3] == 0.0)
    assert np.max(np.abs(v1 - v)) <= 1e-12 * np.abs(v).max()  # and the fin's step is the full one


def test_whole_runs_factor_every_step_and_the_default_path_reuses():
    from fishfab.simulation import evaluate_batch

    genes = np.vstack([get_design(d).genes() for d in ("best_speed", "best_energy", "dominated")])
    for model in ("paper", "tank"):
        prows = derived_parameters(genes, MODELS[model].params)
        n, h = fast.default_steps(prows, 10.0)
        whole = evaluate_batch(genes, model=MODELS[model], periodic=False, parallel=False).speed_m_s
        own, _d = fast.speeds_serial(prows, h, n, periodic_tol=0.0, coarse_m=1, factor_reuse=0)
        reused, _d = fast.speeds_serial(prows, h, n, periodic_tol=0.0, coarse_m=1)
        assert np.array_equal(whole, own)  # the fits: every step factored
        assert not np.array_equal(own, reused)  # the default reuses factors ...
        assert np.allclose(reused, own, rtol=1.5e-3)  # ... for a difference of at most ~0.15 %

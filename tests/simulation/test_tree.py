"""What makes a step cheaper without changing what it solves: the mass matrix times a vector in O(N)
(chain.mass_times), the segment tangents turned by series (chain.small_cos_sin), the step's system
factored and solved in O(N) by the chain's articulated inertias (chain.tree_factor, chain.tree_solve), and
all of it in one pass down the chain and one back (chain.step_system); docs/model.md, section 8, items 10
and 11."""

import math

import numpy as np
import pytest

from fishfab.designs import get_design
from fishfab.simulation import DEFAULT_PARAMETERS, chain, fast
from fishfab.simulation.models import MODELS
from fishfab.simulation.parameters import I_CLAMP_BODY, I_MX, derived_parameters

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


def _scratch():
    P, VP, AB, chi, chid, *_ = chain.chain_scratch(N)
    return P, VP, AB, chi, chid


def _dense_solution(p, q, v, dj, b, x3):
    """The solution of (M + diag(dj)) x = b with x_3 = x3 from the assembled M (numpy's LU), and M."""
    M, _F, _P, _chi = _assembled(q, v, p)
    chain.apply_clamps(p, M, np.zeros(NDOF))
    A = M + np.diag(dj)
    rhs = b.copy()
    if p[I_CLAMP_BODY] > 0.5:
        rhs[:3] = 0.0
    chain.prescribe_actuator(A, rhs, x3, NDOF)
    return np.linalg.solve(A, rhs), M


def _cases():
    """(row, q, v, dj, b, x3): both models, free and clamped bodies, small to large joint angles, with and
    without joint dampers and springs."""
    rng = np.random.default_rng(11)
    out = []
    for model in ("paper", "tank"):
        for design in ("best_speed", "best_energy", "dominated"):
            p = np.ascontiguousarray(_row(design, model))
            K, C = np.zeros(NDOF), np.zeros(NDOF)
            chain.linear_diagonal(p, K, C)
            for clamp in (0.0, 1.0):
                for scale in (0.05, 0.4, 1.5):
                    pc = p.copy()
                    pc[I_CLAMP_BODY] = clamp
                    q, v = rng.normal(size=NDOF) * scale, rng.normal(size=NDOF)
                    q[2] = rng.uniform(-math.pi, math.pi)
                    gam = rng.choice([0.0, 1e-4, 2e-3])
                    out.append((pc, q, v, gam * C + gam * gam * K, rng.normal(size=NDOF) * 1e-4, rng.normal()))
    return out


def test_the_tree_solve_is_the_dense_solve_of_the_assembled_matrix():
    worst = 0.0
    for p, q, v, dj, b, x3 in _cases():
        want, M = _dense_solution(p, q, v, dj, b, x3)
        P, VP, AB, chi, chid = _scratch()
        chain.kinematics(q, v, p, P, VP, AB, chi, chid)
        H, B, U, x = np.zeros((N, 6)), np.zeros((4, 3)), np.zeros(N), np.zeros(NDOF)
        assert chain.tree_factor(q, p, dj, P, chi, H, B)
        chain.tree_solve(p, H, B, b, x3, x, U)
        assert x[3] == x3
        if p[I_CLAMP_BODY] > 0.5:
            assert np.all(x[:3] == 0.0)
        # the same system to its conditioning (M's condition number reaches ~1e11: segments of a few mm)
        A = M + np.diag(dj)
        resid = A @ x - b  # (on the free rows: A_rr x_r + A_r3 x3 = b_r)
        resid[3] = 0.0
        if p[I_CLAMP_BODY] > 0.5:
            resid[:3] = 0.0
        # backward stable: the residual is rounding of the matrix's size (1e-16 measured)
        assert np.max(np.abs(resid)) <= 1e-14 * np.abs(A).max() * np.abs(x).max()
        worst = max(worst, np.max(np.abs(x - want)) / np.abs(want).max())
    # and the solution the dense one to the conditioning (up to ~1e-9 without dampers: dj = 0)
    assert worst < 1e-8


def test_one_pass_step_system_is_the_kernels_one_after_the_other_bitwise():
    rng = np.random.default_rng(4)
    for p, q, v, dj, _b, x3 in _cases():
        K, C = np.zeros(NDOF), np.zeros(NDOF)
        chain.linear_diagonal(p, K, C)
        xm, qh, gam = rng.normal(size=NDOF), rng.normal(size=NDOF) * 0.1, 1e-3
        # one after the other
        M, F = np.zeros((NDOF, NDOF)), np.zeros(NDOF)
        P, VP, AB, chi, chid = _scratch()
        chain.assemble_fast(q, v, p, M, F, P, VP, AB, chi, chid, np.zeros((N + 1, chain._NS)), False)
        mvh = np.zeros(NDOF)
        chain.mass_times(q, p, xm, mvh, P, chi, np.zeros((N + 1, 4)))
        rhs = mvh + gam * (F - K * qh)
        H, B, U, x = np.zeros((N, 6)), np.zeros((4, 3)), np.zeros(N), np.zeros(NDOF)
        assert chain.tree_factor(q, p, dj, P, chi, H, B)
        chain.tree_solve(p, H, B, rhs, x3, x, U)
        # in one pass
        F2, mvh2, out = np.zeros(NDOF), np.zeros(NDOF), np.zeros(NDOF)
        P2, VP2, AB2, chi2, chid2 = _scratch()
        H2, B2, U2, W2 = np.zeros((N, 6)), np.zeros((4, 3)), np.zeros(N), np.zeros((N + 1, 4))
        assert chain.step_system(q, v, p, xm, gam, K, qh, dj, x3, F2, mvh2, out, P2, VP2, AB2, chi2, chid2, W2, H2,
                                 B2, U2, False)
        assert np.array_equal(F2, F) and np.array_equal(mvh2, mvh) and np.array_equal(out, x)
        assert np.array_equal(H2, H) and np.array_equal(B2, B)
        assert np.array_equal(P2, P) and np.array_equal(chi2, chi)
        # again (a corrector pass): F at another state, the same M xm and factor: assemble_fast's F and tree_solve
        q2, v2 = q + rng.normal(size=NDOF) * 0.01, v + rng.normal(size=NDOF) * 0.1
        chain.assemble_fast(q2, v2, p, M, F, P, VP, AB, chi, chid, np.zeros((N + 1, chain._NS)), False)
        chain.tree_solve(p, H, B, mvh + gam * (F - K * qh), x3, x, U)
        out2, garbage = np.zeros(NDOF), np.full(NDOF, np.nan)  # (xm and dj are not read)
        assert chain.step_system(q2, v2, p, garbage, gam, K, qh, garbage, x3, F2, mvh2, out2, P2, VP2, AB2, chi2,
                                 chid2, W2, H2, B2, U2, True)
        assert np.array_equal(F2, F) and np.array_equal(out2, x) and np.array_equal(mvh2, mvh)
        assert np.array_equal(H2, H) and np.array_equal(B2, B)


def test_not_positive_definite_is_refused_by_the_factor_the_one_pass_step_and_the_implicit_step():
    p, q, v, dj, _b, _x3 = _cases()[0]
    P, VP, AB, chi, chid = _scratch()
    chain.kinematics(q, v, p, P, VP, AB, chi, chid)
    H, B = np.zeros((N, 6)), np.zeros((4, 3))
    bad = dj.copy()
    bad[7] = -1.0  # a joint with a negative "spring" far beyond its inertia
    heavy = p.copy()
    heavy[I_MX] = -1.0  # a body with negative mass
    assert chain.tree_factor(q, p, dj, P, chi, H, B)
    assert not chain.tree_factor(q, p, bad, P, chi, H, B)
    assert not chain.tree_factor(q, heavy, dj, P, chi, H, B)
    z = np.zeros(NDOF)
    for row, d in ((p, bad), (heavy, dj)):
        assert not chain.step_system(q, v, row, z, 1e-3, z, z, d, 0.0, np.zeros(NDOF), np.zeros(NDOF),
                                     np.zeros(NDOF), *_scratch(), np.zeros((N + 1, 4)), H, B, np.zeros(N), False)
    C = np.zeros(NDOF)
    C[7] = -1e4  # γC = -1 at γ = 1e-4: the step's matrix is not positive definite
    assert not _step(p, C * 0.0, C, q, v, q, v, 1e-4, 0.1, 0.0, 0)[2]


def _step(p, K, C, qt, vt, qh, vh, gam, th, om, corrections):
    """(q, v, ok) of fast._implicit_step."""
    q, v = np.zeros(NDOF), np.zeros(NDOF)
    P, VP, AB, chi, chid = _scratch()
    ok = fast._implicit_step(p, qt.copy(), vt.copy(), qh, vh, gam, th, om, q, v, np.zeros((N, 6)), np.zeros((4, 3)),
                             np.zeros(NDOF), K, C, np.zeros(NDOF), P, VP, AB, chi, chid, corrections, np.zeros(NDOF),
                             np.zeros(NDOF), np.zeros((N + 1, 4)), np.zeros(N))
    return q, v, ok


def _dense_step(p, K, C, qs, vs, mvh_at, qh, vh, gam, om):
    """The dense solution of (M̃ + γC + γ²K) v = M̃ v̂ + γ(F − K q̂), M̃ at mvh_at, F at (qs, vs), θ0' = om."""
    M_pred, _F, _P, _chi = _assembled(mvh_at[0], mvh_at[1], p)
    _M, F, _P, _chi = _assembled(qs, vs, p)
    clamped = p[I_CLAMP_BODY] > 0.5
    A = M_pred + np.diag(gam * C + gam * gam * K)
    rhs = M_pred @ vh + gam * (F - K * qh)
    if clamped:
        A[:3, :], A[:, :3] = 0.0, 0.0
        A[0, 0] = A[1, 1] = A[2, 2] = 1.0
        rhs[:3] = 0.0
    rhs -= A[:, 3] * om
    A[3, :], A[:, 3], A[3, 3], rhs[3] = 0.0, 0.0, 1.0, om
    return np.linalg.solve(A, rhs)


@pytest.mark.parametrize("clamp", [0.0, 1.0])
def test_the_implicit_step_solves_its_linear_system_and_its_corrector_passes(clamp):
    """fast._implicit_step's velocity is the dense solution of (M̃ + γC + γ²K) v = M̃ v̂ + γ(F̃ − K q̂) at its
    predictor, θ0' prescribed, and q = q̂ + γ v; each corrector pass re-solves with F at the state the pass
    before left and the same matrix (M̃ and its factor of the predictor)."""
    rng = np.random.default_rng(8)
    for model in ("paper", "tank"):
        p = np.ascontiguousarray(_row("best_energy", model)).copy()
        p[I_CLAMP_BODY] = clamp
        K, C = np.zeros(NDOF), np.zeros(NDOF)
        chain.linear_diagonal(p, K, C)
        for _ in range(3):
            qt, vt = rng.normal(size=NDOF) * 0.3, rng.normal(size=NDOF) * 0.5
            qh, vh = qt + rng.normal(size=NDOF) * 1e-3, vt + rng.normal(size=NDOF) * 1e-2
            if clamp:
                for a in (qt, vt, qh, vh):
                    a[:3] = 0.0
            gam, th, om = 6 * 2e-3 / 11, 0.2, -1.5
            qs, vs = qt.copy(), vt.copy()
            qs[3], vs[3] = th, om
            free = np.arange(NDOF) != 3  # (θ0 is the actuator's, not q̂ + γ θ0')
            want_q, want_v = qs, vs
            for corrections in range(3):
                # the dense reference: the pass before's state for F, the predictor's M̃ throughout
                want_v = _dense_step(p, K, C, want_q, want_v, (qs, vs), qh, vh, gam, om)
                want_q = qh + gam * want_v
                want_q[3] = th
                q, v, ok = _step(p, K, C, qt, vt, qh, vh, gam, th, om, corrections)
                assert ok
                assert np.allclose(v, want_v, rtol=0, atol=1e-9 * np.abs(want_v).max())
                assert np.allclose(q[free], want_q[free], rtol=0, atol=1e-12 * np.abs(q).max())
                assert v[3] == om and q[3] == th
                if clamp:
                    assert np.all(v[:3] == 0.0) and np.all(q[:3] == 0.0)


@pytest.mark.parametrize("clamp", [0.0, 1.0])
def test_an_impact_conserves_the_free_coordinates_momentum(clamp):
    """fast._impact: θ0' jumps by dv3 and the free velocities by −M_rr⁻¹ M_r3 dv3, so M (Δv) vanishes on
    every free row (and a clamped body does not move)."""
    rng = np.random.default_rng(2)
    p = np.ascontiguousarray(_row("best_speed", "tank")).copy()
    p[I_CLAMP_BODY] = clamp
    for _ in range(4):
        q, v = rng.normal(size=NDOF) * 0.3, rng.normal(size=NDOF)
        v2 = v.copy()
        P, VP, AB, chi, chid = _scratch()
        assert fast._impact(p, q, v2, 2.5, np.zeros(NDOF), np.zeros(NDOF), P, VP, AB, chi, chid, np.zeros((N, 6)),
                            np.zeros((4, 3)), np.zeros(NDOF), np.zeros(N), np.zeros((N + 1, 4)), np.zeros(NDOF))
        dv = v2 - v
        assert dv[3] == pytest.approx(2.5, rel=1e-15)
        M, _F, _P, _chi = _assembled(q, v, p)
        mom = M @ dv
        mom[3] = 0.0
        if clamp:
            assert np.all(dv[:3] == 0.0)
            mom[:3] = 0.0  # (the clamp's reaction)
        assert np.max(np.abs(mom)) <= 1e-12 * np.abs(M).max() * np.abs(dv).max()

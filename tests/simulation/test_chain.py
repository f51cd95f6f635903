"""Equations of motion: assembly, energy, invariants (rest, mirror symmetry, settling, static deflection)."""

import math

import numpy as np
import pytest

from fishfab.designs import Design, get_design
from fishfab.simulation import DEFAULT_PARAMETERS, chain, fast, simulate
from fishfab.simulation.parameters import (
    I_CLAMP_ACT,
    I_CLAMP_BODY,
    I_IMAG,
    I_JB,
    I_MADD,
    I_MSTRUCT,
    I_MX,
    I_MY,
    I_TIPFY,
    derived_parameters,
    first_mode_rad_s,
)

N = DEFAULT_PARAMETERS.n_segments
NDOF = chain.n_dof(N)


def _row(design=None):
    design = design or get_design("best_speed")
    return derived_parameters(design.genes(), DEFAULT_PARAMETERS)[0]


def _assemble_both(q, v, p):
    M1, F1 = np.zeros((NDOF, NDOF)), np.zeros(NDOF)
    M2, F2 = np.zeros((NDOF, NDOF)), np.zeros(NDOF)
    sc = chain.chain_scratch(N)
    chain.assemble(q, v, p, M1, F1, *sc)
    chain.assemble_fast(q, v, p, M2, F2, *sc[:5], np.zeros((N + 1, chain._NS)))
    return M1, F1, M2, F2


def test_fast_assembly_equals_direct_assembly():
    rng = np.random.default_rng(1)
    p = _row()
    p[I_TIPFY] = 0.003  # exercise the external tip load too
    for _ in range(5):
        q, v = rng.normal(size=NDOF) * 0.6, rng.normal(size=NDOF)
        M1, F1, M2, F2 = _assemble_both(q, v, p)
        assert np.allclose(M1, M2, rtol=1e-12, atol=1e-16)
        assert np.allclose(F1, F2, rtol=1e-10, atol=1e-14)
        assert np.allclose(M1, M1.T)
        assert np.all(np.linalg.eigvalsh(M1) > 0)


def _kinetic_energy_by_quadrature(q, v, p):
    """½∫(μ_s|v|² + m (v·n)²) dσ over the fin + body (Kirchhoff, with added masses) + magnet."""
    P, VP, AB, chi, chid, *_ = chain.chain_scratch(N)
    chain.kinematics(q, v, p, P, VP, AB, chi, chid)
    d = p[2] / N
    sig = np.linspace(0, d, 2001)
    e = 0.0
    for s in range(N):
        n_hat = np.array([-chi[s, 2], chi[s, 1]])
        vel = VP[s][None, :] + sig[:, None] * chid[s] * n_hat[None, :]
        dens = p[I_MSTRUCT] * np.sum(vel ** 2, axis=1) + p[I_MADD] * (vel @ n_hat) ** 2
        e += 0.5 * np.trapezoid(dens, sig)
    c, s_ = math.cos(q[2]), math.sin(q[2])
    u, w = v[0] * c + v[1] * s_, -v[0] * s_ + v[1] * c
    e += 0.5 * (p[I_MX] * u * u + p[I_MY] * w * w + p[I_JB] * v[2] ** 2 + p[I_IMAG] * (v[2] + v[3]) ** 2)
    return e


def test_mass_matrix_gives_the_kinetic_energy_of_body_fin_and_added_mass():
    rng = np.random.default_rng(2)
    p = _row(get_design("dominated"))
    for _ in range(3):
        q, v = rng.normal(size=NDOF) * 0.5, rng.normal(size=NDOF)
        M, _, _, _ = _assemble_both(q, v, p)
        assert 0.5 * v @ M @ v == pytest.approx(_kinetic_energy_by_quadrature(q, v, p), rel=1e-6)


def test_zero_drive_leaves_the_fish_at_rest():
    design = Design.from_edge_units(3.8, 0.0, 3.8, 1.0, 5e-5, name="off")
    res = simulate(design, duration_s=2.0, record=True)
    assert res.speed_m_s == 0.0
    assert np.all(res.com_m == 0.0) and np.all(res.heading_rad == 0.0)
    assert np.allclose(res.joints_m[:, :, 1], 0.0, atol=1e-15)  # the fin stays straight behind the body
    ref = simulate(design, duration_s=2.0, reference=True)
    assert ref.speed_m_s == 0.0


@pytest.mark.parametrize("name", ["best_speed", "hand_chosen"])
def test_mirrored_drive_gives_a_mirrored_trajectory(name):
    design = get_design(name)
    a = simulate(design, duration_s=4.0, record=True)
    b = simulate(design, duration_s=4.0, record=True, mirror=True)
    assert b.speed_m_s == pytest.approx(a.speed_m_s, rel=1e-9)
    assert np.allclose(b.com_m[:, 0], a.com_m[:, 0], atol=1e-12)
    assert np.allclose(b.com_m[:, 1], -a.com_m[:, 1], atol=1e-12)
    assert np.allclose(b.heading_rad, -a.heading_rad, atol=1e-12)
    assert np.allclose(b.base_angle_rad, -a.base_angle_rad, atol=1e-12)
    assert np.max(np.abs(a.com_m[:, 1])) > 1e-4  # there is a lateral drift to mirror


def test_passive_fin_released_from_a_bend_settles():
    p = _row(Design.from_edge_units(1.0, 0.0, 3.5, 1.0, 2e-4))
    p[I_CLAMP_ACT] = 1.0
    q0 = np.zeros(NDOF)
    q0[4:] = 0.08  # a smooth bend, 0.72 rad in total
    h = 1e-3
    n = 3000
    rq, rv = np.zeros((n // 100 + 1, NDOF)), np.zeros((n // 100 + 1, NDOF))
    fast.run(p, h, n, 100, rq, rv, q0, 0, 0.0, 0)  # (all arguments: the one compilation of run)
    bend = np.abs(rq[:, 4:]).max(axis=1)
    assert bend[0] == pytest.approx(0.08)
    assert bend[-1] < 1e-3 * bend[0]
    assert np.abs(rv[-1, 4:]).max() < 1e-3  # joint rates [rad/s]
    # the body recoils while the fin straightens and then only glides (quadratic drag, slow decay)
    assert np.abs(rq[:, :3]).max() > 0 and np.hypot(*rv[-1, :2]) < np.hypot(*rv[:, :2].T).max()


@pytest.mark.parametrize("ks", [2e-4, 3e-3])
def test_static_tip_deflection_matches_the_cantilever_formula(ks):
    length, height = 0.03, 0.01
    design = Design(1.0, 0.0, length, height, ks)
    p = derived_parameters(design.genes(), DEFAULT_PARAMETERS)[0]
    p[I_CLAMP_BODY] = 1.0
    p[I_CLAMP_ACT] = 1.0
    kj = DEFAULT_PARAMETERS.joint_spring_factor * ks
    d = length / N
    load = 1e-3 * length * kj / (d * d * sum(i * i for i in range(1, N)))  # deflection 0.1 % of L
    p[I_TIPFY] = load
    w1 = first_mode_rad_s(length, height, ks, DEFAULT_PARAMETERS)
    zeta = DEFAULT_PARAMETERS.fin_damping_ratio
    t_settle = 12.0 / (w1 * (zeta - math.sqrt(max(zeta * zeta - 1, 0.0))))
    h = min(1e-3, 0.02 / w1)
    n = int(t_settle / h) + 2
    rq, rv = np.zeros((2, NDOF)), np.zeros((2, NDOF))
    fast.run(p, h, n, n, rq, rv, np.zeros(NDOF), 0, 0.0, 0)
    tip = chain.joint_positions(rq[1], p)[-1]
    discrete = chain.static_tip_deflection_m(load, length, ks, N, DEFAULT_PARAMETERS.joint_spring_factor)
    continuum = load * length ** 3 / (3 * ks * length)  # P L³ / (3 EI), EI = K_s L (paper eq. 6)
    assert tip[1] == pytest.approx(discrete, rel=2e-3)
    assert tip[1] == pytest.approx(continuum, rel=0.06)  # the (N-1) K_s chain is 5 % stiffer under a tip load
    assert np.abs(rv[1]).max() < 1e-6 * w1


def test_joint_spring_mapping_matches_the_beam_under_an_end_moment():
    # k_j = (N-1) K_s: N-1 joints in series rotate the tip by M/K_s = M L / EI, like the continuous beam
    # (checked on the joint springs the kernels actually receive, and for another segment count)
    from fishfab.simulation.parameters import I_KJ
    ks, moment = 1e-3, 2e-5
    for nseg in (10, 5):
        params = DEFAULT_PARAMETERS.with_values(n_segments=nseg)
        kj = derived_parameters(Design(1.0, 0.5, 0.03, 0.01, ks).genes(), params)[0, I_KJ]
        chain_rotation = (nseg - 1) * moment / kj  # joints 2..N in series
        assert chain_rotation == pytest.approx(moment / ks, rel=1e-12)


def test_nonphysical_design_is_rejected():
    from fishfab.errors import DesignError
    with pytest.raises(DesignError, match="greater than zero"):
        simulate(Design(1.0, 0.5, -0.03, 0.01, 1e-3))
    with pytest.raises(DesignError, match="0 to 1"):
        simulate(Design(1.0, 1.5, 0.03, 0.01, 1e-3))

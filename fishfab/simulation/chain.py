"""Equations of motion of the fish: a planar rigid body plus an N-segment flexible fin.

Generalized coordinates (n = N + 3 of them, SI):
    q = [X, Y, ψ, θ0, q_2 … q_N]
X, Y: body centre of mass [m]; ψ: heading [rad]; θ0: actuator (magnet) angle relative to the body
[rad]; q_j: joint angle between fin segments j-1 and j [rad]. Segment 1 is fixed to the magnet.
Segment i points root → tip along m̂_i = (cos χ_i, sin χ_i), χ_i = ψ + π + θ0 + Σ_{j≤i} q_j, with
normal n̂_i = ẑ × m̂_i. Joint points P_0 (fin root, a distance c behind the centre of mass) … P_N (tip).

The equations are M(q) q̈ = F(q, q̇) − K q − C q̇, assembled by Kane's method (virtual power): every
force density on the fin is projected on the velocity Jacobian of its material point.

* M holds the body (with its added masses), the magnet, the fin's structural mass and — because
  the fin's added mass exceeds its structural mass 2–7× — the acceleration terms of Lighthill's
  reactive force (paper eq. 2), which act on the fin's normal velocity only.
* F holds everything else: Lighthill's velocity terms per segment and the trailing-edge force
  (paper eq. 3), a resistive crossflow drag on the fin, the fin's centripetal terms, the body's
  Kirchhoff terms (Munk moment), body drag, lift and drag moment.
* K, C are the joint springs and dampers, diagonal in these coordinates (`linear_diagonal`).
* θ0 is not free: the actuator model (actuator.py, coupling A of docs/model.md) prescribes θ0(t),
  so the θ0 row is replaced by θ0'' = prescribed (`prescribe_actuator`); the other rows carry the
  fin–body reaction to it.

The kernels are numba-compiled and shared by the fast path (fast.py) and the reference (reference.py).
docs/model.md writes the equations out.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .parameters import (
    I_CJ,
    I_CLAMP_BODY,
    I_DRAG,
    I_FINDRAG,
    I_IMAG,
    I_JB,
    I_KD,
    I_KJ,
    I_LIFT,
    I_MADD,
    I_MSTRUCT,
    I_MX,
    I_MY,
    I_NSEG,
    I_ROOT,
    I_SEG,
    I_TIPFX,
    I_TIPFY,
)

#: 2-point Gauss abscissae on [0, 1] (the crossflow drag is integrated per segment with them)
GAUSS_LO = 0.5 - 0.5 / math.sqrt(3.0)
GAUSS_HI = 0.5 + 0.5 / math.sqrt(3.0)


def n_dof(n_segments: int) -> int:
    """Return the number of generalized coordinates for an N-segment fin (N + 3)."""
    return n_segments + 3


#: Joint angles up to this [rad] turn the segment tangents by series for their sine and cosine
#: (small_cos_sin) instead of two library calls per segment (the calls were 0.12 µs of a 0.5-µs
#: assembly of F)
SMALL_JOINT_RAD = 0.5


@njit(cache=True, inline="always")
def small_cos_sin(x):
    """Return (cos x, sin x) for |x| <= SMALL_JOINT_RAD [rad] by their Taylor series to the x^14 and x^13
    terms (truncation error under 1e-18 and 3e-17 at 0.5 rad, below rounding)."""
    x2 = x * x
    c = 1.0 + x2 * (-1.0 / 2.0 + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40320.0 + x2 * (
        -1.0 / 3628800.0 + x2 * (1.0 / 479001600.0 + x2 * (-1.0 / 87178291200.0)))))))
    sn = x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362880.0 + x2 * (
        -1.0 / 39916800.0 + x2 * (1.0 / 6227020800.0)))))))
    return c, sn


@njit(cache=True)
def kinematics(q, v, p, P, VP, AB, chi, chid):
    """Fill joint points P (N+1, 2) [m], their velocities VP [m/s] and velocity-product
    accelerations AB [m/s²] (the acceleration at q̈ = 0), segment angles chi (N, 3) = [χ, cos χ, sin χ]
    and rates chid [rad/s]."""
    nseg = int(p[I_NSEG])
    d = p[I_SEG]
    c = p[I_ROOT]
    psi = q[2]
    r = v[2]
    cp = math.cos(psi)
    sp = math.sin(psi)
    # P_0 = (X, Y) - c e_x ; v = V - c r e_y ; a_bias = + c r² e_x
    P[0, 0] = q[0] - c * cp
    P[0, 1] = q[1] - c * sp
    VP[0, 0] = v[0] + c * r * sp
    VP[0, 1] = v[1] - c * r * cp
    AB[0, 0] = c * r * r * cp
    AB[0, 1] = c * r * r * sp
    ang = psi + math.pi + q[3]
    angd = r + v[3]
    mx = math.cos(ang)
    my = math.sin(ang)
    for s in range(nseg):
        if s > 0:
            qj = q[3 + s]
            ang += qj
            angd += v[3 + s]
            if abs(qj) <= SMALL_JOINT_RAD:
                # the previous segment's tangent turned by the joint angle (its sine and cosine by series)
                cq, sq = small_cos_sin(qj)
                mx, my = mx * cq - my * sq, my * cq + mx * sq
            else:
                mx = math.cos(ang)
                my = math.sin(ang)
        chi[s, 0] = ang
        chi[s, 1] = mx
        chi[s, 2] = my
        chid[s] = angd
        P[s + 1, 0] = P[s, 0] + d * mx
        P[s + 1, 1] = P[s, 1] + d * my
        VP[s + 1, 0] = VP[s, 0] - d * angd * my
        VP[s + 1, 1] = VP[s, 1] + d * angd * mx
        AB[s + 1, 0] = AB[s, 0] - d * angd * angd * mx
        AB[s + 1, 1] = AB[s, 1] - d * angd * angd * my


@njit(cache=True)
def _columns(q, P, s, gx, gy, e):
    """Fill the velocity-Jacobian columns at the root P_s of segment s for the DOFs 0 … 3+s."""
    for k in range(4 + s):
        if k == 0:
            gx[k] = 1.0
            gy[k] = 0.0
            e[k] = 0.0
        elif k == 1:
            gx[k] = 0.0
            gy[k] = 1.0
            e[k] = 0.0
        else:
            if k == 2:
                ox = q[0]
                oy = q[1]
            else:  # k = 3: θ0 pivots on P_0; k = 3 + j: joint j pivots on P_j
                ox = P[k - 3, 0]
                oy = P[k - 3, 1]
            gx[k] = -(P[s, 1] - oy)
            gy[k] = P[s, 0] - ox
            e[k] = 1.0


@njit(cache=True)
def body_terms(q, v, p, M, F, need_M=True):
    """Add the body's mass matrix (with added masses, magnet inertia) and forces to M, F (upper triangle):
    Kirchhoff terms with the Munk moment, drag ½ρSC_D|V|V, lift ½ρSC_L β|V|² ⟂ V, drag moment −K_D r|r|."""
    psi = q[2]
    cp = math.cos(psi)
    sp = math.sin(psi)
    mxb = p[I_MX]
    myb = p[I_MY]
    if need_M:
        M[0, 0] += mxb * cp * cp + myb * sp * sp
        M[0, 1] += (mxb - myb) * cp * sp
        M[1, 1] += mxb * sp * sp + myb * cp * cp
        M[2, 2] += p[I_JB] + p[I_IMAG]
        M[2, 3] += p[I_IMAG]
        M[3, 3] += p[I_IMAG]
    u = v[0] * cp + v[1] * sp
    vv = -v[0] * sp + v[1] * cp
    r = v[2]
    # M V̇ = F - r (M_x - M_y) R [v, u];  J ṙ = (M_x - M_y) u v + M_z
    F[0] -= r * (mxb - myb) * (cp * vv - sp * u)
    F[1] -= r * (mxb - myb) * (sp * vv + cp * u)
    F[2] += (mxb - myb) * u * vv
    speed = math.sqrt(u * u + vv * vv)
    fbx = -p[I_DRAG] * speed * u
    fby = -p[I_DRAG] * speed * vv
    if speed > 0.0:
        beta = math.atan2(vv, abs(u))
        sgn = 1.0 if u >= 0.0 else -1.0
        lift = p[I_LIFT] * speed * beta  # |F_L| / |V| = ½ ρ S C_L β |V|
        fbx += lift * vv * sgn
        fby -= lift * abs(u)
    F[0] += fbx * cp - fby * sp
    F[1] += fbx * sp + fby * cp
    F[2] -= p[I_KD] * r * abs(r)


@njit(cache=True, inline="always")
def segment_forces(s, mx, my, w, VP, AB, madd, cdf, d, d2):
    """Return (f_n [N], moment about the segment root [N·m], f_m [N], A_n [m/s²]) of segment s at q̈ = 0.

    Lighthill's reactive force (paper eq. 2) without its acceleration terms (those are in the mass
    matrix): f = -m[(A_n - χ̇ V_m) n̂ - (V_n + σχ̇) χ̇ m̂] integrated over the segment, plus the
    resistive crossflow drag -½ρ C_Dfin d |v_n| v_n by 2-point Gauss quadrature (cdf = ½ρ C_Dfin d
    [kg/m²]). (mx, my) is the segment tangent, w = χ̇ [rad/s], d = Δ [m], d2 = Δ²/2 [m²].
    """
    nx = -my
    ny = mx
    vn = VP[s, 0] * nx + VP[s, 1] * ny
    vm = VP[s, 0] * mx + VP[s, 1] * my
    an = AB[s, 0] * nx + AB[s, 1] * ny
    fn = -madd * (an - w * vm) * d
    mn = -madd * (an - w * vm) * d2
    fm = madd * w * (vn * d + w * d2)
    if cdf > 0.0:
        u1 = vn + GAUSS_LO * d * w
        u2 = vn + GAUSS_HI * d * w
        f1 = -cdf * abs(u1) * u1 * 0.5 * d
        f2 = -cdf * abs(u2) * u2 * 0.5 * d
        fn += f1 + f2
        mn += f1 * GAUSS_LO * d + f2 * GAUSS_HI * d
    return fn, mn, fm, an


@njit(cache=True, inline="always")
def tip_force(p, chi, VP, nseg, madd):
    """Return (f_x, f_y) [N], the world-frame force at the fin tip P_N: Lighthill's trailing-edge force
    (paper eq. 3), −½ m w_n² m̂ + m w_n u_t n̂ with the tip's normal and tangential velocities w_n, u_t,
    plus the external constant tip load of the static tests (madd = m [kg/m])."""
    s = nseg - 1
    mx = chi[s, 1]
    my = chi[s, 2]
    nx = -my
    ny = mx
    vtx = VP[nseg, 0]
    vty = VP[nseg, 1]
    wn = vtx * nx + vty * ny
    ut = vtx * mx + vty * my
    ftx = -0.5 * madd * wn * wn * mx + madd * wn * ut * nx + p[I_TIPFX]
    fty = -0.5 * madd * wn * wn * my + madd * wn * ut * ny + p[I_TIPFY]
    return ftx, fty


@njit(cache=True, inline="always")
def fin_constants(p):
    """Return the fin constants of kernel row p that both assemblies use: (N, n = N + 3, segment
    length Δ [m], Δ²/2 [m²], Δ³/3 [m³], added mass m, structural mass μ_s, m + μ_s [kg/m],
    crossflow drag ½ρC_Dfin d [kg/m²])."""
    nseg = int(p[I_NSEG])
    d = p[I_SEG]
    madd = p[I_MADD]
    ms = p[I_MSTRUCT]
    return nseg, nseg + 3, d, 0.5 * d * d, d * d * d / 3.0, madd, ms, madd + ms, p[I_FINDRAG]


@njit(cache=True)
def assemble(q, v, p, M, F, P, VP, AB, chi, chid, gx, gy, e):
    """Fill the mass matrix M (n, n) [kg, kg·m, kg·m²] and the nonlinear generalized forces F (n,)
    [N, N·m] at state (q, v); scratch arrays P, VP, AB (N+1, 2), chi (N, 3), chid (N,), gx, gy, e (n,)."""
    nseg, n, d, d2, d3, madd, ms, mt, cdf = fin_constants(p)
    for i in range(n):
        F[i] = 0.0
        for j in range(n):
            M[i, j] = 0.0
    kinematics(q, v, p, P, VP, AB, chi, chid)
    # ---- fin segments: Lighthill reactive force (eq. 2) + structural inertia ----
    for s in range(nseg):
        _columns(q, P, s, gx, gy, e)
        mx = chi[s, 1]
        my = chi[s, 2]
        nx = -my
        ny = mx
        w = chid[s]
        fn, mn, fm, an = segment_forces(s, mx, my, w, VP, AB, madd, cdf, d, d2)
        nk = 4 + s
        for k in range(nk):
            ak = gx[k] * nx + gy[k] * ny
            bk = gx[k] * mx + gy[k] * my
            F[k] += fn * ak + e[k] * mn + fm * bk
            # structural: -μ_s ∫ a_bias(σ)·c_k(σ) dσ, a_bias(σ) = a_P - σ χ̇² m̂
            F[k] -= ms * (d * (AB[s, 0] * gx[k] + AB[s, 1] * gy[k]) + d2 * (e[k] * an - w * w * bk))
            for l in range(k, nk):
                al = gx[l] * nx + gy[l] * ny
                val = (mt * (d2 * (ak * e[l] + al * e[k]) + d3 * e[k] * e[l])
                       + madd * d * ak * al + ms * d * (gx[k] * gx[l] + gy[k] * gy[l]))
                M[k, l] += val
    # ---- trailing-edge force (eq. 3) and external tip load, applied at the tip P_N ----
    s = nseg - 1
    _columns(q, P, s, gx, gy, e)
    ftx, fty = tip_force(p, chi, VP, nseg, madd)
    nx = -chi[s, 2]
    ny = chi[s, 1]
    for k in range(n):
        tx = gx[k] + d * e[k] * nx
        ty = gy[k] + d * e[k] * ny
        F[k] += ftx * tx + fty * ty
    body_terms(q, v, p, M, F)
    for k in range(n):
        for l in range(k + 1, n):
            M[l, k] = M[k, l]


#: Columns of the per-segment sums used by assemble_fast
_NS = 16

#: fastmath for the hot kernels: off, so results are bitwise identical in every process (a freshly
#: compiled worker and a cache-loaded parent gave 1e-14 differences with it on), for ~5 % of speed
FASTMATH = False


@njit(cache=True, fastmath=FASTMATH)
def assemble_fast(q, v, p, M, F, P, VP, AB, chi, chid, S, need_M=True):
    """Same result as `assemble` (M (n, n) and F (n,) at state (q, v)) in O(n²) instead of O(N n²).

    Every Jacobian column of a fin point is a rotation about a pivot O_k (or a translation), so each
    entry M_kl and F_k is a polynomial in O_k, O_l whose coefficients are suffix sums over the
    segments distal to the joints; S (N+1, 16) is the scratch for those sums. With need_M False only F
    is computed and M is left untouched (the fast path's corrector pass).
    """
    nseg, n, d, d2, d3, madd, ms, mt, cdf = fin_constants(p)
    for i in range(n):
        F[i] = 0.0
        if need_M:
            for j in range(n):
                M[i, j] = 0.0
    kinematics(q, v, p, P, VP, AB, chi, chid)
    for c in range(_NS):
        S[nseg, c] = 0.0
    ftx0 = 0.0
    fty0 = 0.0
    for s in range(nseg - 1, -1, -1):
        mx = chi[s, 1]
        my = chi[s, 2]
        nx = -my
        ny = mx
        w = chid[s]
        fn, mn, fm, an = segment_forces(s, mx, my, w, VP, AB, madd, cdf, d, d2)
        px = P[s, 0]
        py = P[s, 1]
        # generalized force of angle k: G·(P - O_k) + c ; of translations: T
        gxs = fn * mx - fm * nx - ms * d * AB[s, 1] - ms * d2 * w * w * nx
        gys = fn * my - fm * ny + ms * d * AB[s, 0] - ms * d2 * w * w * ny
        cs = mn - ms * d2 * an
        tx = fn * nx + fm * mx - ms * d * AB[s, 0] + ms * d2 * w * w * mx
        ty = fn * ny + fm * my - ms * d * AB[s, 1] + ms * d2 * w * w * my
        ftx0 += tx
        fty0 += ty
        S[s, 13] = S[s + 1, 13] + gxs
        S[s, 14] = S[s + 1, 14] + gys
        S[s, 15] = S[s + 1, 15] + gxs * px + gys * py + cs
        if not need_M:
            continue
        wp = mx * px + my * py
        S[s, 0] = S[s + 1, 0] + 1.0
        S[s, 1] = S[s + 1, 1] + wp
        S[s, 2] = S[s + 1, 2] + mx
        S[s, 3] = S[s + 1, 3] + my
        S[s, 4] = S[s + 1, 4] + wp * wp
        S[s, 5] = S[s + 1, 5] + wp * mx
        S[s, 6] = S[s + 1, 6] + wp * my
        S[s, 7] = S[s + 1, 7] + mx * mx
        S[s, 8] = S[s + 1, 8] + mx * my
        S[s, 9] = S[s + 1, 9] + my * my
        S[s, 10] = S[s + 1, 10] + px * px + py * py
        S[s, 11] = S[s + 1, 11] + px
        S[s, 12] = S[s + 1, 12] + py
    # trailing-edge force (eq. 3) and external tip load at P_N
    ftx, fty = tip_force(p, chi, VP, nseg, madd)
    tipx = P[nseg, 0]
    tipy = P[nseg, 1]
    F[0] = ftx0 + ftx
    F[1] = fty0 + fty
    # mass matrix: translations
    if need_M:
        M[0, 0] = madd * d * S[0, 9] + ms * d * S[0, 0]
        M[0, 1] = -madd * d * S[0, 8]
        M[1, 1] = madd * d * S[0, 7] + ms * d * S[0, 0]
    for k in range(2, n):
        if k == 2:
            ox = q[0]
            oy = q[1]
            s0 = 0
        else:
            ox = P[k - 3, 0]
            oy = P[k - 3, 1]
            s0 = k - 3 if k > 3 else 0
        # forces on angle k: Σ G·(P - O) + c, plus the tip force's moment about O
        F[k] = S[s0, 15] - (S[s0, 13] * ox + S[s0, 14] * oy) + (-(tipy - oy) * ftx + (tipx - ox) * fty)
        if not need_M:
            continue
        cnt = S[s0, 0]
        smx = S[s0, 2]
        smy = S[s0, 3]
        swmx = S[s0, 5]
        swmy = S[s0, 6]
        spx = S[s0, 11]
        spy = S[s0, 12]
        # translation-angle entries: a_0 = n_x = -m_y, a_1 = n_y = m_x; g_0·g_k = -(P-O)_y, g_1·g_k = (P-O)_x
        mo_y = S[s0, 8] * ox + S[s0, 9] * oy  # Σ m_y (m·O)
        mo_x = S[s0, 7] * ox + S[s0, 8] * oy  # Σ m_x (m·O)
        M[0, k] = -mt * d2 * smy + madd * d * (-swmy + mo_y) - ms * d * (spy - cnt * oy)
        M[1, k] = mt * d2 * smx + madd * d * (swmx - mo_x) + ms * d * (spx - cnt * ox)
    if need_M:
        # angle-angle entries: for pivots O_k, O_l (k <= l) and the segments distal to both (from s1(l)),
        # M_kl = A + B·(O_k + O_l) + O_kᵀ Q O_l, evaluated as A' + C·O_k with l's terms folded in
        for l in range(2, n):
            if l == 2:
                o2x = q[0]
                o2y = q[1]
            else:
                o2x = P[l - 3, 0]
                o2y = P[l - 3, 1]
            s1 = l - 3 if l > 3 else 0
            c1 = S[s1, 0]
            a0 = mt * d2 * 2.0 * S[s1, 1] + mt * d3 * c1 + madd * d * S[s1, 4] + ms * d * S[s1, 10]
            bx = -mt * d2 * S[s1, 2] - madd * d * S[s1, 5] - ms * d * S[s1, 11]
            by = -mt * d2 * S[s1, 3] - madd * d * S[s1, 6] - ms * d * S[s1, 12]
            qxx = madd * d * S[s1, 7] + ms * d * c1
            qxy = madd * d * S[s1, 8]
            qyy = madd * d * S[s1, 9] + ms * d * c1
            a1 = a0 + bx * o2x + by * o2y
            cx = qxx * o2x + qxy * o2y + bx
            cy = qxy * o2x + qyy * o2y + by
            M[2, l] = a1 + cx * q[0] + cy * q[1]
            for k in range(3, l + 1):
                M[k, l] = a1 + cx * P[k - 3, 0] + cy * P[k - 3, 1]
    body_terms(q, v, p, M, F, need_M)
    if need_M:
        for k in range(n):
            for l in range(k + 1, n):
                M[l, k] = M[k, l]


@njit(cache=True, fastmath=FASTMATH)
def mass_times(q, p, x, out, P, chi, W):
    """Fill out (n,) with M(q) x, the mass matrix of assemble_fast times a vector x (units of M times
    those of x), in O(N) without forming M: the joint points P (N+1, 2) [m] and segment angles chi
    (N, 3) must be those of q (as kinematics, or an assembly at q, left them); W (at least N rows of 3) is
    scratch.

    M x is the generalized force of the inertia of the velocity field J x: per segment s, with U_s the
    velocity of its root and Ω_s its rate under x, the point force μ_s Δ U + (m Δ A + (m + μ_s) Δ²/2 Ω) n̂
    at the root and the moment (m + μ_s)(Δ²/2 A + Δ³/3 Ω), A = U·n̂ (m the added and μ_s the structural
    mass per unit length [kg/m], Δ the segment length [m]); plus the body's and the magnet's terms
    (body_terms)."""
    nseg, n, d, d2, d3, madd, ms, mt, cdf = fin_constants(p)
    psi = q[2]
    cp = math.cos(psi)
    sp = math.sin(psi)
    # the root's velocity under x: translation plus the body's rotation about its centre of mass
    ux = x[0] - x[2] * (P[0, 1] - q[1])
    uy = x[1] + x[2] * (P[0, 0] - q[0])
    om = x[2] + x[3]
    fx = 0.0
    fy = 0.0
    for s in range(nseg):
        if s > 0:
            om += x[3 + s]
        mx = chi[s, 1]
        my = chi[s, 2]
        nx = -my
        ny = mx
        a = ux * nx + uy * ny
        gn = madd * d * a + mt * d2 * om
        gx = ms * d * ux + gn * nx
        gy = ms * d * uy + gn * ny
        W[s, 0] = gx
        W[s, 1] = gy
        # moment about the origin of the point force at the root, plus the segment's own moment
        W[s, 2] = P[s, 0] * gy - P[s, 1] * gx + mt * (d2 * a + d3 * om)
        fx += gx
        fy += gy
        ux += d * om * nx
        uy += d * om * ny
    out[0] = fx
    out[1] = fy
    # angles: Σ over the segments distal to the pivot O_k of (moment about the origin) − O_k × force
    sgx = 0.0
    sgy = 0.0
    smo = 0.0
    for s in range(nseg - 1, -1, -1):
        sgx += W[s, 0]
        sgy += W[s, 1]
        smo += W[s, 2]
        if s >= 1:
            out[3 + s] = smo - (P[s, 0] * sgy - P[s, 1] * sgx)
    out[3] = smo - (P[0, 0] * sgy - P[0, 1] * sgx)
    out[2] = smo - (q[0] * sgy - q[1] * sgx)
    mxb = p[I_MX]
    myb = p[I_MY]
    out[0] += (mxb * cp * cp + myb * sp * sp) * x[0] + (mxb - myb) * cp * sp * x[1]
    out[1] += (mxb - myb) * cp * sp * x[0] + (mxb * sp * sp + myb * cp * cp) * x[1]
    out[2] += (p[I_JB] + p[I_IMAG]) * x[2] + p[I_IMAG] * x[3]
    out[3] += p[I_IMAG] * (x[2] + x[3])


@njit(cache=True, inline="always")
def _with_segment(a, bx, by, cxx, cxy, cyy, nx, ny, d, d2, d3, madd, ms, mt):
    """Return the articulated inertia (a, bx, by, cxx, cxy, cyy) at a segment's root [kg·m², kg·m, kg] with
    the segment's own added: I = [[(m + μ_s)Δ³/3, (m + μ_s)Δ²/2 n̂ᵀ], [(m + μ_s)Δ²/2 n̂, μ_sΔ 1 + mΔ n̂n̂ᵀ]]
    in its twist (ω, u), n̂ = (nx, ny) its normal (tree_factor)."""
    return (a + mt * d3, bx + mt * d2 * nx, by + mt * d2 * ny, cxx + (ms * d + madd * d * nx * nx),
            cxy + madd * d * nx * ny, cyy + (ms * d + madd * d * ny * ny))


@njit(cache=True, inline="always")
def _across_joint(a, bx, by, cxx, cxy, cyy, r, ex, ey):
    """Return the articulated inertia of a segment and all distal ones as the parent segment sees it: the
    joint projected out (A − h hᵀ / D, h = (a, bx, by), r = 1/D) and moved to the parent's root
    (u' = u + ω Δ n̂, (ex, ey) = Δ n̂ of the parent)."""
    a, bx, by, cxx, cxy, cyy = (a - a * a * r, bx - a * bx * r, by - a * by * r,
                                cxx - bx * bx * r, cxy - bx * by * r, cyy - by * by * r)
    cnx = cxx * ex + cxy * ey
    cny = cxy * ex + cyy * ey
    return a + (2.0 * (bx * ex + by * ey) + cnx * ex + cny * ey), bx + cnx, by + cny, cxx, cxy, cyy


@njit(cache=True, inline="always")
def _store_joint(H, s, a, bx, by, r, ex, ey):
    """Keep joint s's share of the factor in row s of H: h = (a, bx, by), 1/D, the parent as Δ n̂."""
    H[s, 0] = a
    H[s, 1] = bx
    H[s, 2] = by
    H[s, 3] = r
    H[s, 4] = ex
    H[s, 5] = ey


@njit(cache=True, inline="always")
def _back_through_joint(H, s, u, bw, bx, by):
    """Return the solve's linear term (βω, βx, βy) at the parent's root after joint s, u = b_j + βω
    its joint's share (tree_solve)."""
    f = u * H[s, 3]
    bw -= H[s, 0] * f
    bx -= H[s, 1] * f
    by -= H[s, 2] * f
    return bw + (H[s, 4] * bx + H[s, 5] * by), bx, by


@njit(cache=True)
def _body_factor(q, p, P, a, bx, by, cxx, cxy, cyy, cp, sp, B):
    """Factor the body's 3 × 3 system Bᵀ I_A B + its own (added) masses into B (4, 3): Cholesky with
    reciprocal diagonal, and in row 3 the fin root relative to the centre of mass (rx, ry) [m] (the first
    segment's twist is (x2 [+ x3], x0 − x2 ry, x1 + x2 rx)); I_A = (a, bx, by, cxx, cxy, cyy) is the
    articulated inertia at the fin root with the magnet's. False if not positive definite."""
    rx = P[0, 0] - q[0]
    ry = P[0, 1] - q[1]
    mxb = p[I_MX]
    myb = p[I_MY]
    m00 = cxx + (mxb * cp * cp + myb * sp * sp)
    m01 = cxy + (mxb - myb) * cp * sp
    m11 = cyy + (mxb * sp * sp + myb * cp * cp)
    m02 = bx - cxx * ry + cxy * rx
    m12 = by - cxy * ry + cyy * rx
    m22 = a - 2.0 * (bx * ry - by * rx) + cxx * ry * ry - 2.0 * cxy * rx * ry + cyy * rx * rx + p[I_JB]
    if not m00 > 0.0:
        return False
    l00 = 1.0 / math.sqrt(m00)
    l10 = m01 * l00
    l20 = m02 * l00
    s11 = m11 - l10 * l10
    if not s11 > 0.0:
        return False
    l11 = 1.0 / math.sqrt(s11)
    l21 = (m12 - l20 * l10) * l11
    s22 = m22 - l20 * l20 - l21 * l21
    if not s22 > 0.0:
        return False
    B[0, 0] = l00
    B[1, 0] = l10
    B[1, 1] = l11
    B[2, 0] = l20
    B[2, 1] = l21
    B[2, 2] = 1.0 / math.sqrt(s22)
    B[3, 0] = rx
    B[3, 1] = ry
    return True


@njit(cache=True)
def _body_and_out(p, H, B, U, r0, r1, r2, bw, bx, by, x3, x):
    """Finish a tree solve: the prescribed θ0' (x3) moved to the right, the body's 3 × 3 system solved
    (its right-hand side r0, r1, r2 plus the fin's linear terms βω, βx, βy; zero velocity for a clamped
    body), then the joints from the root to the tip into x (n,)."""
    nseg = int(p[I_NSEG])
    bw -= H[0, 0] * x3
    bx -= H[0, 1] * x3
    by -= H[0, 2] * x3
    if p[I_CLAMP_BODY] > 0.5:
        x0 = 0.0
        x1 = 0.0
        x2 = 0.0
        rx = 0.0
        ry = 0.0
    else:
        rx = B[3, 0]
        ry = B[3, 1]
        r0 += bx
        r1 += by
        r2 += bw - ry * bx + rx * by
        y0 = r0 * B[0, 0]
        y1 = (r1 - B[1, 0] * y0) * B[1, 1]
        y2 = (r2 - B[2, 0] * y0 - B[2, 1] * y1) * B[2, 2]
        x2 = y2 * B[2, 2]
        x1 = (y1 - B[2, 1] * x2) * B[1, 1]
        x0 = (y0 - B[1, 0] * x1 - B[2, 0] * x2) * B[0, 0]
    x[0] = x0
    x[1] = x1
    x[2] = x2
    x[3] = x3
    tw = x2 + x3
    tx = x0 - x2 * ry
    ty = x1 + x2 * rx
    for s in range(1, nseg):
        tx += H[s, 4] * tw
        ty += H[s, 5] * tw
        xj = (U[s] - H[s, 0] * tw - H[s, 1] * tx - H[s, 2] * ty) * H[s, 3]
        x[3 + s] = xj
        tw += xj


@njit(cache=True, fastmath=FASTMATH)
def tree_factor(q, p, dj, P, chi, H, B):
    """Factor A = M(q) + diag(dj), θ0's row and column prescribed, in O(N) without forming M, for
    tree_solve: the articulated inertias of the chain (Featherstone's articulated-body recursion, here
    with the joint-diagonal terms dj (n,) [kg·m²], γc_j + γ²k_j of the joints in a step). P (N+1, 2) [m]
    and chi (N, 3) must be those of q (kinematics); fills H (N, 6) [per joint: the distal articulated
    inertia's column of the joint, 1/D_j, the segment before it as Δ n̂] and B (4, 3) [the body's 3 × 3
    system, _body_factor]. Only the joints' dj[4:] count (the body's coordinates and θ0 have no spring or
    damper; linear_diagonal). Returns False if A is not positive definite (a D_j or the body's system).

    Each segment's kinetic energy is ½ tᵀ I t in its twist t = (ω, u) (rate, velocity of its root
    [rad/s, m/s]) with I of _with_segment (the added mass acts on the normal velocity only): the M of
    assemble_fast. The magnet's inertia rides on the first segment's rate."""
    nseg, n, d, d2, d3, madd, ms, mt, cdf = fin_constants(p)
    a = 0.0
    bx = 0.0
    by = 0.0
    cxx = 0.0
    cxy = 0.0
    cyy = 0.0
    for s in range(nseg - 1, -1, -1):
        a, bx, by, cxx, cxy, cyy = _with_segment(a, bx, by, cxx, cxy, cyy, -chi[s, 2], chi[s, 1], d, d2, d3,
                                                 madd, ms, mt)
        if s == 0:
            break
        dd = a + dj[3 + s]
        if not dd > 0.0:
            return False
        r = 1.0 / dd
        ex = -d * chi[s - 1, 2]
        ey = d * chi[s - 1, 1]
        _store_joint(H, s, a, bx, by, r, ex, ey)
        a, bx, by, cxx, cxy, cyy = _across_joint(a, bx, by, cxx, cxy, cyy, r, ex, ey)
    a += p[I_IMAG]
    H[0, 0] = a
    H[0, 1] = bx
    H[0, 2] = by
    if p[I_CLAMP_BODY] > 0.5:
        return True
    return _body_factor(q, p, P, a, bx, by, cxx, cxy, cyy, math.cos(q[2]), math.sin(q[2]), B)


@njit(cache=True, fastmath=FASTMATH)
def tree_solve(p, H, B, b, x3, x, U):
    """Fill x (n,) with the solution of A x = b for the A factored by tree_factor (H, B), with x_3 = x3
    prescribed (θ0'; b_3 is not used). x may be b. U (at least N) is scratch. In O(N): the joints'
    terms of b are carried from the tip to the body (the linear terms of the articulated bodies), the
    body's 3 × 3 system solved, the joints' values passed back out (_body_and_out)."""
    nseg = int(p[I_NSEG])
    bw = 0.0
    bx = 0.0
    by = 0.0
    for s in range(nseg - 1, 0, -1):
        u = b[3 + s] + bw
        U[s] = u
        bw, bx, by = _back_through_joint(H, s, u, bw, bx, by)
    _body_and_out(p, H, B, U, b[0], b[1], b[2], bw, bx, by, x3, x)


@njit(cache=True, fastmath=FASTMATH)
def step_system(q, v, p, xm, gam, K, qh, dj, x3, F, mvh, out, P, VP, AB, chi, chid, W, H, B, U, again):
    """Fill out (n,) with the solution x of (M + diag(dj)) x = M xm + γ (F − K qh), x_3 = x3 prescribed (a
    linearly implicit step's system), at the state (q, v): F = F(q, v) (left in F, as assemble_fast
    computes it), M = M(q) (its product M xm left in mvh, as mass_times computes it), factored into H and B
    (as tree_factor). All in one pass down the chain and one back up (the tip-to-root recursions of the
    forces, of M xm, of the factor and of the solve side by side, which the processor overlaps): the same
    numbers as assemble_fast, mass_times, tree_factor and tree_solve one after the other (their
    per-segment bodies are written out here again on purpose: as numba helpers shared with those kernels,
    inlined or called, a run took 1.23 or 1.45-1.5 times as long, measured interleaved;
    tests/simulation/test_tree.py holds the copies bitwise equal). With `again`
    (a corrector pass) only F is new: M xm is the mvh given and the factor the one in H and B (as
    assemble_fast's F and tree_solve); dj is then not read, nor xm used. Units as those; P, VP, AB, chi,
    chid, W, U scratch as theirs. Returns False if the matrix is not positive definite."""
    nseg, n, d, d2, d3, madd, ms, mt, cdf = fin_constants(p)
    c = p[I_ROOT]
    psi = q[2]
    r = v[2]
    cp = math.cos(psi)
    sp = math.sin(psi)
    # ---- root to tip: kinematics (as `kinematics`) and the velocity field of xm (as mass_times) ----
    P[0, 0] = q[0] - c * cp
    P[0, 1] = q[1] - c * sp
    VP[0, 0] = v[0] + c * r * sp
    VP[0, 1] = v[1] - c * r * cp
    AB[0, 0] = c * r * r * cp
    AB[0, 1] = c * r * r * sp
    ang = psi + math.pi + q[3]
    angd = r + v[3]
    mx = math.cos(ang)
    my = math.sin(ang)
    ux = xm[0] - xm[2] * (P[0, 1] - q[1])
    uy = xm[1] + xm[2] * (P[0, 0] - q[0])
    om = xm[2] + xm[3]
    fx = 0.0
    fy = 0.0
    for s in range(nseg):
        if s > 0:
            qj = q[3 + s]
            ang += qj
            angd += v[3 + s]
            if abs(qj) <= SMALL_JOINT_RAD:
                cq, sq = small_cos_sin(qj)
                mx, my = mx * cq - my * sq, my * cq + mx * sq
            else:
                mx = math.cos(ang)
                my = math.sin(ang)
            om += xm[3 + s]
        chi[s, 0] = ang
        chi[s, 1] = mx
        chi[s, 2] = my
        chid[s] = angd
        P[s + 1, 0] = P[s, 0] + d * mx
        P[s + 1, 1] = P[s, 1] + d * my
        VP[s + 1, 0] = VP[s, 0] - d * angd * my
        VP[s + 1, 1] = VP[s, 1] + d * angd * mx
        AB[s + 1, 0] = AB[s, 0] - d * angd * angd * mx
        AB[s + 1, 1] = AB[s, 1] - d * angd * angd * my
        if again:
            continue
        nx = -my
        ny = mx
        a = ux * nx + uy * ny
        gn = madd * d * a + mt * d2 * om
        gx = ms * d * ux + gn * nx
        gy = ms * d * uy + gn * ny
        W[s, 0] = gx
        W[s, 1] = gy
        W[s, 2] = P[s, 0] * gy - P[s, 1] * gx + mt * (d2 * a + d3 * om)
        fx += gx
        fy += gy
        ux += d * om * nx
        uy += d * om * ny
    if not again:
        mvh[0] = fx
        mvh[1] = fy
    # ---- tip to root: the forces (as assemble_fast), M xm (as mass_times), the factor (as tree_factor)
    # and the solve's linear terms (as tree_solve) ----
    ftx, fty = tip_force(p, chi, VP, nseg, madd)
    tipx = P[nseg, 0]
    tipy = P[nseg, 1]
    ftx0 = 0.0
    fty0 = 0.0
    s13 = 0.0
    s14 = 0.0
    s15 = 0.0
    sgx = 0.0
    sgy = 0.0
    smo = 0.0
    ia = 0.0
    ibx = 0.0
    iby = 0.0
    icxx = 0.0
    icxy = 0.0
    icyy = 0.0
    bw = 0.0
    bx = 0.0
    by = 0.0
    for s in range(nseg - 1, -1, -1):
        mx = chi[s, 1]
        my = chi[s, 2]
        nx = -my
        ny = mx
        w = chid[s]
        fn, mn, fm, an = segment_forces(s, mx, my, w, VP, AB, madd, cdf, d, d2)
        px = P[s, 0]
        py = P[s, 1]
        gxs = fn * mx - fm * nx - ms * d * AB[s, 1] - ms * d2 * w * w * nx
        gys = fn * my - fm * ny + ms * d * AB[s, 0] - ms * d2 * w * w * ny
        cs = mn - ms * d2 * an
        tx = fn * nx + fm * mx - ms * d * AB[s, 0] + ms * d2 * w * w * mx
        ty = fn * ny + fm * my - ms * d * AB[s, 1] + ms * d2 * w * w * my
        ftx0 += tx
        fty0 += ty
        s13 = s13 + gxs
        s14 = s14 + gys
        s15 = s15 + gxs * px + gys * py + cs
        k = 3 + s
        F[k] = s15 - (s13 * px + s14 * py) + (-(tipy - py) * ftx + (tipx - px) * fty)
        if not again:
            sgx += W[s, 0]
            sgy += W[s, 1]
            smo += W[s, 2]
            mvh[k] = smo - (px * sgy - py * sgx)
            ia, ibx, iby, icxx, icxy, icyy = _with_segment(ia, ibx, iby, icxx, icxy, icyy, nx, ny, d, d2, d3, madd,
                                                           ms, mt)
        if s == 0:
            break
        if not again:
            dd = ia + dj[k]
            if not dd > 0.0:
                return False
            rr = 1.0 / dd
            ex = -d * chi[s - 1, 2]
            ey = d * chi[s - 1, 1]
            _store_joint(H, s, ia, ibx, iby, rr, ex, ey)
            ia, ibx, iby, icxx, icxy, icyy = _across_joint(ia, ibx, iby, icxx, icxy, icyy, rr, ex, ey)
        u = mvh[k] + gam * (F[k] - K[k] * qh[k]) + bw
        U[s] = u
        bw, bx, by = _back_through_joint(H, s, u, bw, bx, by)
    # the body: forces, masses, and (factored anew) its 3 × 3 system
    F[0] = ftx0 + ftx
    F[1] = fty0 + fty
    F[2] = s15 - (s13 * q[0] + s14 * q[1]) + (-(tipy - q[1]) * ftx + (tipx - q[0]) * fty)
    body_terms(q, v, p, B, F, n < 0)
    if not again:
        ia += p[I_IMAG]
        H[0, 0] = ia
        H[0, 1] = ibx
        H[0, 2] = iby
        mvh[2] = smo - (q[0] * sgy - q[1] * sgx)
        mxb = p[I_MX]
        myb = p[I_MY]
        mvh[0] += (mxb * cp * cp + myb * sp * sp) * xm[0] + (mxb - myb) * cp * sp * xm[1]
        mvh[1] += (mxb - myb) * cp * sp * xm[0] + (mxb * sp * sp + myb * cp * cp) * xm[1]
        mvh[2] += (p[I_JB] + p[I_IMAG]) * xm[2] + p[I_IMAG] * xm[3]
        mvh[3] += p[I_IMAG] * (xm[2] + xm[3])
    if not again and not p[I_CLAMP_BODY] > 0.5:
        if not _body_factor(q, p, P, ia, ibx, iby, icxx, icxy, icyy, cp, sp, B):
            return False
    _body_and_out(p, H, B, U, mvh[0] + gam * (F[0] - K[0] * qh[0]), mvh[1] + gam * (F[1] - K[1] * qh[1]),
                  mvh[2] + gam * (F[2] - K[2] * qh[2]), bw, bx, by, x3, out)
    return True


@njit(cache=True)
def linear_diagonal(p, K, C):
    """Fill the diagonal stiffness K [N·m/rad] and damping C [N·m·s/rad] of the joint springs and
    dampers on q_2 … q_N (zero on X, Y, ψ and on the prescribed actuator angle θ0)."""
    nseg = int(p[I_NSEG])
    n = nseg + 3
    for i in range(n):
        K[i] = 0.0
        C[i] = 0.0
    for i in range(4, n):
        K[i] = p[I_KJ]
        C[i] = p[I_CJ]


@njit(cache=True)
def prescribe_actuator(M, rhs, value, n):
    """Turn row/column 3 of the linear system M x = rhs into x_3 = value (θ0 is prescribed by the
    actuator model): move column 3 to the right-hand side, then set a unit row."""
    for i in range(n):
        if i != 3:
            rhs[i] -= M[i, 3] * value
            M[i, 3] = 0.0
            M[3, i] = 0.0
    M[3, 3] = 1.0
    rhs[3] = value


@njit(cache=True)
def apply_clamps(p, M, F):
    """Hold the body fixed (static tests): zero the X, Y, ψ rows/columns, unit diagonal, zero force."""
    n = int(p[I_NSEG]) + 3
    if p[I_CLAMP_BODY] > 0.5:
        for k in range(3):
            for j in range(n):
                M[k, j] = 0.0
                M[j, k] = 0.0
            M[k, k] = 1.0
            F[k] = 0.0


@njit(cache=True)
def accelerations(q, v, p, theta_acc, work_M, work_F, P, VP, AB, chi, chid, gx, gy, e, K, C, out):
    """Fill out (n,) with q̈ [SI] at state (q, v) when the actuator angle's acceleration is theta_acc
    [rad/s²] (prescribed by the actuator model); NaN where the state gives a non-finite system."""
    assemble(q, v, p, work_M, work_F, P, VP, AB, chi, chid, gx, gy, e)
    linear_diagonal(p, K, C)
    n = int(p[I_NSEG]) + 3
    for i in range(n):
        work_F[i] -= K[i] * q[i] + C[i] * v[i]
    apply_clamps(p, work_M, work_F)
    prescribe_actuator(work_M, work_F, theta_acc, n)
    if not (np.all(np.isfinite(work_M)) and np.all(np.isfinite(work_F))):
        # a far-off trial state of an implicit solver's Newton iteration: report it as non-finite (Radau
        # then shortens its step) instead of letting the solve raise
        for i in range(n):
            out[i] = np.nan
        return
    sol = np.linalg.solve(work_M, work_F)
    for i in range(n):
        out[i] = sol[i]


def kinetic_energy_j(q, v, p_row) -> float:
    """Return ½ q̇ᵀ M(q) q̇ [J]: kinetic energy of body, fin and the fluid's added mass."""
    nseg = int(p_row[I_NSEG])
    n = nseg + 3
    M = np.zeros((n, n))
    F = np.zeros(n)
    s = chain_scratch(nseg)
    assemble(np.asarray(q, float), np.asarray(v, float), p_row, M, F, *s)
    return 0.5 * float(v @ M @ v)


@njit(cache=True)
def chain_scratch(nseg):
    """Return zeroed work arrays (P, VP, AB, chi, chid, gx, gy, e) of assemble() for an nseg-segment fin."""
    n = nseg + 3
    return (np.zeros((nseg + 1, 2)), np.zeros((nseg + 1, 2)), np.zeros((nseg + 1, 2)), np.zeros((nseg, 3)),
            np.zeros(nseg), np.zeros(n), np.zeros(n), np.zeros(n))


def joint_positions(q, p_row) -> np.ndarray:
    """Return the fin joint points P_0 … P_N (N+1, 2) [m] in the world frame, root to tip."""
    nseg = int(p_row[I_NSEG])
    P, VP, AB, chi, chid, *_ = chain_scratch(nseg)
    q = np.asarray(q, float)
    kinematics(q, np.zeros_like(q), p_row, P, VP, AB, chi, chid)
    return P


def static_tip_deflection_m(tip_load_n: float, length_m: float, spring_nm_per_rad: float, n_segments: int,
                            joint_spring_factor: float) -> float:
    """Return the small-load tip deflection [m] of the clamped segment chain under a tip load [N].

    Joints j = 1 … N-1 sit at jΔ from the root and carry the moment P(L - jΔ); with k_j = factor * K_s
    the tip moves P Δ² Σ_{i=1}^{N-1} i² / k_j. The continuous cantilever gives P L³ / (3 EI), EI = K_s L.
    """
    d = length_m / n_segments
    kj = joint_spring_factor * spring_nm_per_rad
    return tip_load_n * d * d * sum(i * i for i in range(1, n_segments)) / kj


"""numba kernels of the trajectory and timing code, each with a plain numpy / Python twin.

Kernels (compiled through :mod:`robokit._jit`; none validates, allocates Python objects or prints):

``pp_sample(breaks, coeffs, t, q, qd, qdd)``
    Evaluate a piecewise polynomial and its first two time derivatives at the times ``t`` (any
    order; runs of times in one segment keep its coefficients in registers), filling ``q``,
    ``qd``, ``qdd`` (T, n). Twin: :func:`pp_sample_numpy`.
``pp_derivative(breaks, coeffs, t, order, out)``
    Any derivative (order >= 0). Twin: :func:`pp_derivative_numpy`.
``hermite_quintic(q0, q1, v0, v1, a0, a1, T, out)``
    Quintic segment coefficients. Twin: ``trajectory._hermite_quintic``.
``poly_derivatives(...)``, ``stage_rows(...)``
    q', q'' at the ends of every TOPP-RA grid interval, and the robust constraint rows of one
    stage. Twins: ``timing._poly_derivatives``, ``timing._chord_constraints``.
``lp2_max_x(a, b, c, m, x_lo, x_hi, sign, tol)``
    A two-variable LP (Seidel). Checked against scipy's ``linprog`` in the tests.
``topp_backward(a0, a1, b0, b1, kappa, delta, v_lim, a_lim, x_max, K_lo, K_hi)``
    The backward pass of TOPP-RA: controllable sets ``[K_lo[i], K_hi[i]]`` of ``x = sd^2``.
``topp_forward(..., K_lo, K_hi, x, u)``
    The greedy forward pass: at every stage the largest path acceleration ``u`` that keeps the
    next state controllable. (Both passes: twin = the same code as Python, NUMBA_DISABLE_JIT=1.)
``overshoot_bounds(...)``, ``compose_cubic(...)``
    Bounds of the velocity and acceleration ratios over every grid interval, and q(s(t)) as
    degree-6 polynomials. Twins: ``timing._overshoot_bounds``, ``timing._compose``.
``double_s_plan(...)``, ``double_s_build(...)``, ``piecewise_jerk_coeffs(...)``
    Synchronised double-S phase times, the whole double-S in one call (checks, plan, merged
    breaks, coefficients), cubic coefficients of jerk profiles. Twin: the same code as Python
    (``py_func``) and ruckig in the tests.
``ds_v0_min_time(...)``, ``ds_v0_for_duration(...)``, ``double_s_v0_plan(...)``, ``piecewise_jerk_coeffs_v0(...)``
    The double-S from a non-zero start velocity: one joint's minimum time, a profile of a
    given duration, the synchronised plan, and the cubic coefficients. Twin: the same code as
    Python (``py_func``) and ruckig in the tests.
``blend_durations(h, T_vel, a_lim, sweeps, T)``
    Line durations of the via-point LSPB. Twin: ``timing._blend_durations_numpy``.

Piecewise polynomials
    ``breaks`` (K + 1,) s, increasing; ``coeffs`` (K, D + 1, n), lowest power first, in the local
    time ``tau = t - breaks[k]`` of segment ``k``: ``q_j(t) = sum_d coeffs[k, d, j] tau^d``.
"""

from __future__ import annotations

import numpy as np

from robokit._jit import jit

__all__ = [
    "pp_sample",
    "pp_sample_numpy",
    "pp_derivative",
    "pp_derivative_numpy",
    "hermite_quintic",
    "poly_derivatives",
    "stage_rows",
    "lp2_max_x",
    "topp_backward",
    "topp_forward",
    "overshoot_bounds",
    "compose_cubic",
    "ds_min_time",
    "double_s_plan",
    "double_s_build",
    "piecewise_jerk_coeffs",
    "blend_durations",
    "ds_v0_min_time",
    "ds_v0_for_duration",
    "double_s_v0_plan",
    "piecewise_jerk_coeffs_v0",
]


# ------------------------------------------------------------------------------------------------
# piecewise polynomial evaluation


@jit
def _segment(breaks, t):
    """Index k with breaks[k] <= t < breaks[k + 1] (clamped to the first and last segment)."""
    lo = 0
    hi = breaks.shape[0] - 2
    if t >= breaks[hi]:
        return hi
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if breaks[mid] <= t:
            lo = mid
        else:
            hi = mid - 1
    return lo


@jit
def _run_end(breaks, t, i0, k):
    """First index after i0 whose time is not in segment k (t[i0] is)."""
    last = breaks.shape[0] - 2
    lo = breaks[k]
    hi = breaks[k + 1] if k < last else np.inf
    i1 = i0 + 1
    while i1 < t.shape[0] and t[i1] >= lo and t[i1] < hi:
        i1 += 1
    return i1


@jit
def pp_sample(breaks, coeffs, t, q, qd, qdd):
    """Fill q, qd, qdd (T, n); runs of times in one segment share its coefficients (held in registers)."""
    n_deg = coeffs.shape[1]
    n = coeffs.shape[2]
    i0 = 0
    while i0 < t.shape[0]:
        k = _segment(breaks, t[i0])
        i1 = _run_end(breaks, t, i0, k)
        b = breaks[k]
        for j in range(n):
            if n_deg <= 7:
                c0 = coeffs[k, 0, j]
                c1 = coeffs[k, 1, j] if n_deg > 1 else 0.0
                c2 = coeffs[k, 2, j] if n_deg > 2 else 0.0
                c3 = coeffs[k, 3, j] if n_deg > 3 else 0.0
                c4 = coeffs[k, 4, j] if n_deg > 4 else 0.0
                c5 = coeffs[k, 5, j] if n_deg > 5 else 0.0
                c6 = coeffs[k, 6, j] if n_deg > 6 else 0.0
                if n_deg <= 4:  # cubic and below
                    for i in range(i0, i1):
                        x = t[i] - b
                        q[i, j] = c0 + x * (c1 + x * (c2 + x * c3))
                        qd[i, j] = c1 + x * (2.0 * c2 + x * (3.0 * c3))
                        qdd[i, j] = 2.0 * c2 + x * (6.0 * c3)
                elif n_deg <= 6:  # quintic
                    for i in range(i0, i1):
                        x = t[i] - b
                        q[i, j] = c0 + x * (c1 + x * (c2 + x * (c3 + x * (c4 + x * c5))))
                        qd[i, j] = c1 + x * (2.0 * c2 + x * (3.0 * c3 + x * (4.0 * c4 + x * (5.0 * c5))))
                        qdd[i, j] = 2.0 * c2 + x * (6.0 * c3 + x * (12.0 * c4 + x * (20.0 * c5)))
                else:  # degree 6 (time-optimal spline paths)
                    for i in range(i0, i1):
                        x = t[i] - b
                        q[i, j] = c0 + x * (c1 + x * (c2 + x * (c3 + x * (c4 + x * (c5 + x * c6)))))
                        qd[i, j] = c1 + x * (2.0 * c2 + x * (3.0 * c3 + x * (4.0 * c4 + x * (5.0 * c5 + x * (6.0 * c6)))))
                        qdd[i, j] = 2.0 * c2 + x * (6.0 * c3 + x * (12.0 * c4 + x * (20.0 * c5 + x * (30.0 * c6))))
            else:  # any degree: simultaneous Horner
                for i in range(i0, i1):
                    x = t[i] - b
                    p = coeffs[k, n_deg - 1, j]
                    dp = 0.0
                    ddp = 0.0
                    for d in range(n_deg - 2, -1, -1):
                        ddp = ddp * x + dp
                        dp = dp * x + p
                        p = p * x + coeffs[k, d, j]
                    q[i, j] = p
                    qd[i, j] = dp
                    qdd[i, j] = 2.0 * ddp
        i0 = i1


@jit
def hermite_quintic(q0, q1, v0, v1, a0, a1, T, out):
    """Coefficients (6, n), lowest power first, of the quintic with q, qd, qdd given at 0 and T."""
    for j in range(q0.shape[0]):
        h = q1[j] - q0[j]
        out[0, j] = q0[j]
        out[1, j] = v0[j]
        out[2, j] = 0.5 * a0[j]
        # divide by T one power at a time: T**5 of a tiny move's duration would be subnormal
        out[3, j] = 0.5 * (20.0 * h - (8.0 * v1[j] + 12.0 * v0[j]) * T - (3.0 * a0[j] - a1[j]) * T * T) / T / T / T
        out[4, j] = 0.5 * (-30.0 * h + (14.0 * v1[j] + 16.0 * v0[j]) * T + (3.0 * a0[j] - 2.0 * a1[j]) * T * T) / T / T / T / T
        out[5, j] = 0.5 * (12.0 * h - 6.0 * (v1[j] + v0[j]) * T + (a1[j] - a0[j]) * T * T) / T / T / T / T / T


def pp_sample_numpy(breaks, coeffs, t):
    """numpy twin of :func:`pp_sample`; returns (q, qd, qdd), each (T, n)."""
    k = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, breaks.shape[0] - 2)
    tau = (t - breaks[k])[:, None]
    c = coeffs[k]  # (T, D + 1, n)
    D = coeffs.shape[1] - 1
    q = np.zeros((t.shape[0], coeffs.shape[2]))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    for d in range(D + 1):
        q += c[:, d] * tau**d
        if d >= 1:
            qd += d * c[:, d] * tau ** (d - 1)
        if d >= 2:
            qdd += d * (d - 1) * c[:, d] * tau ** (d - 2)
    return q, qd, qdd


@jit
def pp_derivative(breaks, coeffs, t, order, out):
    n_deg = coeffs.shape[1]
    n = coeffs.shape[2]
    for i in range(t.shape[0]):
        k = _segment(breaks, t[i])
        tau = t[i] - breaks[k]
        for j in range(n):
            acc = 0.0
            for d in range(n_deg - 1, order - 1, -1):
                f = 1.0
                for m in range(order):
                    f *= d - m
                acc = acc * tau + f * coeffs[k, d, j]
            out[i, j] = acc


def pp_derivative_numpy(breaks, coeffs, t, order):
    """numpy twin of :func:`pp_derivative`; returns (T, n)."""
    k = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, breaks.shape[0] - 2)
    tau = (t - breaks[k])[:, None]
    c = coeffs[k]
    out = np.zeros((t.shape[0], coeffs.shape[2]))
    for d in range(order, coeffs.shape[1]):
        f = 1.0
        for m in range(order):
            f *= d - m
        out += f * c[:, d] * tau ** (d - order)
    return out


# ------------------------------------------------------------------------------------------------
# TOPP-RA: two-variable linear programs over (u, x) = (path acceleration, squared path speed)

_BIG = 1e12


@jit
def lp2_max_x(a, b, c, m, x_lo, x_hi, sign, tol):
    """Maximise ``sign * x`` subject to ``a[k] u + b[k] x <= c[k]`` (k < m), ``x_lo <= x <= x_hi``.

    Seidel's incremental algorithm in the plane with the constraints taken in their given order
    (each violated constraint restarts a one-dimensional LP on its boundary line; put the rows
    likely to bind first and there are no restarts). Ties in x are broken by the largest u.
    Returns ``(x, u, feasible, k_line, k_bound)``: the optimum and the two rows that define it
    (-1 for the bounding box).
    """
    ux = _BIG
    xx = x_hi if sign > 0 else x_lo
    k_line = -1
    k_bound = -1
    for k in range(m):
        if a[k] * ux + b[k] * xx <= c[k] + tol * (abs(c[k]) + 1.0):
            continue
        # new optimum on the line a_k u + b_k x = c_k: p(t) = p0 + t d
        ak = a[k]
        bk = b[k]
        nrm2 = ak * ak + bk * bk
        if nrm2 < 1e-300:
            return 0.0, 0.0, False, k, -1  # 0 <= c_k violated
        nrm = np.sqrt(nrm2)
        p0u = ak * c[k] / nrm2
        p0x = bk * c[k] / nrm2
        du = -bk / nrm
        dx = ak / nrm
        t_lo = -np.inf
        t_hi = np.inf
        r_lo = -1
        r_hi = -1
        if abs(dx) > 1e-300:
            t1 = (x_lo - p0x) / dx
            t2 = (x_hi - p0x) / dx
            if t1 > t2:
                t1, t2 = t2, t1
            t_lo = t1
            t_hi = t2
        elif p0x < x_lo - tol or p0x > x_hi + tol:
            return 0.0, 0.0, False, k, -1
        if abs(du) > 1e-300:
            t1 = (-_BIG - p0u) / du
            t2 = (_BIG - p0u) / du
            if t1 > t2:
                t1, t2 = t2, t1
            t_lo = max(t_lo, t1)
            t_hi = min(t_hi, t2)
        for r in range(k):
            den = a[r] * du + b[r] * dx
            num = c[r] - a[r] * p0u - b[r] * p0x
            if abs(den) < 1e-14 * (abs(a[r]) + abs(b[r]) + 1e-300):
                if num < -tol * (abs(c[r]) + 1.0):
                    return 0.0, 0.0, False, k, r
                continue
            tb = num / den
            if den > 0.0:
                if tb < t_hi:
                    t_hi = tb
                    r_hi = r
            elif tb > t_lo:
                t_lo = tb
                r_lo = r
        if t_lo > t_hi + tol * (abs(t_hi) + 1.0):
            return 0.0, 0.0, False, k, r_lo
        if t_lo > t_hi:
            t_lo = t_hi
        gx = sign * dx
        if gx > 1e-12 or (abs(gx) <= 1e-12 and du > 0.0):
            t_best = t_hi
            k_bound = r_hi
        else:
            t_best = t_lo
            k_bound = r_lo
        k_line = k
        ux = p0u + t_best * du
        xx = p0x + t_best * dx
    return xx, ux, True, k_line, k_bound


@jit
def _u_interval(a, b, c, m, x, tol):
    """Interval [lo, hi] of u with a[k] u + b[k] x <= c[k] for all k < m."""
    lo = -np.inf
    hi = np.inf
    for k in range(m):
        r = c[k] - b[k] * x
        if abs(a[k]) < 1e-300:
            if r < -tol * (abs(c[k]) + 1.0):
                return 1.0, -1.0
            continue
        v = r / a[k]
        if a[k] > 0.0:
            hi = min(hi, v)
        else:
            lo = max(lo, v)
    return lo, hi


@jit
def topp_backward(a0, a1, b0, b1, kappa, delta, v_lim, a_lim, x_max, K_lo, K_hi):
    """Controllable sets ``[K_lo[i], K_hi[i]]`` of x, stage rows from :func:`stage_rows`.

    Each stage adds the next-state bounds ``K_lo[i + 1] <= x_i + 2 delta_i u_i <= K_hi[i + 1]``
    (they go first) and solves ``max x`` (and ``min x`` unless 0 is controllable) by
    :func:`lp2_max_x`; the rows that defined the previous stage's optimum go next (warm start).
    Returns False, with the empty stage in ``K_lo[0]``, if a stage has no feasible point.
    """
    N = a0.shape[0]
    m = 10 * a0.shape[1] + 2
    a = np.zeros(m)
    b = np.zeros(m)
    c = np.zeros(m)
    ai = np.empty(m)
    bi = np.empty(m)
    ci = np.empty(m)
    order = np.empty(m, dtype=np.int64)
    order[0] = m - 2
    order[1] = m - 1
    for k in range(m - 2):
        order[k + 2] = k
    for i in range(N - 1, -1, -1):
        cap = stage_rows(a0, a1, b0, b1, kappa, delta, v_lim, a_lim, x_max, i, a, b, c)
        d2 = 2.0 * delta[i]
        a[m - 2] = d2
        b[m - 2] = 1.0
        c[m - 2] = K_hi[i + 1]
        a[m - 1] = -d2
        b[m - 1] = -1.0
        c[m - 1] = -K_lo[i + 1]
        for k in range(m):
            ai[k] = a[order[k]]
            bi[k] = b[order[k]]
            ci[k] = c[order[k]]
        xmax, _, ok1, kl, kb = lp2_max_x(ai, bi, ci, m, 0.0, cap, 1.0, 1e-12)
        if K_lo[i + 1] > 0.0:
            xmin, _, ok2, _, _ = lp2_max_x(ai, bi, ci, m, 0.0, cap, -1.0, 1e-12)
        else:  # (u, x) = (0, 0) is feasible whenever 0 is controllable at the next stage
            xmin = 0.0
            ok2 = True
        if not (ok1 and ok2) or xmin > xmax:
            K_lo[0] = float(i)
            return False
        K_lo[i] = max(xmin, 0.0)
        K_hi[i] = max(xmax, 0.0)
        # warm start: move the defining rows to the front
        if kb > 0:
            tmp = order[kb]
            for r in range(kb, 0, -1):
                order[r] = order[r - 1]
            order[0] = tmp
            if kl >= 0 and kl < kb:
                kl += 1
        if kl > 0:
            tmp = order[kl]
            for r in range(kl, 0, -1):
                order[r] = order[r - 1]
            order[0] = tmp
    return True


@jit
def topp_forward(a0, a1, b0, b1, kappa, delta, v_lim, a_lim, x_max, K_lo, K_hi, x, u):
    """Greedy forward pass from ``x[0]``: the largest u at every stage; fills ``x`` (N+1,), ``u`` (N,)."""
    N = a0.shape[0]
    m = 10 * a0.shape[1] + 2
    a = np.zeros(m)
    b = np.zeros(m)
    c = np.zeros(m)
    for i in range(N):
        stage_rows(a0, a1, b0, b1, kappa, delta, v_lim, a_lim, x_max, i, a, b, c)
        lo, hi = _u_interval(a, b, c, m - 2, x[i], 1e-12)
        d2 = 2.0 * delta[i]
        hi = min(hi, (K_hi[i + 1] - x[i]) / d2)
        lo = max(lo, (K_lo[i + 1] - x[i]) / d2)
        if hi < lo:
            # rounding at the edge of the controllable set: take the closest feasible value
            hi = lo
        u[i] = hi
        xn = x[i] + d2 * hi
        if xn < 0.0:
            xn = 0.0
        if xn > K_hi[i + 1]:
            xn = K_hi[i + 1]
        x[i + 1] = xn


@jit
def stage_rows(a0, a1, b0, b1, kappa, delta, v_lim, a_lim, x_max, i, a, b, c):
    """Rows of stage i of ``timing._chord_constraints`` into a, b, c (10 n + 2,); returns the cap of x_i.

    The last two rows (next-state bounds) are left at zero for the caller.
    """
    n = a0.shape[1]
    d = delta[i]
    cap = x_max
    for j in range(n):
        g = 0.25 * abs(kappa[i, j] + 2.0 * d * (b1[i, j] - b0[i, j]))
        e1 = a1[i, j] + 2.0 * d * b1[i, j]
        al = a_lim[j]
        base = 10 * j
        a00 = a0[i, j]
        b00 = b0[i, j]
        b11 = b1[i, j]
        a[base] = a00 + g
        a[base + 1] = a00 - g
        a[base + 2] = -a00 + g
        a[base + 3] = -a00 - g
        a[base + 4] = e1 + g
        a[base + 5] = e1 - g
        a[base + 6] = -e1 + g
        a[base + 7] = -e1 - g
        b[base] = b00
        b[base + 1] = b00
        b[base + 2] = -b00
        b[base + 3] = -b00
        b[base + 4] = b11
        b[base + 5] = b11
        b[base + 6] = -b11
        b[base + 7] = -b11
        for r in range(8):
            c[base + r] = al
        # velocity rows
        k4 = 0.25 * abs(kappa[i, j])
        t0 = abs(a0[i, j]) + k4
        t1 = abs(a1[i, j]) + k4
        top = max(t0, t1)
        if top > 0.0:
            v2 = v_lim[j] * v_lim[j]
            box = v2 / (top * top)
            L0 = box
            L1 = box
            tm = 0.5 * (t0 + t1)
            if a0[i, j] * a1[i, j] >= 0.0 and tm > 0.0:
                rm = v2 / (tm * tm)
                slope = -2.0 * v2 * (t1 - t0) / (tm * tm * tm)
                l0 = rm - 0.5 * slope
                l1 = rm + 0.5 * slope
                if min(l0, l1) > box:
                    L0 = l0
                    L1 = l1
            a[base + 8] = 0.0
            b[base + 8] = 1.0
            c[base + 8] = min(L0, x_max)
            a[base + 9] = 2.0 * d
            b[base + 9] = 1.0
            c[base + 9] = min(L1, x_max)
            if L0 < cap:
                cap = L0
        else:
            for r in range(8, 10):
                a[base + r] = 0.0
                b[base + r] = 0.0
                c[base + r] = 1.0
    return cap


@jit
def compose_cubic(pc, knots, piece, grid, sd, dt, out):
    """q(s(t)) on every grid interval as a degree-6 polynomial in tau (N, 7, n), lowest power first.

    ``pc`` (P, 4, n) cubic pieces lowest power first in ``s - knots[p]``; on interval i,
    ``s - knots[p] = sigma(tau) = s_i - knots[p] + sd_i tau + u_i tau^2 / 2`` with
    ``u_i = (sd_{i+1} - sd_i) / dt_i``, and ``q = c0 + c1 sigma + c2 sigma^2 + c3 sigma^3``.
    """
    N = out.shape[0]
    n = out.shape[2]
    sg1 = np.zeros(7)
    sg2 = np.zeros(7)
    sg3 = np.zeros(7)
    for i in range(N):
        p = piece[i]
        sg1[0] = grid[i] - knots[p]
        sg1[1] = sd[i]
        sg1[2] = 0.5 * (sd[i + 1] - sd[i]) / dt[i]
        for e in range(7):
            sg2[e] = 0.0
            sg3[e] = 0.0
        for e in range(3):
            for f in range(3):
                sg2[e + f] += sg1[e] * sg1[f]
        for e in range(5):
            for f in range(3):
                sg3[e + f] += sg2[e] * sg1[f]
        for j in range(n):
            c1 = pc[p, 1, j]
            c2 = pc[p, 2, j]
            c3 = pc[p, 3, j]
            for e in range(7):
                out[i, e, j] = c1 * sg1[e] + c2 * sg2[e] + c3 * sg3[e]
            out[i, 0, j] += pc[p, 0, j]


@jit
def poly_derivatives(knots, pc, grid, piece, a0, a1, b0, b1, kappa):
    """Kernel of ``timing._poly_derivatives``: q', q'' at both interval ends and kappa, (N, n) each."""
    N = a0.shape[0]
    n = a0.shape[1]
    for i in range(N):
        p = piece[i]
        u0 = grid[i] - knots[p]
        u1 = grid[i + 1] - knots[p]
        d = grid[i + 1] - grid[i]
        for j in range(n):
            c1 = pc[p, 1, j]
            c2 = pc[p, 2, j]
            c3 = pc[p, 3, j]
            a0[i, j] = c1 + (2.0 * c2 + 3.0 * c3 * u0) * u0
            a1[i, j] = c1 + (2.0 * c2 + 3.0 * c3 * u1) * u1
            b0[i, j] = 2.0 * c2 + 6.0 * c3 * u0
            b1[i, j] = 2.0 * c2 + 6.0 * c3 * u1
            kappa[i, j] = 3.0 * c3 * d * d


@jit
def overshoot_bounds(a0, a1, b0, b1, kappa, delta, x, u, v_lim, a_lim):
    """Kernel of ``timing._overshoot_bounds``: (max |qd| / vmax, max |qdd| / amax) bounds."""
    N = a0.shape[0]
    n = a0.shape[1]
    rv = 0.0
    ra = 0.0
    for i in range(N):
        d = delta[i]
        x0 = x[i]
        x1 = x[i + 1]
        ui = u[i]
        for j in range(n):
            f0 = a0[i, j] * ui + b0[i, j] * x0
            f1 = a1[i, j] * ui + b1[i, j] * x1
            g = 0.25 * abs((kappa[i, j] + 2.0 * d * (b1[i, j] - b0[i, j])) * ui)
            r = (max(abs(f0), abs(f1)) + g) / a_lim[j]
            if r > ra:
                ra = r
            k4 = 0.25 * abs(kappa[i, j])
            if a0[i, j] * a1[i, j] < 0.0:
                top = max(abs(a0[i, j]), abs(a1[i, j])) + k4
                h = top * top * max(x0, x1)
            else:
                p0 = abs(a0[i, j]) + k4
                p1 = abs(a1[i, j]) + k4
                h = max(p0 * p0 * x0, p1 * p1 * x1)
                dp = p1 - p0
                dx = x1 - x0
                den = 3.0 * dp * dx
                if den != 0.0:
                    lam = -(2.0 * dp * x0 + p0 * dx) / den
                    if lam > 0.0 and lam < 1.0:
                        pl = p0 + dp * lam
                        h = max(h, pl * pl * (x0 + dx * lam))
            r = np.sqrt(h) / v_lim[j]
            if r > rv:
                rv = r
    return rv, ra


# ------------------------------------------------------------------------------------------------
# double-S (seven-phase, jerk-limited) profiles, rest to rest (Biagiotti and Melchiorri 3.4)


@jit
def _ds_accel_time(v, a, j):
    """(Tj, Ta) of the acceleration phase that reaches peak velocity ``v`` from rest under a, j."""
    if v * j >= a * a:
        tj = a / j
        return tj, tj + v / a
    tj = np.sqrt(v / j)
    return tj, 2.0 * tj


@jit
def ds_min_time(h, v, a, j):
    """Minimum-time rest-to-rest double-S of displacement ``h >= 0``: returns (T, v_peak)."""
    if h <= 0.0:
        return 0.0, 0.0
    tj, ta = _ds_accel_time(v, a, j)
    tv = h / v - ta
    if tv >= 0.0:
        return 2.0 * ta + tv, v
    # no cruise phase: the peak velocity stays below v
    if h >= 2.0 * a * a * a / (j * j):
        tj = a / j
        ta = 0.5 * tj + np.sqrt(0.25 * tj * tj + h / a)
        vp = (ta - tj) * a
    else:
        tj = (0.5 * h / j) ** (1.0 / 3.0)
        ta = 2.0 * tj
        vp = j * tj * tj
    return 2.0 * ta, vp


@jit
def _ds_time_of_peak(h, v, a, j):
    tj, ta = _ds_accel_time(v, a, j)
    return h / v + ta


@jit
def ds_peak_for_duration(h, T, v_top, a, j):
    """Peak velocity in (0, v_top] whose double-S (with a, j) takes exactly ``T`` (bisection).

    ``T(v) = h / v + Ta(v)`` decreases on the profiles with a non-negative cruise time, so the
    root is unique; the bisection runs to adjacent floats.
    """
    lo = 0.0
    hi = v_top
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _ds_time_of_peak(h, mid, a, j) > T:
            lo = mid
        else:
            hi = mid
    return hi


@jit
def _ds_fill(phases, jerks, i, tj, ta, T, j, sgn):
    d = np.array([tj, ta - 2.0 * tj, tj, T - 2.0 * ta, tj, ta - 2.0 * tj, tj])
    phases[i, 0] = 0.0
    for k in range(7):
        phases[i, k + 1] = phases[i, k] + (d[k] if d[k] > 0.0 else 0.0)
    phases[i, 7] = T
    jerks[i, 0] = sgn * j
    jerks[i, 1] = 0.0
    jerks[i, 2] = -sgn * j
    jerks[i, 3] = 0.0
    jerks[i, 4] = -sgn * j
    jerks[i, 5] = 0.0
    jerks[i, 6] = sgn * j


@jit
def double_s_plan(q0, q1, vmax, amax, jmax, phases, jerks):
    """Synchronised rest-to-rest double-S for all joints; returns the common duration T.

    Fills ``phases`` (n, 8) with each joint's phase boundary times (0 ... T) and ``jerks`` (n, 7)
    with the signed jerk of each phase. The slowest joint runs its minimum-time profile. Every
    other joint runs the same profile scaled by ``h_i / h_slowest`` where that keeps it within
    its own limits (the joints then move on the straight line in joint space), and otherwise
    keeps its a and j limits and lowers its peak velocity until it takes T too.
    """
    n = q0.shape[0]
    T = 0.0
    s = -1
    for i in range(n):
        t_i, _ = ds_min_time(abs(q1[i] - q0[i]), vmax[i], amax[i], jmax[i])
        if t_i > T:
            T = t_i
            s = i
    if s < 0:
        for i in range(n):
            for k in range(8):
                phases[i, k] = 0.0
            for k in range(7):
                jerks[i, k] = 0.0
        return 0.0
    h_s = abs(q1[s] - q0[s])
    _, vp_s = ds_min_time(h_s, vmax[s], amax[s], jmax[s])
    tj_s, ta_s = _ds_accel_time(vp_s, amax[s], jmax[s])
    j_s = vp_s / (tj_s * (ta_s - tj_s))  # equals jmax[s] up to rounding (v = j tj (ta - tj))
    if j_s > jmax[s]:
        j_s = jmax[s]
    a_s = j_s * tj_s
    for i in range(n):
        h = abs(q1[i] - q0[i])
        sgn = 1.0 if q1[i] >= q0[i] else -1.0
        if h <= 0.0:
            for k in range(8):
                phases[i, k] = T * k / 7.0
            for k in range(7):
                jerks[i, k] = 0.0
            continue
        r = h / h_s
        if i == s or (r * vp_s <= vmax[i] and r * a_s <= amax[i] and r * j_s <= jmax[i]):
            _ds_fill(phases, jerks, i, tj_s, ta_s, T, r * j_s, sgn)
            continue
        _, vp = ds_min_time(h, vmax[i], amax[i], jmax[i])
        vp = ds_peak_for_duration(h, T, vp, amax[i], jmax[i])
        tj, ta = _ds_accel_time(vp, amax[i], jmax[i])
        j = vp / (tj * (ta - tj))
        if j > jmax[i]:
            j = jmax[i]
        _ds_fill(phases, jerks, i, tj, ta, T, j, sgn)
    return T


@jit
def piecewise_jerk_coeffs(q0, phases, jerks, breaks, coeffs):
    """Cubic coefficients (K, 4, n) on the merged ``breaks`` (K + 1,) of per-joint jerk profiles.

    Each joint's state (q, v, a) is integrated phase by phase; on every merged segment the
    joint's cubic is its state at the segment start and the jerk of the phase it lies in.
    """
    n = q0.shape[0]
    K = breaks.shape[0] - 1
    for i in range(n):
        q = q0[i]
        v = 0.0
        a = 0.0
        ph = 0
        t_state = 0.0  # time at which (q, v, a) holds
        for k in range(K):
            t_s = breaks[k]
            t_mid = 0.5 * (breaks[k] + breaks[k + 1])
            # advance the state to t_s through the phases it crosses
            while ph < 6 and phases[i, ph + 1] <= t_mid:
                dt = phases[i, ph + 1] - t_state
                jk = jerks[i, ph]
                q += v * dt + 0.5 * a * dt * dt + jk * dt * dt * dt / 6.0
                v += a * dt + 0.5 * jk * dt * dt
                a += jk * dt
                t_state = phases[i, ph + 1]
                ph += 1
            dt = t_s - t_state
            jk = jerks[i, ph]
            q += v * dt + 0.5 * a * dt * dt + jk * dt * dt * dt / 6.0
            v += a * dt + 0.5 * jk * dt * dt
            a += jk * dt
            t_state = t_s
            coeffs[k, 0, i] = q
            coeffs[k, 1, i] = v
            coeffs[k, 2, i] = 0.5 * a
            coeffs[k, 3, i] = jk / 6.0


@jit
def _check_limits(x, code_nonfinite, code_nonpositive):
    for i in range(x.shape[0]):
        if not np.isfinite(x[i]):
            return code_nonfinite, i
        if x[i] <= 0.0:
            return code_nonpositive, i
    return 0, -1


@jit
def double_s_build(q0, q1, vmax, amax, jmax, breaks, coeffs):
    """The whole double-S in one call: input checks, plan, merged breaks, cubic coefficients.

    ``breaks`` (7 n + 1,) and ``coeffs`` (7 n, 4, n) are buffers. Returns ``(code, index, K)``:
    code 0 and K segments on success; otherwise the failed check (1 / 2: q0 / q1 not finite;
    3, 5, 7: vmax, amax, jmax not finite; 4, 6, 8: not positive) and the offending index.
    """
    n = q0.shape[0]
    for i in range(n):
        if not np.isfinite(q0[i]):
            return 1, i, 0
        if not np.isfinite(q1[i]):
            return 2, i, 0
    code, idx = _check_limits(vmax, 3, 4)
    if code:
        return code, idx, 0
    code, idx = _check_limits(amax, 5, 6)
    if code:
        return code, idx, 0
    code, idx = _check_limits(jmax, 7, 8)
    if code:
        return code, idx, 0
    phases = np.empty((n, 8))
    jerks = np.empty((n, 7))
    T = double_s_plan(q0, q1, vmax, amax, jmax, phases, jerks)
    if T <= 0.0:
        return 0, -1, 0
    m = 0
    allb = np.empty(8 * n)
    for i in range(n):
        if q0[i] != q1[i]:
            for k in range(8):
                allb[m] = phases[i, k]
                m += 1
    allb = np.sort(allb[:m])
    # merge boundaries that differ by rounding only (they would make empty segments)
    K = 0
    breaks[0] = 0.0
    for r in range(1, m):
        if allb[r] - breaks[K] > 1e-12 * T:
            K += 1
            breaks[K] = allb[r]
    breaks[K] = T
    piecewise_jerk_coeffs(q0, phases, jerks, breaks[: K + 1], coeffs[:K])
    return 0, -1, K


# ------------------------------------------------------------------------------------------------
# via-point LSPB timing (timing.trapezoidal with blend=True); twin: timing._blend_durations_numpy


@jit
def _tb(h, T, a_lim, k):
    """Blend duration at waypoint k (0..m) for lines h (m, n) of durations T (m,)."""
    m = h.shape[0]
    best = 0.0
    for j in range(h.shape[1]):
        v_before = h[k - 1, j] / T[k - 1] if k > 0 else 0.0
        v_after = h[k, j] / T[k] if k < m else 0.0
        r = abs(v_after - v_before) / a_lim[j]
        if r > best:
            best = r
    return best


@jit
def _slack(h, T, a_lim, k):
    return 2.0 * T[k] - _tb(h, T, a_lim, k) - _tb(h, T, a_lim, k + 1)


@jit
def _fits(h, T, a_lim, k, Tk, lo_row, hi_row):
    old = T[k]
    T[k] = Tk
    ok = True
    for r in range(lo_row, hi_row):
        if _slack(h, T, a_lim, r) < 0.0:
            ok = False
            break
    T[k] = old
    return ok


@jit
def _bisect_line_k(h, T, a_lim, k, lo, hi, lo_row, hi_row):
    if _fits(h, T, a_lim, k, lo, lo_row, hi_row):
        return lo
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        if _fits(h, T, a_lim, k, mid, lo_row, hi_row):
            hi = mid
        else:
            lo = mid
    return hi


@jit
def _shorten_k(h, T, T_vel, a_lim, sweeps):
    m = T.shape[0]
    for _ in range(sweeps):
        before = T.sum()
        for k in range(m):
            T[k] = _bisect_line_k(h, T, a_lim, k, T_vel[k], T[k], max(k - 1, 0), min(k + 2, m))
        if before - T.sum() <= 1e-9 * before:
            break


@jit
def _total(h, T, a_lim):
    return T.sum() + 0.5 * (_tb(h, T, a_lim, 0) + _tb(h, T, a_lim, T.shape[0]))


@jit
def blend_durations(h, T_vel, a_lim, sweeps, T):
    """Line durations T (m,) of the via-point LSPB: two starts, shortening sweeps, the faster kept."""
    m = h.shape[0]
    # start 1: one stretch factor for all lines
    lam2 = 1.0
    for k in range(m):
        r = (_tb(h, T_vel, a_lim, k) + _tb(h, T_vel, a_lim, k + 1)) / (2.0 * T_vel[k])
        if r > lam2:
            lam2 = r
    T1 = T_vel * (np.sqrt(lam2) * (1.0 + 1e-12))
    _shorten_k(h, T1, T_vel, a_lim, sweeps)
    # start 2: grow only the short lines
    T2 = T_vel.copy()
    grown = False
    for _ in range(sweeps):
        all_fit = True
        for k in range(m):
            if _slack(h, T2, a_lim, k) < 0.0:
                all_fit = False
                hi = 2.0 * T2[k]
                while not _fits(h, T2, a_lim, k, hi, k, k + 1):
                    hi *= 2.0
                T2[k] = _bisect_line_k(h, T2, a_lim, k, T2[k], hi, k, k + 1)
        if all_fit:
            grown = True
            break
    if grown:
        _shorten_k(h, T2, T_vel, a_lim, sweeps)
        if _total(h, T2, a_lim) < _total(h, T1, a_lim):
            T[:] = T2
            return
    T[:] = T1


# ------------------------------------------------------------------------------------------------
# double-S with a non-zero start velocity v0 (zero start acceleration), ending at rest


@jit
def _v0_profile(v0, vp, a, j):
    """Distance and time of ``v0 -> vp -> 0`` (two minimum-time velocity changes, no cruise)."""
    _, ta1 = _ds_accel_time(abs(vp - v0), a, j)
    _, ta2 = _ds_accel_time(abs(vp), a, j)
    return 0.5 * ta1 * (v0 + vp) + 0.5 * ta2 * vp, ta1 + ta2


@jit
def _v0_root(h, v0, lo, hi, a, j):
    """Bisection to adjacent floats of ``f(vp) = h`` between lo and hi (f - h changes sign there)."""
    g_lo = _v0_profile(v0, lo, a, j)[0] - h
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid == lo or mid == hi:
            break
        g = _v0_profile(v0, mid, a, j)[0] - h
        if (g > 0.0) == (g_lo > 0.0):
            lo = mid
            g_lo = g
        else:
            hi = mid
    return hi if abs(_v0_profile(v0, hi, a, j)[0] - h) <= abs(g_lo) else lo


_V0_GRID = 512


@jit
def ds_v0_min_time(h, v0, v, a, j):
    """Minimum-time profile ``v0 -> vp -> (cruise tv at vp) -> rest`` over displacement h.

    Returns ``(T, vp, tv)``. Candidates: cruise at ``vp = +/- v`` (tv >= 0), and every root of
    ``f(vp) = h`` (no cruise) on a grid of ``vp`` in [-v, v] (plus the cusp ``vp = v0``) refined
    by bisection.
    """
    if h == 0.0 and v0 == 0.0:
        return 0.0, 0.0, 0.0
    best = np.inf
    b_vp = 0.0
    b_tv = 0.0
    for sgn in (1.0, -1.0):
        vp = sgn * v
        f, T = _v0_profile(v0, vp, a, j)
        tv = (h - f) / vp
        if tv >= 0.0 and T + tv < best:
            best = T + tv
            b_vp = vp
            b_tv = tv
    prev = -v
    g_prev = _v0_profile(v0, prev, a, j)[0] - h
    cusp = v0 > -v and v0 < v  # f has a cusp minimum at vp = v0 (ta1 ~ sqrt|vp - v0|): a grid point
    k = 1
    while k <= _V0_GRID:
        vp = -v + 2.0 * v * k / _V0_GRID
        if cusp and vp > v0:
            vp = v0
            cusp = False
        else:
            k += 1
        g = _v0_profile(v0, vp, a, j)[0] - h
        if g == 0.0 or (g > 0.0) != (g_prev > 0.0):
            r = vp if g == 0.0 else _v0_root(h, v0, prev, vp, a, j)
            f, T = _v0_profile(v0, r, a, j)
            tv = 0.0
            if r != 0.0:
                tv = max((h - f) / r, 0.0)
            if T + tv < best:
                best = T + tv
                b_vp = r
                b_tv = tv
        prev = vp
        g_prev = g
    return best, b_vp, b_tv


@jit
def _v0_total(h, v0, vp, a, j):
    f, T = _v0_profile(v0, vp, a, j)
    return T + max((h - f) / vp, 0.0)


@jit
def ds_v0_for_duration(h, v0, v, a, j, T_target):
    """A profile ``v0 -> vp -> cruise -> rest`` of duration exactly T_target on the branch through vp -> 0.

    The branch: ``vp`` of the sign of ``h - f(0)`` (f(0): the stopping distance), from 0 out to
    the first ``vp`` where the cruise time ``tv = (h - f(vp)) / vp`` reaches 0 (or to ``+/- v``).
    There ``T(vp) = ta1 + ta2 + tv`` is continuous and tends to infinity as vp -> 0, so every
    duration at or above ``T`` at the branch's end is reached (bisection). Returns
    ``(ok, vp, tv, T_end)``; if not ok, T_target is below every duration found on the branch and
    ``T_end`` (the shortest duration at the branch's end or its grid points) is one that is reached.
    """
    f0 = _v0_profile(v0, 0.0, a, j)[0]
    sig = 1.0 if h - f0 >= 0.0 else -1.0
    tiny = 1e-12 * min(v, max(abs(v0), abs(h)))  # well inside the branch, even for tiny moves
    lo = sig * tiny
    if (h - _v0_profile(v0, lo, a, j)[0]) / lo < 0.0:
        sig = -sig
        lo = sig * tiny
    # the end of the branch
    end = sig * v
    prev = lo
    for k in range(1, _V0_GRID + 1):
        vp = sig * v * k / _V0_GRID
        tv = (h - _v0_profile(v0, vp, a, j)[0]) / vp
        if tv < 0.0:
            end = _v0_root(h, v0, prev, vp, a, j)  # tv(end) = 0 to rounding (clamped below)
            break
        prev = vp
    T_end = _v0_total(h, v0, end, a, j)
    # find a grid point on the branch with T <= T_target, starting from the end
    hi = end
    if T_end > T_target:
        found = False
        T_low = T_end  # the shortest duration seen on the branch: reached (at a grid point)
        for k in range(_V0_GRID, 0, -1):
            vp = end * k / _V0_GRID
            T_k = _v0_total(h, v0, vp, a, j)
            if T_k <= T_target:
                hi = vp
                found = True
                break
            if T_k < T_low:
                T_low = T_k
        if not found:
            return False, 0.0, 0.0, T_low
    lo_ = lo
    for _ in range(200):
        mid = 0.5 * (lo_ + hi)
        if mid == lo_ or mid == hi:
            break
        if _v0_total(h, v0, mid, a, j) > T_target:
            lo_ = mid
        else:
            hi = mid
    vp = hi
    f, T = _v0_profile(v0, vp, a, j)
    tv = (h - f) / vp
    if tv < 0.0:
        tv = 0.0
    if abs(T + tv - T_target) > 1e-9 * T_target:  # the bracket did not hold (degenerate scales)
        return False, 0.0, 0.0, T_end
    return True, vp, tv, T_end


@jit
def _v0_fill(phases, jerks, i, v0, vp, tv, a, j, T, flip):
    """Phase boundaries and signed jerks of ``v0 -> vp -> cruise tv -> rest`` (flip = -1: mirrored)."""
    tj1, ta1 = _ds_accel_time(abs(vp - v0), a, j)
    tj2, ta2 = _ds_accel_time(abs(vp), a, j)
    s1 = 1.0 if vp >= v0 else -1.0
    s2 = -1.0 if vp >= 0.0 else 1.0
    d = np.array([tj1, ta1 - 2.0 * tj1, tj1, tv, tj2, ta2 - 2.0 * tj2, tj2])
    phases[i, 0] = 0.0
    for k in range(7):
        phases[i, k + 1] = phases[i, k] + (d[k] if d[k] > 0.0 else 0.0)
    phases[i, 7] = T
    js = (s1 * j, 0.0, -s1 * j, 0.0, s2 * j, 0.0, -s2 * j)
    for k in range(7):
        jerks[i, k] = flip * js[k]


@jit
def double_s_v0_plan(q0, q1, v0, vmax, amax, jmax, phases, jerks):
    """Synchronised double-S from velocity v0 (acceleration 0) to rest at q1; returns T.

    T starts at the slowest joint's minimum time (:func:`ds_v0_min_time`); every other joint
    takes a profile of exactly T from :func:`ds_v0_for_duration`; where T is below the durations
    a joint's branch reaches, T is raised to the shortest duration found on that branch (one
    that is reached) and the joints are planned again.
    """
    n = q0.shape[0]
    T = 0.0
    t_min = np.zeros(n)
    vp_min = np.zeros(n)
    tv_min = np.zeros(n)
    for i in range(n):
        h = q1[i] - q0[i]
        flip = 1.0 if h >= 0.0 else -1.0
        if v0[i] == 0.0:
            t_i, _ = ds_min_time(flip * h, vmax[i], amax[i], jmax[i])
        else:
            t_i, vp_min[i], tv_min[i] = ds_v0_min_time(flip * h, flip * v0[i], vmax[i], amax[i], jmax[i])
        t_min[i] = t_i
        if t_i > T:
            T = t_i
    if T <= 0.0:
        for i in range(n):
            for k in range(8):
                phases[i, k] = 0.0
            for k in range(7):
                jerks[i, k] = 0.0
        return 0.0
    for _ in range(n + 1):
        raised = False
        for i in range(n):
            h = q1[i] - q0[i]
            flip = 1.0 if h >= 0.0 else -1.0
            hh = flip * h
            vv = flip * v0[i]
            if hh == 0.0 and vv == 0.0:
                for k in range(8):
                    phases[i, k] = T * k / 7.0
                for k in range(7):
                    jerks[i, k] = 0.0
                continue
            if vv == 0.0:  # from rest: the rest-to-rest profile with a lowered peak velocity
                _, vp = ds_min_time(hh, vmax[i], amax[i], jmax[i])
                vp = ds_peak_for_duration(hh, T, vp, amax[i], jmax[i])
                _, ta = _ds_accel_time(vp, amax[i], jmax[i])
                _v0_fill(phases, jerks, i, 0.0, vp, max(T - 2.0 * ta, 0.0), amax[i], jmax[i], T, flip)
                continue
            if t_min[i] == T:
                _v0_fill(phases, jerks, i, vv, vp_min[i], tv_min[i], amax[i], jmax[i], T, flip)
                continue
            ok, vp, tv, T_end = ds_v0_for_duration(hh, vv, vmax[i], amax[i], jmax[i], T)
            if ok:
                _v0_fill(phases, jerks, i, vv, vp, tv, amax[i], jmax[i], T, flip)
            else:
                T = T_end
                raised = True
                break
        if not raised:
            return T
    return -T  # pragma: no cover - the loop ends once T is at or above every branch's end


@jit
def piecewise_jerk_coeffs_v0(q0, v0, phases, jerks, breaks, coeffs):
    """:func:`piecewise_jerk_coeffs` from the start velocities ``v0`` (n,) (start acceleration 0)."""
    n = q0.shape[0]
    K = breaks.shape[0] - 1
    for i in range(n):
        q = q0[i]
        v = v0[i]
        a = 0.0
        ph = 0
        t_state = 0.0
        for k in range(K):
            t_s = breaks[k]
            t_mid = 0.5 * (breaks[k] + breaks[k + 1])
            while ph < 6 and phases[i, ph + 1] <= t_mid:
                dt = phases[i, ph + 1] - t_state
                jk = jerks[i, ph]
                q += v * dt + 0.5 * a * dt * dt + jk * dt * dt * dt / 6.0
                v += a * dt + 0.5 * jk * dt * dt
                a += jk * dt
                t_state = phases[i, ph + 1]
                ph += 1
            dt = t_s - t_state
            jk = jerks[i, ph]
            q += v * dt + 0.5 * a * dt * dt + jk * dt * dt * dt / 6.0
            v += a * dt + 0.5 * jk * dt * dt
            a += jk * dt
            t_state = t_s
            if k == 0:  # the start state exactly (phases merged away leave rounding residues)
                q = q0[i]
                v = v0[i]
                a = 0.0
            coeffs[k, 0, i] = q
            coeffs[k, 1, i] = v
            coeffs[k, 2, i] = 0.5 * a
            coeffs[k, 3, i] = jk / 6.0

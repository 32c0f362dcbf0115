"""The batched engine's regular-sample arithmetic compiled with numba: one pass over the samples.

This is the same arithmetic as the numpy path of :mod:`pus3sp.dynamics.batched` (platform and leg
kinematics of :mod:`pus3sp.dynamics.kinematics`, the wrench matrix and its closed-form factorisation of
:mod:`pus3sp.dynamics.wrench`, the platform's load, the forces and the residuals), written out per
sample with every operation in the numpy path's order, so that both give the same bits (a test checks
it). numpy evaluates each step over all samples and stores it; here every intermediate value of a
sample stays in registers, which is what makes the pass several times faster.

Compiled on first use and cached on disk (numba's ``cache=True``); :func:`compile_seconds` reports the
time the first call took. Without numba, :data:`AVAILABLE` is False and the engine uses numpy.
"""

from __future__ import annotations

import math
import os
import time
from typing import Any

import numpy as np

try:  # pragma: no cover - which branch runs depends on the environment
    if os.environ.get("PUS3SP_NUMBA", "1") == "0":
        raise ImportError("disabled by PUS3SP_NUMBA=0")
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover
    numba = None  # type: ignore[assignment]
    AVAILABLE = False

_COMPILE_S: list[float] = []


def _mx(a: float, b: float) -> float:
    """np.maximum(a, b): the larger, NaN if a is NaN, b otherwise."""
    return a if (a >= b or a != a) else b


def _evaluate(
    c: np.ndarray,
    s: np.ndarray,
    dphi: np.ndarray,
    ddphi: np.ndarray,
    d: np.ndarray,
    dd: np.ndarray,
    ddd: np.ndarray,
    cfg2: np.ndarray,
    any_cfg2: bool,
    consts: np.ndarray,
    B: np.ndarray,
    Aq: np.ndarray,
    I_Q: np.ndarray,
    W: np.ndarray,
    bv: np.ndarray,
    x: np.ndarray,
    det: np.ndarray,
    cond: np.ndarray,
    F_spring: np.ndarray,
    p: np.ndarray,
    dp_out: np.ndarray,
    ddp: np.ndarray,
    e_z: np.ndarray,
    closure: np.ndarray,
    Fd: np.ndarray,
    F4: np.ndarray,
    M4: np.ndarray,
    F_ext: np.ndarray,
    resid: np.ndarray,
) -> int:
    """Fill the output arrays (sample-major) for every sample; returns the first sample at which a leg
    cannot reach (-1 if none: then that sample's outputs are not meaningful and the caller raises)."""
    l0, l1, l1sq, inv_a = consts[0], consts[1], consts[2], consts[3]
    m, mg, m_d, g = consts[4], consts[5], consts[6], consts[7]
    F_pre, K, d0 = consts[8], consts[9], consts[10]
    n_samples = c.shape[0]
    bad = -1
    R = np.empty((3, 3))
    r = np.empty((3, 3))
    A = np.empty((3, 3))
    k = np.empty((3, 3))
    e = np.empty((3, 3))
    dA = np.empty((3, 3))
    ddA = np.empty((3, 3))
    h = np.empty(3)
    pp = np.empty(3)
    dp = np.empty(3)
    dpp = np.empty(3)
    Wn = np.empty((6, 6))
    G = np.empty((3, 3))
    S = np.empty((3, 3))
    adj = np.empty((3, 3))
    T = np.empty((3, 3))
    TE = np.empty((3, 3))
    P = np.empty((3, 3))
    K21 = np.empty((3, 3))
    K11 = np.empty((3, 3))
    b = np.empty(6)
    xs = np.empty(6)
    for n in range(n_samples):
        c1, c2, c3 = c[n, 0], c[n, 1], c[n, 2]
        s1, s2, s3 = s[n, 0], s[n, 1], s[n, 2]
        # rotation_components
        c1c2 = c1 * c2
        s1c2 = s1 * c2
        R[0, 0] = c1c2 * c3 - s1 * s3
        R[0, 1] = -c1c2 * s3 - s1 * c3
        R[0, 2] = c1 * s2
        R[1, 0] = s1c2 * c3 + c1 * s3
        R[1, 1] = -s1c2 * s3 + c1 * c3
        R[1, 2] = s1 * s2
        R[2, 0] = -s2 * c3
        R[2, 1] = s2 * s3
        R[2, 2] = c2
        # angular_rates_components
        d1, d2, d3 = dphi[n, 0], dphi[n, 1], dphi[n, 2]
        e1, e2, e3 = ddphi[n, 0], ddphi[n, 1], ddphi[n, 2]
        wx = c1 * s2
        wy = s1 * s2
        om0 = -s1 * d2 + wx * d3
        om1 = c1 * d2 + wy * d3
        om2 = d1 + c2 * d3
        d1d2 = d1 * d2
        al0 = -s1 * e2 + wx * e3
        al0 -= c1 * d1d2
        al0 += d3 * (c1 * c2 * d2 - wy * d1)
        al1 = c1 * e2 + wy * e3
        al1 -= s1 * d1d2
        al1 += d3 * (s1 * c2 * d2 + wx * d1)
        al2 = e1 + c2 * e3
        al2 -= s2 * d2 * d3
        # platform_kinematics
        w0, w1, w2 = R[0, 2], R[1, 2], R[2, 2]
        dn, ddn, dddn = d[n], dd[n], ddd[n]
        ow0 = om1 * w2 - om2 * w1
        ow1 = om2 * w0 - om0 * w2
        ow2 = om0 * w1 - om1 * w0
        Q0 = dn * w0
        Q1 = dn * w1
        Q2 = dn * w2
        Q2 += l0
        dQ0 = ddn * w0
        dQ1 = ddn * w1
        dQ2 = ddn * w2
        dQ0 += dn * ow0
        dQ1 += dn * ow1
        dQ2 += dn * ow2
        a0 = al1 * w2 - al2 * w1
        a1 = al2 * w0 - al0 * w2
        a2 = al0 * w1 - al1 * w0
        a0 += om1 * ow2 - om2 * ow1
        a1 += om2 * ow0 - om0 * ow2
        a2 += om0 * ow1 - om1 * ow0
        a0 *= dn
        a1 *= dn
        a2 *= dn
        two_dd = 2.0 * ddn
        ddQ0 = dddn * w0
        ddQ1 = dddn * w1
        ddQ2 = dddn * w2
        ddQ0 += two_dd * ow0
        ddQ1 += two_dd * ow1
        ddQ2 += two_dd * ow2
        ddQ0 += a0
        ddQ1 += a1
        ddQ2 += a2
        # rod_geometry and leg_kinematics
        for i in range(3):
            for j in range(3):
                v = Aq[i, 0] * R[j, 0]
                v += Aq[i, 1] * R[j, 1]
                v += Aq[i, 2] * R[j, 2]
                r[i, j] = v
            A[i, 0] = r[i, 0] + Q0
            A[i, 1] = r[i, 1] + Q1
            A[i, 2] = r[i, 2] + Q2
            for j in range(3):
                k[i, j] = A[i, j] - B[i, j]
            rad = k[i, 0] * k[i, 0]
            rad += k[i, 1] * k[i, 1]
            rad = l1sq - rad
            if not rad > 0.0:
                if bad < 0:
                    bad = n
                rad = 1.0
            h[i] = math.sqrt(rad)
            pp[i] = k[i, 2] - h[i]
            e[i, 0] = k[i, 0] / l1
            e[i, 1] = k[i, 1] / l1
            e[i, 2] = h[i] / l1
            r0, r1, r2 = r[i, 0], r[i, 1], r[i, 2]
            or0 = om1 * r2 - om2 * r1
            or1 = om2 * r0 - om0 * r2
            or2 = om0 * r1 - om1 * r0
            dA[i, 0] = or0 + dQ0
            dA[i, 1] = or1 + dQ1
            dA[i, 2] = or2 + dQ2
            v0 = al1 * r2 - al2 * r1
            v1 = al2 * r0 - al0 * r2
            v2 = al0 * r1 - al1 * r0
            v0 += om1 * or2 - om2 * or1
            v1 += om2 * or0 - om0 * or2
            v2 += om0 * or1 - om1 * or0
            v0 += ddQ0
            v1 += ddQ1
            v2 += ddQ2
            ddA[i, 0] = v0
            ddA[i, 1] = v1
            ddA[i, 2] = v2
            q = k[i, 0] * dA[i, 0]
            q += k[i, 1] * dA[i, 1]
            q /= h[i]
            q += dA[i, 2]
            dp[i] = q
            dz = dA[i, 2] - q
            q2 = dA[i, 0] * dA[i, 0]
            q2 += dA[i, 1] * dA[i, 1]
            q2 += dz * dz
            q2 += k[i, 0] * ddA[i, 0]
            q2 += k[i, 1] * ddA[i, 1]
            q2 /= h[i]
            q2 += ddA[i, 2]
            dpp[i] = q2
            p[n, i] = pp[i]
            dp_out[n, i] = dp[i]
            ddp[n, i] = q2
            e_z[n, i] = e[i, 2]
        # rod_length_residuals
        pos_m = 0.0
        vel_m = 0.0
        acc_m = 0.0
        for i in range(3):
            x0 = A[i, 0] - B[i, 0]
            x1 = A[i, 1] - B[i, 1]
            x2 = A[i, 2] - (B[i, 2] + pp[i])
            dz = dA[i, 2] - dp[i]
            ddz = ddA[i, 2] - dpp[i]
            pos = x0 * x0
            pos += x1 * x1
            pos += x2 * x2
            pos = math.sqrt(pos)
            pos -= l1
            vel = x0 * dA[i, 0]
            vel += x1 * dA[i, 1]
            vel += x2 * dz
            acc = dA[i, 0] * dA[i, 0]
            acc += dA[i, 1] * dA[i, 1]
            acc += dz * dz
            acc += x0 * ddA[i, 0]
            acc += x1 * ddA[i, 1]
            acc += x2 * ddz
            if i == 0:
                pos_m, vel_m, acc_m = abs(pos), abs(vel), abs(acc)
            else:
                pos_m = _mx(pos_m, abs(pos))
                vel_m = _mx(vel_m, abs(vel))
                acc_m = _mx(acc_m, abs(acc))
        closure[n, 0] = pos_m
        closure[n, 1] = vel_m / l1
        closure[n, 2] = acc_m / l1
        # wrench_blocks
        sq0 = -Q0
        sq1 = -Q1
        sq2 = -Q2
        sq2 += l0
        for i in range(3):
            Wn[0, i] = e[i, 0]
            Wn[1, i] = e[i, 1]
            Wn[2, i] = e[i, 2]
            rw0 = A[i, 0] - Q0
            rw1 = A[i, 1] - Q1
            rw2 = A[i, 2] - Q2
            Wn[3, i] = (rw1 * e[i, 2] - rw2 * e[i, 1]) * inv_a
            Wn[4, i] = (rw2 * e[i, 0] - rw0 * e[i, 2]) * inv_a
            Wn[5, i] = (rw0 * e[i, 1] - rw1 * e[i, 0]) * inv_a
            for j in range(3):
                Wn[i, 3 + j] = R[i, j]
        for j in range(2):
            u0, u1, u2 = R[0, j], R[1, j], R[2, j]
            Wn[3, 3 + j] = (sq1 * u2 - sq2 * u1) * inv_a
            Wn[4, 3 + j] = (sq2 * u0 - sq0 * u2) * inv_a
            Wn[5, 3 + j] = (sq0 * u1 - sq1 * u0) * inv_a
        Wn[3, 5] = 0.0
        Wn[4, 5] = 0.0
        Wn[5, 5] = 0.0
        for i in range(6):
            for j in range(6):
                W[n, i, j] = Wn[i, j]
        # the platform's load b
        b[0] = m * ddQ0
        b[1] = m * ddQ1
        b[2] = m * ddQ2
        b[2] += mg
        fs = F_pre + K * (d0 - dn)
        F_spring[n] = fs
        if any_cfg2:
            fw = fs if cfg2[n] else 0.0
            b[0] -= fw * w0
            b[1] -= fw * w1
            b[2] -= fw * w2
        t0 = R[0, 0] * om0
        t1 = R[0, 1] * om0
        t2 = R[0, 2] * om0
        t0 += R[1, 0] * om1
        t1 += R[1, 1] * om1
        t2 += R[1, 2] * om1
        t0 += R[2, 0] * om2
        t1 += R[2, 1] * om2
        t2 += R[2, 2] * om2
        y0 = I_Q[0, 0] * t0
        y1 = I_Q[1, 0] * t0
        y2 = I_Q[2, 0] * t0
        y0 += I_Q[0, 1] * t1
        y1 += I_Q[1, 1] * t1
        y2 += I_Q[2, 1] * t1
        y0 += I_Q[0, 2] * t2
        y1 += I_Q[1, 2] * t2
        y2 += I_Q[2, 2] * t2
        io0 = R[0, 0] * y0
        io1 = R[1, 0] * y0
        io2 = R[2, 0] * y0
        io0 += R[0, 1] * y1
        io1 += R[1, 1] * y1
        io2 += R[2, 1] * y1
        io0 += R[0, 2] * y2
        io1 += R[1, 2] * y2
        io2 += R[2, 2] * y2
        t0 = R[0, 0] * al0
        t1 = R[0, 1] * al0
        t2 = R[0, 2] * al0
        t0 += R[1, 0] * al1
        t1 += R[1, 1] * al1
        t2 += R[1, 2] * al1
        t0 += R[2, 0] * al2
        t1 += R[2, 1] * al2
        t2 += R[2, 2] * al2
        y0 = I_Q[0, 0] * t0
        y1 = I_Q[1, 0] * t0
        y2 = I_Q[2, 0] * t0
        y0 += I_Q[0, 1] * t1
        y1 += I_Q[1, 1] * t1
        y2 += I_Q[2, 1] * t1
        y0 += I_Q[0, 2] * t2
        y1 += I_Q[1, 2] * t2
        y2 += I_Q[2, 2] * t2
        mo0 = R[0, 0] * y0
        mo1 = R[1, 0] * y0
        mo2 = R[2, 0] * y0
        mo0 += R[0, 1] * y1
        mo1 += R[1, 1] * y1
        mo2 += R[2, 1] * y1
        mo0 += R[0, 2] * y2
        mo1 += R[1, 2] * y2
        mo2 += R[2, 2] * y2
        mo0 += om1 * io2 - om2 * io1
        mo1 += om2 * io0 - om0 * io2
        mo2 += om0 * io1 - om1 * io0
        b[3] = mo0 * inv_a
        b[4] = mo1 * inv_a
        b[5] = mo2 * inv_a
        for i in range(6):
            bv[n, i] = b[i]
        # wrench_factor: G = D R^T, S = M - G E, adj(S), det S
        for i in range(3):
            for j in range(3):
                v = Wn[3 + i, 3] * Wn[j, 3]
                v += Wn[3 + i, 4] * Wn[j, 4]
                v += Wn[3 + i, 5] * Wn[j, 5]
                G[i, j] = v
        for i in range(3):
            for j in range(3):
                v = G[i, 0] * Wn[0, j]
                v += G[i, 1] * Wn[1, j]
                v += G[i, 2] * Wn[2, j]
                S[i, j] = Wn[3 + i, j] - v
        for i in range(3):
            ra, rb = (i + 1) % 3, (i + 2) % 3
            adj[0, i] = S[ra, 1] * S[rb, 2] - S[ra, 2] * S[rb, 1]
            adj[1, i] = S[ra, 2] * S[rb, 0] - S[ra, 0] * S[rb, 2]
            adj[2, i] = S[ra, 0] * S[rb, 1] - S[ra, 1] * S[rb, 0]
        dS = S[0, 0] * adj[0, 0]
        dS += S[0, 1] * adj[1, 0]
        dS += S[0, 2] * adj[2, 0]
        det[n] = -dS
        # solve: f = adj (b2 - G b1) / det S, y = R^T (b1 - E f)
        cc0 = b[3] - (G[0, 0] * b[0] + G[0, 1] * b[1] + G[0, 2] * b[2])
        cc1 = b[4] - (G[1, 0] * b[0] + G[1, 1] * b[1] + G[1, 2] * b[2])
        cc2 = b[5] - (G[2, 0] * b[0] + G[2, 1] * b[1] + G[2, 2] * b[2])
        for i in range(3):
            v = adj[i, 0] * cc0
            v += adj[i, 1] * cc1
            v += adj[i, 2] * cc2
            xs[i] = v / dS
        h0 = b[0] - (Wn[0, 0] * xs[0] + Wn[0, 1] * xs[1] + Wn[0, 2] * xs[2])
        h1 = b[1] - (Wn[1, 0] * xs[0] + Wn[1, 1] * xs[1] + Wn[1, 2] * xs[2])
        h2 = b[2] - (Wn[2, 0] * xs[0] + Wn[2, 1] * xs[1] + Wn[2, 2] * xs[2])
        for i in range(3):
            v = Wn[0, 3 + i] * h0
            v += Wn[1, 3 + i] * h1
            v += Wn[2, 3 + i] * h2
            xs[3 + i] = v
        for i in range(6):
            x[n, i] = xs[i]
        # condition: ||W||_1 ||W^-1||_1 from det S W^-1 = [[-adj G, adj], [det S T + P G, -P]], P = T E adj
        nw = 0.0
        for j in range(6):
            v = abs(Wn[0, j])
            for i in range(1, 6):
                v += abs(Wn[i, j])
            nw = v if j == 0 else _mx(nw, v)
        for i in range(3):
            for j in range(3):
                T[i, j] = Wn[j, 3 + i]
        for i in range(3):
            for j in range(3):
                v = T[i, 0] * Wn[0, j]
                v += T[i, 1] * Wn[1, j]
                v += T[i, 2] * Wn[2, j]
                TE[i, j] = v
        for i in range(3):
            for j in range(3):
                v = TE[i, 0] * adj[0, j]
                v += TE[i, 1] * adj[1, j]
                v += TE[i, 2] * adj[2, j]
                P[i, j] = v
        for i in range(3):
            for j in range(3):
                v = P[i, 0] * G[0, j]
                v += P[i, 1] * G[1, j]
                v += P[i, 2] * G[2, j]
                K21[i, j] = v + T[i, j] * dS
                v = adj[i, 0] * G[0, j]
                v += adj[i, 1] * G[1, j]
                v += adj[i, 2] * G[2, j]
                K11[i, j] = v
        ni = 0.0
        for j in range(3):
            v = abs(K11[0, j])
            v += abs(K11[1, j])
            v += abs(K11[2, j])
            v += abs(K21[0, j])
            v += abs(K21[1, j])
            v += abs(K21[2, j])
            ni = v if j == 0 else _mx(ni, v)
        for j in range(3):
            v = abs(adj[0, j])
            v += abs(adj[1, j])
            v += abs(adj[2, j])
            v += abs(P[0, j])
            v += abs(P[1, j])
            v += abs(P[2, j])
            ni = _mx(ni, v)
        ni /= abs(dS)
        cv = nw * ni
        cond[n] = cv if (ni - ni == 0.0) else math.inf
        # the forces and the residual (_forces)
        c2n = cfg2[n]
        x5 = xs[5]
        unknown = not (x5 - x5 == 0.0)
        if unknown:
            F4[n, 0] = math.nan
            F4[n, 1] = math.nan
            F4[n, 2] = math.nan
        else:
            F4[n, 0] = xs[3]
            F4[n, 1] = xs[4]
            F4[n, 2] = fs if c2n else x5
        M4[n, 0] = dn * F4[n, 1]
        M4[n, 1] = -dn * F4[n, 0]
        M4[n, 2] = math.nan if unknown else 0.0
        for i in range(3):
            v = dpp[i] + g
            v *= m_d
            Fd[n, i] = v + xs[i] * e[i, 2]
        F_ext[n] = x5 if c2n else 0.0
        rm = 0.0
        for i in range(6):
            v = Wn[i, 0] * xs[0]
            for j in range(1, 6):
                v += Wn[i, j] * xs[j]
            v -= b[i]
            rm = _mx(rm, abs(v))
        resid[n] = rm if (rm - rm == 0.0) else math.inf
    return bad


_compiled: Any = None
if AVAILABLE:  # pragma: no cover - compiled only where numba is installed
    _mx = numba.njit(cache=True, inline="always")(_mx)
    _compiled = numba.njit(cache=True, error_model="numpy", nogil=True)(_evaluate)


def evaluate(*args: object) -> int:
    """:func:`_evaluate`, compiled (the first call compiles or loads the cache; its time is recorded)."""
    assert _compiled is not None
    if not _COMPILE_S:
        t0 = time.perf_counter()
        out = int(_compiled(*args))
        _COMPILE_S.append(time.perf_counter() - t0)
        return out
    return int(_compiled(*args))


def compile_seconds() -> float | None:
    """Time the first call took (compilation or loading the cache) [s], None before it."""
    return _COMPILE_S[0] if _COMPILE_S else None

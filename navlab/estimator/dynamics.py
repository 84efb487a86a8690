"""Error dynamics of the whole state: F and Q from the blocks, exact discretisation, time update.

``F`` and ``Q = G Qc G^T`` are assembled from the state blocks (:mod:`navlab.estimator.blocks`):
each coupled block writes its entries through its compiled fill function, and every state after
the navigation block gets its first-order Markov diagonal.  :func:`discretize` is exact (Van
Loan's result without the 2n x 2n exponential); :func:`time_update` applies it to the coupled
states ``[0, n_coupled)`` and discretises the independent scalar Markov states exactly.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from navlab.core.linalg_jit import matmul_jit

__all__ = ["build_F_Q", "discretize", "sandwich", "time_update"]

jit = numba.njit(cache=True)

#: scaling-and-squaring steps of :func:`discretize` at most (2^1100 exceeds any finite norm)
_MAX_HALVINGS = 1100


# --- small dense helpers (numba) -------------------------------------------------------------
# Explicit loops, no ``@``/slice assignment of arrays: numba compiles its BLAS binding and the
# shape checks of array assignments (with their error messages) at the first run
# (docs/performance.md, "Part 2: the estimator's first run").
@jit
def sandwich(A, X, out, tmp):
    """out = A X A^T (symmetrised); tmp is scratch of the same shape.

    ``tmp = A X`` row by row (contiguous ``row += a row``), then ``out = tmp A^T`` column by
    column; both products skip the zeros of A (the transition matrix's bias part is diagonal,
    ``I - K H`` is the identity but for the columns the measurements see)."""
    n = out.shape[0]
    matmul_jit(A, X, tmp)
    for i in range(n):
        for j in range(n):
            out[i, j] = 0.0
    for j in range(n):
        for k in range(n):
            a = A[j, k]
            if a != 0.0:
                for i in range(n):
                    out[i, j] += tmp[i, k] * a
    for i in range(n):
        for j in range(i + 1, n):
            s = 0.5 * (out[i, j] + out[j, i])
            out[i, j] = s
            out[j, i] = s
    return out


@jit
def build_F_Q(lin, fns, kinds, offs, bpar, b_off, b_std, b_T, F, Q):
    """Fill the continuous error dynamics F and the spectral density ``G Qc G^T = Q``.

    lin: the linearisation point (:data:`navlab.estimator.blocks.LIN_N`,); fns: the compiled
    fill functions of the coupling kinds; kinds, offs (B,) and bpar (B, p): code, first state
    index and parameters of each coupled block; b_off: first index of the bias states (the
    navigation block's size); b_std, b_T: std and time constant of every bias state from b_off
    on (T = inf or <= 0: random constant): ``F[k,k] = -1/T``, ``Q[k,k] = 2 std^2 / T``.
    """
    n = F.shape[0]
    for i in range(n):
        for j in range(n):
            F[i, j] = 0.0
            Q[i, j] = 0.0
    for b in range(kinds.shape[0]):
        fns[kinds[b]](lin, bpar[b], offs[b], F, Q)
    for i in range(b_std.shape[0]):
        T = b_T[i]
        k = b_off + i
        if k >= n:
            break
        if T > 0.0 and T < 1e15:
            F[k, k] = -1.0 / T
            Q[k, k] = 2.0 * b_std[i] * b_std[i] / T
    return F, Q


@jit
def discretize(F, Q, dt, Phi, Qd):
    """Exact discretisation of ``x_d = F x + w``, ``E[w w^T] = Q delta``, over dt (Van Loan).

    ``Phi = expm(F dt)``, ``Qd = int_0^dt expm(F s) Q expm(F s)^T ds``, computed without the
    2n x 2n exponential: Taylor series over ``h = dt / 2^s`` (``Phi_h = sum (F h)^k/k!``,
    ``Qd_h = sum h^(k+1)/(k+1)! L^k(Q)``, ``L(X) = F X + X F^T``), summed until the terms are
    below round-off (and past the norm, so the tail is bounded geometrically), then ``s`` exact
    doublings ``Qd_2h = Phi_h Qd_h Phi_h^T + Qd_h``, ``Phi_2h = Phi_h^2``.  Equal to Van Loan's
    ``M = expm([[-F, Q], [0, F^T]] dt)``, ``Phi = M22^T``, ``Qd = Phi M12`` to ~1e-15 relative.
    The products with the sparse F (about a third of its entries are non-zero) run over F's
    non-zeros only (``(F h)^k = (F h) (F h)^(k-1)``, row-wise), without temporaries.
    """
    n = F.shape[0]
    norm = 0.0
    for j in range(n):
        s = 0.0
        for i in range(n):
            s += abs(F[i, j])
        norm = max(norm, s)
    norm *= dt
    s = 0
    while norm > 4.0 and s < _MAX_HALVINGS:   # bounded: an infinite or NaN F stops here
        norm *= 0.5
        s += 1
    h = dt / (2.0 ** s)
    # F's non-zeros by row (CSR)
    ptr = np.zeros(n + 1, np.int64)
    col = np.empty(n * n, np.int64)
    val = np.empty(n * n)
    nz = 0
    for i in range(n):
        for j in range(n):
            if F[i, j] != 0.0:
                col[nz] = j
                val[nz] = F[i, j]
                nz += 1
        ptr[i + 1] = nz
    term = np.empty((n, n))
    nxt = np.empty((n, n))
    tmp = np.empty((n, n))
    Y = np.empty((n, n))
    X = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            term[i, j] = 1.0 if i == j else 0.0
            Phi[i, j] = term[i, j]
            X[i, j] = Q[i, j]
            Qd[i, j] = Q[i, j] * h
    coef = h
    for k in range(1, 60):
        hk = h / k
        tmax = 0.0
        for i in range(n):               # term <- (F h / k) term;  Y = F X
            for c in range(n):
                nxt[i, c] = 0.0
                Y[i, c] = 0.0
            for p in range(ptr[i], ptr[i + 1]):
                f = val[p]
                r = col[p]
                a = f * hk
                for c in range(n):
                    nxt[i, c] += a * term[r, c]
                    Y[i, c] += f * X[r, c]
        for i in range(n):
            for c in range(n):
                t = nxt[i, c]
                term[i, c] = t
                Phi[i, c] += t
                tmax = max(tmax, abs(t))
        coef *= h / (k + 1)
        xmax = 0.0
        qdmax = 0.0
        for i in range(n):               # X <- F X + X F^T = Y + Y^T
            for j in range(n):
                v = Y[i, j] + Y[j, i]
                X[i, j] = v
                xmax = max(xmax, abs(v))
                q = Qd[i, j] + coef * v
                Qd[i, j] = q
                qdmax = max(qdmax, abs(q))
        qmax = xmax * coef
        # tail bounded by the last term times 1/(1 - norm/(k+2)) <= 2 once k + 2 >= 2 norm
        if k + 2 >= 2.0 * norm and tmax <= 1e-17 and qmax <= 1e-17 * max(qdmax, 1e-300):
            break
    for _ in range(s):
        sandwich(Phi, Qd, tmp, Y)
        for i in range(n):
            for j in range(n):
                Qd[i, j] += tmp[i, j]
        matmul_jit(Phi, Phi, tmp)
        for i in range(n):
            for j in range(n):
                Phi[i, j] = tmp[i, j]
    return Phi, Qd


@jit
def time_update(lin, fns, blk, st, dt):
    """Covariance and error propagation over ``dt`` [s] at the linearisation point ``lin``.

    ``fns``, ``blk`` (:class:`~navlab.estimator.records.Blocks`): the coupled state blocks;
    ``st`` (:class:`~navlab.estimator.records.FilterState`): F, Q (:func:`build_F_Q`) into
    ``st.F``, ``st.Q``; exact discretisation of the coupled states ``[0, blk.nc)`` and of the
    independent scalar Markov states after them into ``st.Phi``, ``st.Qd``; ``x <- Phi x``,
    ``P_p = Phi P Phi^T + Qd`` into ``st.Pp``; the bias estimates (``b_hat[b_off:]``) decay with
    their Markov coefficient (``b_hat <- a b_hat``), consistent with the error-state model."""
    F, Q, Phi, Qd, tmp = st.F, st.Q, st.Phi, st.Qd, st.tmp
    x, P, P_p, b_hat = st.x, st.P, st.Pp, st.b_hat
    b_off, nc = blk.b_off, blk.nc
    build_F_Q(lin, fns, blk.kinds, blk.offs, blk.params, b_off, st.b_std, st.b_T, F, Q)
    n = P.shape[0]
    Fc = np.empty((nc, nc))
    Qc = np.empty((nc, nc))
    Pc = np.empty((nc, nc))
    Qdc = np.empty((nc, nc))
    for i in range(nc):
        for j in range(nc):
            Fc[i, j] = F[i, j]
            Qc[i, j] = Q[i, j]
    discretize(Fc, Qc, dt, Pc, Qdc)
    for i in range(n):
        for j in range(n):
            inside = i < nc and j < nc
            Phi[i, j] = Pc[i, j] if inside else 0.0
            Qd[i, j] = Qdc[i, j] if inside else 0.0
    for i in range(nc, n):
        f = F[i, i]
        a = math.exp(f * dt)
        Phi[i, i] = a
        Qd[i, i] = Q[i, i] * dt if f == 0.0 else Q[i, i] * (a * a - 1.0) / (2.0 * f)
    xn = np.empty(n)
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += Phi[i, j] * x[j]
        xn[i] = s
    for i in range(n):
        x[i] = xn[i]
    sandwich(Phi, P, P_p, tmp)
    for i in range(n):
        for j in range(n):
            P_p[i, j] += Qd[i, j]
    for i in range(b_off, n):
        b_hat[i] *= Phi[i, i]

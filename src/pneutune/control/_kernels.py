"""Per-sample kernels of the RLS and the self-tuning controller, compiled with numba.

These are the reference the C core (issue 6) replicates: fixed small dimensions, plain
loops, Gauss–Jordan elimination with partial pivoting, an explicit small inverse for the
conditioning measure, and the Schur–Cohn–Jury step-down test — no LAPACK, no root finding.
docs/control.md states every step and constant in the same order as the code below.

State lives in caller-owned float64 arrays (MuJoCo / CMSIS-DSP style); the Python classes
in `rls.py` and `controllers.py` own them and expose readable views.  Numba is used only
because NumPy on 3-element arrays is dominated by call overhead; with NUMBA_DISABLE_JIT=1
the same functions run as plain Python.
"""

from __future__ import annotations

import math

from numba import njit

# --- RLS vector rows: V has shape (N_VROWS, n) -------------------------------------------------
V_TH = 0  #: normalised parameter estimate theta~ = theta / s
V_S = 1  #: normalisation s = sqrt(diag(covariance0)) (physical units of theta)
V_LO = 2  #: lower projection bound on theta~ (-inf: none)
V_HI = 3  #: upper projection bound on theta~ (+inf: none)
V_GAIN = 4  #: normalised gain K~ of the last update (theta~ += K~ e)
V_PH = 5  #: work: normalised regressor phi~ = s * phi
V_PV = 6  #: work: P~ phi~
V_PHI = 7  #: input: the physical regressor phi of this update
N_VROWS = 8

# --- RLS matrices: M has shape (3, n, n) ---------------------------------------------------------
M_P = 0  #: normalised covariance P~ = P / (s s^T)
M_P0 = 1  #: its initial value (covariance resetting goes back here)
M_L = 2  #: work: unit lower factor of the LDL^T positive-definiteness check

# --- RLS configuration rcfg ------------------------------------------------------------------------
R_LAMBDA = 0  #: forgetting factor lambda, 0 < lambda <= 1
R_DIRECTIONAL = 1  #: 1.0: directional forgetting; 0.0: exponential (the textbook update)
R_MAX_TRACE = 2  #: bound on trace(P~) (inf: none)
R_DEAD_ZONE = 3  #: |e| <= dead zone skips the update (0: none), target units
R_PROJECT = 4  #: 1.0: clip theta~ into [lo, hi] after each update
R_PD_TOL = 5  #: an LDL^T pivot <= pd_tol * trace(P~) counts as loss of positive definiteness
R_RESET = 6  #: 1.0: reset P~ to P~0 when positive definiteness is lost
N_RCFG = 8

# --- RLS statistics ---------------------------------------------------------------------------------
S_UPDATES = 0  #: updates applied
S_SKIPPED = 1  #: updates skipped by the dead zone
S_RESETS = 2  #: covariance resets (loss of positive definiteness)
S_ERROR = 3  #: prediction error e of the last update (target units)
S_PREDICTION = 4  #: prediction phi^T theta before the last update
S_TRACE_CLAMPS = 5  #: times the trace bound scaled P~ down
N_STATS = 8


@njit(cache=True)
def rls_update(V, M, rcfg, stats, y):
    """One RLS update on regressor V[V_PHI] and target y; returns (error, updated).

    Steps (docs/control.md, "RLS update"):
      1. phi~ = s * phi; yhat = theta~ . phi~; e = y - yhat
      2. dead zone: if dz > 0 and |e| <= dz: gain = 0, no change, return
      3. v = P~ phi~; r = phi~ . v; K~ = v / (lambda + r); theta~ += K~ e
      4. directional: if r > 0: beta = 1 - (1 - lambda)/r, P~_ij -= beta K~_i v_j  (i <= j)
         exponential:           P~_ij = (P~_ij - K~_i v_j) / lambda                (i <= j)
         then mirror the upper triangle (exact symmetry)
      5. trace bound: t = trace P~; if t > max_trace: P~ *= max_trace / t
      6. LDL^T check: any pivot <= pd_tol * trace (or not finite) -> P~ = P~0 (if enabled)
      7. projection, for i = 0..n-1 in order: if theta~_i violates a bound by delta,
         theta~ -= P~[:, i] * delta / P~_ii; then theta~_i = min(max(theta~_i, lo_i), hi_i) for all i
    """
    n = V.shape[1]
    th = V[V_TH]
    s = V[V_S]
    ph = V[V_PH]
    pv = V[V_PV]
    phi = V[V_PHI]
    gain = V[V_GAIN]
    P = M[M_P]
    yhat = 0.0
    for i in range(n):
        ph[i] = s[i] * phi[i]
        yhat += th[i] * ph[i]
    e = y - yhat
    stats[S_ERROR] = e
    stats[S_PREDICTION] = yhat
    dz = rcfg[R_DEAD_ZONE]
    if dz > 0.0 and abs(e) <= dz:
        for i in range(n):
            gain[i] = 0.0
        stats[S_SKIPPED] += 1.0
        return e, False
    r = 0.0
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += P[i, j] * ph[j]
        pv[i] = acc
        r += ph[i] * acc
    lam = rcfg[R_LAMBDA]
    den = lam + r
    for i in range(n):
        gain[i] = pv[i] / den
        th[i] += gain[i] * e
    if rcfg[R_DIRECTIONAL] != 0.0:
        if r > 0.0:
            beta = 1.0 - (1.0 - lam) / r
            for i in range(n):
                for j in range(i, n):
                    P[i, j] -= beta * gain[i] * pv[j]
    else:
        for i in range(n):
            for j in range(i, n):
                P[i, j] = (P[i, j] - gain[i] * pv[j]) / lam
    for i in range(n):
        for j in range(i + 1, n):
            P[j, i] = P[i, j]
    tr = 0.0
    for i in range(n):
        tr += P[i, i]
    mt = rcfg[R_MAX_TRACE]
    if tr > mt:
        f = mt / tr
        for i in range(n):
            for j in range(n):
                P[i, j] *= f
        tr = mt
        stats[S_TRACE_CLAMPS] += 1.0
    if rcfg[R_RESET] != 0.0 and not _ldl_ok(M, n, rcfg[R_PD_TOL] * tr):
        P0 = M[M_P0]
        for i in range(n):
            for j in range(n):
                P[i, j] = P0[i, j]
        stats[S_RESETS] += 1.0
    if rcfg[R_PROJECT] != 0.0:
        lo = V[V_LO]
        hi = V[V_HI]
        # P~-weighted projection onto each violated bound in turn: theta~ -= P~[:, i] delta / P~_ii
        # moves the correlated parameters with it (the least-squares cost rises least), then a
        # hard clip guarantees the box even if a later projection pushed an earlier one out.
        for i in range(n):
            delta = 0.0
            if th[i] < lo[i]:
                delta = th[i] - lo[i]
            elif th[i] > hi[i]:
                delta = th[i] - hi[i]
            if delta != 0.0:
                f = delta / P[i, i]
                for j in range(n):
                    th[j] -= P[j, i] * f
        for i in range(n):
            if th[i] < lo[i]:
                th[i] = lo[i]
            elif th[i] > hi[i]:
                th[i] = hi[i]
    stats[S_UPDATES] += 1.0
    return e, True


@njit(cache=True)
def _ldl_ok(M, n, tol):
    """True when P~ = L D L^T has every pivot d_j > tol (and finite): P~ is positive definite."""
    P = M[M_P]
    L = M[M_L]
    # L's strictly lower part holds L; its diagonal holds the pivots d.
    for j in range(n):
        d = P[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k] * L[k, k]
        if not (d > tol) or not math.isfinite(d):
            return False
        L[j, j] = d
        for i in range(j + 1, n):
            acc = P[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k] * L[k, k]
            L[i, j] = acc / d
    return True


# --- self-tuning controller -----------------------------------------------------------------------
# configuration dcfg
D_NYQ = 0  #: 1.0: G carries the fixed factor (1 + z^-1)
D_MAX_COND = 1  #: largest conditioning measure kappa accepted
D_RADIUS = 2  #: F's roots must lie strictly inside |z| < radius
D_ULO = 3  #: command limits on u' (kPa)
D_UHI = 4
D_BLO = 5  #: balance projection bounds (kPa)
D_BHI = 6
D_PROJECT_BAL = 7  #: 1.0: clip the balance estimate into [blo, bhi]
D_ANTIWINDUP = 8  #: 1.0: the law's memory holds the applied command (anti-windup)
N_DCFG = 12

# polynomial rows: poly has shape (N_PROWS, 5), zero padded
P_AM = 0  #: Am = Ac * Ao, padded to the Sylvester size n
P_AO = 1  #: observer polynomial Ao (monic, degree <= 2)
P_F = 2  #: F in use (length 3)
P_G = 3  #: G in use (length 3)
P_FC = 4  #: candidate F of the last design attempt
P_GC = 5  #: candidate G of the last design attempt
N_PROWS = 6

# history / state hist
H_K = 0  #: samples since reset
H_YPREV = 1  #: y(t-1), mm
H_DYPREV = 2  #: y'(t-1) = y(t-1) - y(t-2), mm per sample
H_UP1 = 3  #: u'(t-1) applied, kPa
H_UP2 = 4  #: u'(t-2) applied, kPa
H_E1 = 5  #: e(t-1) = r - y, mm
H_E2 = 6  #: e(t-2)
H_UA1 = 7  #: u(t-1) applied, without balance: u'(t-1) - Bp(t-1), kPa
H_UA2 = 8
H_V1 = 9  #: law output before saturation v(t-1), kPa
H_V2 = 10
H_DESIGN_OK = 11  #: 1.0 when the last design attempt was accepted
H_REJECTED = 12  #: rejected design attempts since reset
H_REASON = 13  #: code of the last rejection (REASON_*), 0 if none yet
H_BAL = 14  #: balance Bp in use, kPa
H_KAPPA = 15  #: conditioning measure of the last design attempt
H_ACCEPTED = 16  #: accepted design attempts since reset
H_V0 = 17  #: v(t) of this sample (before balance and clipping), kPa
H_WINDOW = 18  #: consecutive measured samples since reset or the last gap (str_gap)
N_HIST = 20

REASON_OK = 0
REASON_GAIN = 1  #: b2 <= 0 or a1, b2 not finite
REASON_SINGULAR = 2  #: zero pivot in the elimination
REASON_CONDITION = 3  #: kappa > max_condition
REASON_UNSTABLE_F = 4  #: a root of F on or outside |z| = radius
REASON_NONFINITE = 5  #: F or G not finite
REASONS = {
    REASON_OK: "ok",
    REASON_GAIN: "b2 <= 0 or non-finite estimate",
    REASON_SINGULAR: "singular Sylvester matrix",
    REASON_CONDITION: "ill-conditioned Sylvester matrix",
    REASON_UNSTABLE_F: "unstable controller polynomial F",
    REASON_NONFINITE: "non-finite design",
}


@njit(cache=True)
def schur_stable(c, m, radius, w):
    """Schur–Cohn–Jury step-down: all roots of z^m + c1 z^(m-1) + ... + cm inside |z| < radius.

    c[0..m] with c[0] != 0 (divided out); w is work space of length >= m + 1 (same loop as is_schur_stable).
    """
    sc = c[0]
    for i in range(m + 1):
        w[i] = c[i] / sc
        sc *= radius
    mm = m
    while mm >= 1:
        k = w[mm]
        if not (abs(k) < 1.0):
            return False
        d = 1.0 - k * k
        # step down in place: pairs (i, mm - i) are read before either is written
        i = 1
        j = mm - 1
        while i < j:
            wi = w[i]
            wj = w[j]
            w[i] = (wi - k * wj) / d
            w[j] = (wj - k * wi) / d
            i += 1
            j -= 1
        if i == j:
            w[i] = (w[i] - k * w[i]) / d
        mm -= 1
    return True


@njit(cache=True)
def str_design(a1, b2, poly, dcfg, gj):
    """Solve F A + G B = Am for A = (1 - z^-1)(1 + a1 z^-1), B = b2 z^-2 [(1 + z^-1)]: (code, kappa).

    Writes the candidate into poly[P_FC], poly[P_GC].  Steps (docs/control.md, "design"):
      1. b2 > 0 and a1, b2 finite, else REASON_GAIN
      2. S~ = Sylvester matrix of A/||A||_1 and B/||B||_1 (n = 4, or 5 with the (1 + z^-1) factor)
      3. Gauss–Jordan with partial pivoting on [S~ | Am | I]: zero pivot -> REASON_SINGULAR
      4. kappa = ||S~||_1 ||S~^-1||_1 > max_condition -> REASON_CONDITION
      5. F = x[:nb] / ||A||_1, g = x[nb:] / ||B||_1, G = g or (1 + z^-1) g; non-finite -> REASON_NONFINITE
      6. Schur–Cohn–Jury on F with the radius -> REASON_UNSTABLE_F
    """
    fc = poly[P_FC]
    gc = poly[P_GC]
    for i in range(fc.shape[0]):
        fc[i] = 0.0
        gc[i] = 0.0
    if not (b2 > 0.0) or not math.isfinite(a1) or not math.isfinite(b2):
        return REASON_GAIN, math.inf
    nyq = dcfg[D_NYQ] != 0.0
    nb = 3 if nyq else 2
    na = 2
    n = na + nb
    w = 2 * n + 1
    a_1 = a1 - 1.0
    a_2 = -a1
    sa = 1.0 + abs(a_1) + abs(a_2)
    sb = 2.0 * b2 if nyq else b2
    bn = b2 / sb  # the non-zero coefficients of B / ||B||_1 (b2 z^-2 [+ b2 z^-3])
    for i in range(n):
        for j in range(w):
            gj[i, j] = 0.0
    for j in range(nb):
        gj[j, j] = 1.0 / sa
        gj[j + 1, j] = a_1 / sa
        gj[j + 2, j] = a_2 / sa
    for j in range(na):
        gj[j + 2, nb + j] = bn
        if nyq:
            gj[j + 3, nb + j] = bn
    norm1 = 0.0
    for j in range(n):
        cs = 0.0
        for i in range(n):
            cs += abs(gj[i, j])
        if cs > norm1:
            norm1 = cs
    am = poly[P_AM]
    for i in range(n):
        gj[i, n] = am[i]
        gj[i, n + 1 + i] = 1.0
    for k in range(n):
        p = k
        best = abs(gj[k, k])
        for i in range(k + 1, n):
            v = abs(gj[i, k])
            if v > best:
                best = v
                p = i
        if best == 0.0:
            return REASON_SINGULAR, math.inf
        if p != k:
            for j in range(w):
                t = gj[k, j]
                gj[k, j] = gj[p, j]
                gj[p, j] = t
        piv = gj[k, k]
        for j in range(w):
            gj[k, j] /= piv
        for i in range(n):
            if i != k:
                c = gj[i, k]
                if c != 0.0:
                    for j in range(w):
                        gj[i, j] -= c * gj[k, j]
    ninv = 0.0
    for j in range(n):
        cs = 0.0
        for i in range(n):
            cs += abs(gj[i, n + 1 + j])
        if cs > ninv:
            ninv = cs
    kappa = norm1 * ninv
    if not (kappa <= dcfg[D_MAX_COND]):
        return REASON_CONDITION, kappa
    for j in range(nb):
        fc[j] = gj[j, n] / sa
    g0 = gj[nb, n] / sb
    g1 = gj[nb + 1, n] / sb
    if nyq:
        gc[0] = g0
        gc[1] = g0 + g1
        gc[2] = g1
    else:
        gc[0] = g0
        gc[1] = g1
    for j in range(3):
        if not math.isfinite(fc[j]) or not math.isfinite(gc[j]):
            return REASON_NONFINITE, kappa
    # F is monic here (A[0] = 1, B[0] = 0 force f0 = Am[0] = 1); the test divides by it anyway.
    if not schur_stable(fc, nb - 1, dcfg[D_RADIUS], gj[0]):
        return REASON_UNSTABLE_F, kappa
    return REASON_OK, kappa


@njit(cache=True)
def _project_balance(V, M, dcfg, b2):
    """Keep Bp = -d / b2 within [blo, bhi] (eq. 12); b2 > 0 on entry.

    A violated bound Bp_lim is the hyperplane c . theta~ = 0, c = [0, s1 Bp_lim, s2]; project
    P~-weighted onto it (theta~ -= P~ c (c . theta~) / (c . P~ c)), then hard-clip b2 into its
    box and, if Bp is still outside, set d = -b2 Bp_lim exactly.
    """
    s = V[V_S]
    th = V[V_TH]
    P = M[M_P]
    bp = -(s[2] * th[2]) / b2
    lim = 0.0
    if bp < dcfg[D_BLO]:
        lim = dcfg[D_BLO]
    elif bp > dcfg[D_BHI]:
        lim = dcfg[D_BHI]
    else:
        return
    c1 = s[1] * lim
    c2 = s[2]
    viol = c1 * th[1] + c2 * th[2]
    pc0 = P[0, 1] * c1 + P[0, 2] * c2
    pc1 = P[1, 1] * c1 + P[1, 2] * c2
    pc2 = P[2, 1] * c1 + P[2, 2] * c2
    cpc = c1 * pc1 + c2 * pc2
    if cpc > 0.0:
        f = viol / cpc
        th[0] -= pc0 * f
        th[1] -= pc1 * f
        th[2] -= pc2 * f
    lo = V[V_LO]
    hi = V[V_HI]
    for i in range(2):
        if th[i] < lo[i]:
            th[i] = lo[i]
        elif th[i] > hi[i]:
            th[i] = hi[i]
    b2n = s[1] * th[1]
    bp = -(s[2] * th[2]) / b2n
    if bp < dcfg[D_BLO]:
        th[2] = -b2n * dcfg[D_BLO] / s[2]
    elif bp > dcfg[D_BHI]:
        th[2] = -b2n * dcfg[D_BHI] / s[2]


@njit(cache=True)
def str_step(V, M, rcfg, stats, dcfg, poly, gj, hist, r, y):
    """One sample of the self-tuning controller: estimate, redesign, control law, clip -> u' (kPa).

    Steps (docs/control.md, "self-tuning step"):
      1. if k >= 1: y'(t) = y - y(t-1)
      2. if k >= 2: RLS update on phi = [y'(t-1), u'(t-2), 1], target y'(t)   (eqs. 11, 13, 14)
         if the update was applied: balance projection, then redesign (eq. 15) with
         a1 = -theta1, b2 = theta2; accept F, G only when the design passes every guard
      3. Bp = -theta3 / theta2 when theta2 > 0 (eq. 12); otherwise the previous Bp is kept
      4. e = r - y; v = G e + (Ao - F) u_applied - (Ao - 1) v   (anti-windup form)
      5. u' = clip(v + Bp) (eq. 3); u_applied = u' - Bp; shift histories; k += 1
    """
    k = hist[H_K]
    w = hist[H_WINDOW]  # y' and the regressor need consecutive measured samples
    dy = 0.0
    if w >= 1.0:
        dy = y - hist[H_YPREV]
    if w >= 2.0:
        phi = V[V_PHI]
        phi[0] = hist[H_DYPREV]
        phi[1] = hist[H_UP2]
        phi[2] = 1.0
        _, updated = rls_update(V, M, rcfg, stats, dy)
        if updated:
            s = V[V_S]
            th = V[V_TH]
            b2 = s[1] * th[1]
            if dcfg[D_PROJECT_BAL] != 0.0 and b2 > 0.0:
                _project_balance(V, M, dcfg, b2)
                b2 = s[1] * th[1]
            a1 = -s[0] * th[0]
            code, kappa = str_design(a1, b2, poly, dcfg, gj)
            hist[H_KAPPA] = kappa
            if code == REASON_OK:
                for i in range(3):
                    poly[P_F, i] = poly[P_FC, i]
                    poly[P_G, i] = poly[P_GC, i]
                hist[H_DESIGN_OK] = 1.0
                hist[H_ACCEPTED] += 1.0
            else:
                hist[H_DESIGN_OK] = 0.0
                hist[H_REJECTED] += 1.0
                hist[H_REASON] = code
            if b2 > 0.0:
                hist[H_BAL] = -(s[2] * th[2]) / b2
    if w >= 1.0:
        hist[H_DYPREV] = dy
    hist[H_YPREV] = y
    bal = hist[H_BAL]
    e = r - y
    F = poly[P_F]
    G = poly[P_G]
    ao = poly[P_AO]
    v = G[0] * e + G[1] * hist[H_E1] + G[2] * hist[H_E2]
    if dcfg[D_ANTIWINDUP] != 0.0:
        v += (ao[1] - F[1]) * hist[H_UA1] + (ao[2] - F[2]) * hist[H_UA2]
        v -= ao[1] * hist[H_V1] + ao[2] * hist[H_V2]
    else:
        v -= F[1] * hist[H_V1] + F[2] * hist[H_V2]
    up = v + bal
    if up < dcfg[D_ULO]:
        up = dcfg[D_ULO]
    elif up > dcfg[D_UHI]:
        up = dcfg[D_UHI]
    hist[H_V0] = v
    hist[H_E2] = hist[H_E1]
    hist[H_E1] = e
    hist[H_UA2] = hist[H_UA1]
    hist[H_UA1] = up - bal
    hist[H_V2] = hist[H_V1]
    hist[H_V1] = v
    hist[H_UP2] = hist[H_UP1]
    hist[H_UP1] = up
    hist[H_K] = k + 1.0
    hist[H_WINDOW] = w + 1.0
    return up


@njit(cache=True)
def str_gap(hist):
    """A sample passed without a measurement: restart the estimator's data window.

    y'(t) and the regressor [y'(t-1), u'(t-2), 1] need consecutive measured samples, so the
    next two steps make no RLS update (the third does); estimates, covariance, design and
    the law's memory are kept.
    """
    hist[H_WINDOW] = 0.0

"""Per-sample kernels of the RLS and the self-tuning controller, compiled with numba.

These are the reference the C core (issue 6) replicates: fixed small dimensions, plain
loops, Gauss–Jordan elimination with partial pivoting, an explicit small inverse for the
conditioning measure, and the Schur–Cohn–Jury step-down test — no LAPACK, no root finding.
docs/control.md states every step and constant in the same order as the code below.

State lives in caller-owned float64 arrays (MuJoCo / CMSIS-DSP style); the Python classes
in `rls.py` and `self_tuning.py` own them and expose readable views.  Numba is used only
because NumPy on 3-element arrays is dominated by call overhead; with NUMBA_DISABLE_JIT=1
the same functions run as plain Python.
"""

from __future__ import annotations

import math

from pneutune._typing import FloatArray, njit
from pneutune.control.friction_comp import friction_step
from pneutune.control.seal_caution import SEAL_EVIDENCE_SAMPLES, caution_after_fill, seal_evidence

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


@njit()
def rls_update(  # noqa: C901 - docs/control.md's numbered steps in one kernel, as the C core has them
    V: FloatArray, M: FloatArray, rcfg: FloatArray, stats: FloatArray, y: float
) -> tuple[float, bool]:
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


@njit()
def _ldl_ok(M: FloatArray, n: int, tol: float) -> bool:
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
#: Width of every polynomial row and history row: the largest Sylvester system is n = 8
#: (integrator, two samples of extra delay, the Nyquist factor: deg A' = 3, deg B = 5).
W = 8
#: Largest extra transport delay (samples) the model b2 z^-(2+d) takes.
MAX_DELAY = 2
#: The cautious start's slew once the stuck gate has skipped an update (seal friction has held the load):
#: a quarter of D_SLEW, so a sticking seal breaks away behind a slow reference and slips less far past it
#: (issue 21; the nominal lip seal's first +-5 mm steps 28 / 27 % at the full slew, 6 / 2 % at a quarter;
#: docs/control.md, "Start and preview").  A load that never sticks (the Airpel) keeps the full slew.
STUCK_SLEW_FACTOR = 0.25
#: A moving target that passed the slewed reference between two samples met it there (issue 21's fast sine: the
#: caution otherwise held to the next crossing, 1.53 s instead of 0.69 s, on half the seeds by the first reading's
#: noise); the law's reference takes it if it lies within this many slew steps (a sine's crossing: 1-2), so a
#: step of the target that passes it (a square's) is still followed at the slew
CROSSING_REACH = 2.0

# configuration dcfg
D_NYQ = 0  #: 1.0: G carries the fixed factor (1 + z^-1)
D_MAX_COND = 1  #: largest conditioning measure kappa accepted
D_RADIUS = 2  #: F's roots (integrator factor excluded) must lie strictly inside |z| < radius
D_ULO = 3  #: command limits on u' (kPa)
D_UHI = 4
D_BLO = 5  #: balance projection bounds (kPa)
D_BHI = 6
D_PROJECT_BAL = 7  #: 1.0: clip the balance estimate into [blo, bhi]
D_ANTIWINDUP = 8  #: 1.0: the law's memory holds the applied command (anti-windup)
D_DELAY = 9  #: extra transport delay d (samples, 0..MAX_DELAY): B = b2 z^-(2+d)
D_INTEGRAL = 10  #: 1.0: F carries the fixed factor (1 - z^-1) (integral action)
D_SETPOINT = 11  #: 1.0: two-degree-of-freedom law with T = Ao G(1) / Ao(1); 0.0: error feedback (T = G)
D_BAND_LO = 12  #: robust acceptance: the closed loop must stay stable for b2 x band_lo ... (0: off)
D_BAND_HI = 13  #: ... and for b2 x band_hi
#: stuck gate (mm per sample): no RLS update while |y'(t)|, |y'(t-1)| < gate <= |predicted y'(t)| (0: off)
D_MOTION = 14
#: 1.0: reference preview (issue 21): T = Am / b2 on the reference 2 + d samples ahead, the model's inverse
D_PREVIEW = 15
#: cautious start (issue 21): the reference moves at most this far per sample (mm, 0: off) ...
D_SLEW = 16
#: ... until it has travelled this far (mm) and met the reference given
D_TRUST_TRAVEL = 17
#: preview: a change of the reference ahead beyond this fraction of b2 x the command room (mm per sample^2)
D_AUTHORITY = 18  #: (a change of the previewed reference beyond it is a jump, not inverted)
#: ... and beyond this acceleration (mm per sample^2; 0: no such bound): what the model is trusted with
D_AMAX = 19
#: preview, a seal known: a jump from a standing reference takes its response spread over this many more samples
D_JUMP_SPREAD = 20  #: (the mean of D_JUMP_SPREAD + 1 shifted copies, the first (D_JUMP_SPREAD + 1) // 2 samples early)
D_JUMP_SPREAD_MAX = 21  #: ... for jumps of at most this size (mm)
#: cautious start once a seal is known (seal_caution.seal_evidence): the slew per sample instead of
#: STUCK_SLEW_FACTOR x D_SLEW (mm; 0: off, the quarter slew kept)
D_SEAL_SLEW = 22
#: 1.0: no estimator update while cautious once a seal is known (the estimates stay at their priors until the
#: caution ends: the seal's stick-slip behind the slow slew taught b2 low)
D_SEAL_HOLD = 23
N_DCFG = 24

# polynomial rows: poly has shape (N_PROWS, W), zero padded
P_AM = 0  #: Am = Ac * Ao, padded to the Sylvester size n
P_AO = 1  #: observer polynomial Ao (monic)
P_F = 2  #: F in use (integrator factor included)
P_G = 3  #: G in use (Nyquist factor included)
P_FC = 4  #: candidate F of the last design attempt
P_GC = 5  #: candidate G of the last design attempt
P_WORK = 6  #: work: B' g of the robust check (the closed-loop polynomial tested is built in gj[1])
N_PROWS = 7

# history rows hh: shape (N_HH, W); column 0 is the most recent value
HH_Y = 0  #: y(t), y(t-1), ...: measured positions, mm (column 0 holds y(t) once this sample is in)
HH_R = 1  #: r(t), r(t-1), ...: references, mm
HH_UA = 2  #: u_a(t-1), u_a(t-2), ...: applied commands without the balance, kPa
HH_V = 3  #: v(t-1), v(t-2), ...: law outputs before saturation, kPa
HH_UP = 4  #: u'(t-1), u'(t-2), ...: applied commands, balance included, kPa (the regressor's)
HH_J = 5  #: J(t), J(t-1), ...: the preview's jumps summed, in preview time (the reference 2 + d ahead), mm
HH_JS = 6  #: the same for the spread jumps (D_JUMP_SPREAD), mm
N_HH = 7

# scalar state hist
H_K = 0  #: samples since reset
H_B2D = 1  #: b2 of the design in use (the preview's T = Am / b2)
H_DYPREV = 2  #: y'(t-1) = y(t-1) - y(t-2), mm per sample
H_GATED = 3  #: estimator updates skipped by the stuck gate since reset
H_Q = 4  #: the law's reference q last sample (slewed while cautious; the preview's smooth part), mm
H_TRAVEL = 5  #: distance the slewed reference has travelled since reset (mm)
H_CAUTIOUS = 6  #: 1.0 while the cautious start's slew limit holds
H_STARTED = 7  #: 1.0 once str_start took a first measurement (the histories start at it)
H_QPREV = 8  #: the law's reference q two samples ago, mm
H_TPREV = 9  #: the target last sample (r, or r ahead with the preview; slewed while cautious), mm
H_JUMP = 10  #: J: the preview's jumps summed (mm); q = target - J is the smooth part
H_DESIGN_OK = 11  #: 1.0 when the last design attempt was accepted
H_REJECTED = 12  #: rejected design attempts since reset
H_REASON = 13  #: code of the last rejection (REASON_*), 0 if none yet
H_BAL = 14  #: balance Bp in use, kPa
H_KAPPA = 15  #: conditioning measure of the last design attempt
H_ACCEPTED = 16  #: accepted design attempts since reset
H_V0 = 17  #: v(t) of this sample (before balance and clipping), kPa
H_WINDOW = 18  #: consecutive measured samples since reset or the last gap (str_gap)
H_LAST_REJECT_K = 19  #: sample index of the most recent rejected design (-1: none)
H_PREVIEWED = 20  #: 1.0 when the last sample had a preview (the first one's offset is a jump)
H_SEAL_RUN = 21  #: the stuck gate's consecutive skips, latched at SEAL_EVIDENCE_SAMPLES (a seal known)
H_HANDBACK = 22  #: 1.0: a fill after the first step ends the caution once a seal is known (handback_ends_caution)
H_GAP = 23  #: while cautious: the target minus the slewed reference last sample (mm; 0: met; its sign: the side)
H_JUMP_S = 24  #: the spread jumps summed (D_JUMP_SPREAD), mm; q = target - J - J_s
N_HIST = 25

REASON_OK = 0
REASON_GAIN = 1  #: b2 <= 0 or a1, b2 not finite
REASON_SINGULAR = 2  #: zero pivot in the elimination
REASON_CONDITION = 3  #: kappa > max_condition
REASON_UNSTABLE_F = 4  #: a root of F on or outside |z| = radius
REASON_NONFINITE = 5  #: F or G not finite
REASON_FRAGILE = 6  #: the closed loop is unstable for b2 scaled by the robust band
REASONS = {
    REASON_OK: "ok",
    REASON_GAIN: "b2 <= 0 or non-finite estimate",
    REASON_SINGULAR: "singular Sylvester matrix",
    REASON_CONDITION: "ill-conditioned Sylvester matrix",
    REASON_UNSTABLE_F: "unstable controller polynomial F",
    REASON_NONFINITE: "non-finite design",
    REASON_FRAGILE: "closed loop unstable for b2 within the robust band",
}


def degrees(nyquist_zero: bool, delay_samples: int, integral: bool) -> tuple[int, int]:
    """(deg A', deg B') of the design: A' = A (1 - z^-1)^integral, B' = b2 z^-(2+d) (1 + z^-1)^nyq."""
    return 2 + int(bool(integral)), 2 + int(delay_samples) + int(bool(nyquist_zero))


@njit()
def schur_stable(c: FloatArray, m: int, radius: float, w: FloatArray) -> bool:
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


@njit()
def str_design(  # noqa: C901 - docs/control.md's numbered steps in one kernel, as the C core has them
    a1: float, b2: float, poly: FloatArray, dcfg: FloatArray, gj: FloatArray
) -> tuple[int, float]:
    """Solve F' A' + g B' = Am for the estimate (a1, b2): (code, kappa).

    A' = (1 - z^-1)(1 + a1 z^-1) [(1 - z^-1)],  B' = b2 z^-(2+d) [(1 + z^-1)]; F = F' [(1 - z^-1)],
    G = g [(1 + z^-1)] (brackets: with integral action / with the Nyquist zero).  Writes the
    candidate into poly[P_FC], poly[P_GC].  Steps (docs/control.md, "design"):
      1. b2 > 0 and a1, b2 finite, else REASON_GAIN
      2. S~ = Sylvester matrix of A'/||A'||_1 and B'/||B'||_1, n = deg A' + deg B'
      3. Gauss–Jordan with partial pivoting on [S~ | Am | I]: zero pivot -> REASON_SINGULAR
      4. kappa = ||S~||_1 ||S~^-1||_1 > max_condition -> REASON_CONDITION
      5. F' = x[:nb] / ||A'||_1, g = x[nb:] / ||B'||_1; non-finite -> REASON_NONFINITE
      6. Schur–Cohn–Jury on F' with the radius -> REASON_UNSTABLE_F
      7. robust band (if on): Am + (k - 1) B' g Schur stable for k = band_lo and band_hi,
         i.e. the loop stays stable when the true b2 is k times the estimate -> REASON_FRAGILE
      8. F = F' (1 - z^-1) with integral action, G = g (1 + z^-1) with the Nyquist zero
    """
    fc = poly[P_FC]
    gc = poly[P_GC]
    for i in range(W):
        fc[i] = 0.0
        gc[i] = 0.0
    if not (b2 > 0.0) or not math.isfinite(a1) or not math.isfinite(b2):
        return REASON_GAIN, math.inf
    nyq = dcfg[D_NYQ] != 0.0
    integ = dcfg[D_INTEGRAL] != 0.0
    d = int(dcfg[D_DELAY])
    na = 3 if integ else 2
    nb = 2 + d + (1 if nyq else 0)
    n = na + nb
    w = 2 * n + 1
    # A' coefficients (ascending powers), scaled by their 1-norm
    ap = gj[n]  # a free row of the work matrix (rows n.. are unused by the elimination)
    for i in range(W):
        ap[i] = 0.0
    ap[0] = 1.0
    ap[1] = a1 - 1.0
    ap[2] = -a1
    if integ:  # (1 - z^-1) times the above, in place from the top
        ap[3] = -ap[2]
        ap[2] = ap[2] - ap[1]
        ap[1] = ap[1] - 1.0
    sa = 0.0
    for i in range(na + 1):
        sa += abs(ap[i])
    sb = 2.0 * b2 if nyq else b2
    bn = b2 / sb  # the non-zero coefficients of B' / ||B'||_1: b2 z^-(2+d) [+ b2 z^-(3+d)]
    for i in range(n):
        for j in range(w):
            gj[i, j] = 0.0
    for j in range(nb):
        for i in range(na + 1):
            gj[j + i, j] = ap[i] / sa
    for j in range(na):
        gj[j + 2 + d, nb + j] = bn
        if nyq:
            gj[j + 3 + d, nb + j] = bn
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
    for j in range(na):
        gc[j] = gj[nb + j, n] / sb
    for j in range(W):
        if not math.isfinite(fc[j]) or not math.isfinite(gc[j]):
            return REASON_NONFINITE, kappa
    # F' is monic here (A'[0] = 1, B'[0] = 0 force f0 = Am[0] = 1); the test divides by it anyway.
    if not schur_stable(fc, nb - 1, dcfg[D_RADIUS], gj[0]):
        return REASON_UNSTABLE_F, kappa
    if dcfg[D_BAND_LO] > 0.0:
        # B' g (length n) in the work row: the closed loop with b2 x k is Am + (k - 1) B' g
        bg = poly[P_WORK]
        for i in range(W):
            bg[i] = 0.0
        for j in range(na):
            bg[j + 2 + d] += b2 * gc[j]
            if nyq:
                bg[j + 3 + d] += b2 * gc[j]
        for side in range(2):
            kb = dcfg[D_BAND_LO] if side == 0 else dcfg[D_BAND_HI]
            cl = gj[1]
            for i in range(n):
                cl[i] = am[i] + (kb - 1.0) * bg[i]
            if not schur_stable(cl, n - 1, 1.0, gj[2]):
                return REASON_FRAGILE, kappa
    if integ:  # F = F' (1 - z^-1), from the top
        fc[nb] = -fc[nb - 1]
        for j in range(nb - 1, 0, -1):
            fc[j] = fc[j] - fc[j - 1]
    if nyq:  # G = g (1 + z^-1), from the top
        gc[na] = gc[na - 1]
        for j in range(na - 1, 0, -1):
            gc[j] = gc[j] + gc[j - 1]
    return REASON_OK, kappa


@njit()
def _project_balance(V: FloatArray, M: FloatArray, dcfg: FloatArray, b2: float) -> None:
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


@njit()
def _shift_in(row: FloatArray, value: float) -> None:
    """row[W-1..1] = row[W-2..0]; row[0] = value (newest first)."""
    for i in range(W - 1, 0, -1):
        row[i] = row[i - 1]
    row[0] = value


@njit()
def reference_gain(G: FloatArray, ao: FloatArray) -> float:
    """G(1) / Ao(1), the gain of the robust reference response T = Ao G(1) / Ao(1) (summed in index order, as
    the C core's reference_gain)."""
    gsum = 0.0
    aosum = 0.0
    for i in range(W):
        gsum += G[i]
        aosum += ao[i]
    return gsum / aosum


@njit()
def str_step(  # noqa: C901 - docs/control.md's numbered steps in one kernel, as the C core has them
    V: FloatArray,
    M: FloatArray,
    rcfg: FloatArray,
    stats: FloatArray,
    dcfg: FloatArray,
    poly: FloatArray,
    gj: FloatArray,
    hist: FloatArray,
    hh: FloatArray,
    r: float,
    y: float,
    ra: float,
    fr: FloatArray,
) -> float:
    """One sample of the self-tuning controller: estimate, redesign, control law, clip -> u' (kPa).

    `ra` is the reference 2 + d samples ahead (used with the preview, D_PREVIEW; else ignored); NaN: none
    this sample (a caller without a preview gets the law without it).  `fr` is the friction compensation's
    array (`friction_comp`, issue 22; off: c = 0 and the step is the one without it).

    Steps (docs/control.md, "self-tuning step"):
      0. k == 0: the position and reference histories are filled with y (at rest before the run)
      1. w >= 1: y'(t) = y - y(t-1)   (w: consecutive measured samples, see str_gap)
      2. w >= 2 + d: RLS update on phi = [y'(t-1), u'(t-2-d), 1], target y'(t)   (eqs. 11, 13, 14);
         none while stuck, nor with D_SEAL_HOLD while cautious once a seal is known
         if the update was applied: balance projection, then redesign (eq. 15) with
         a1 = -theta1, b2 = theta2; accept F, G only when the design passes every guard
         (a refused design keeps the last accepted one); Bp = -theta3 / theta2 (eq. 12)
      3. the target: ra with the preview, else r; while cautious (D_SLEW > 0) it moves at most D_SLEW
         per sample (STUCK_SLEW_FACTOR x D_SLEW once the stuck gate has skipped an update, D_SEAL_SLEW once a
         seal is known, both until three times D_TRUST_TRAVEL) or to a target
         that passed it since the last sample within CROSSING_REACH of those steps (H_GAP changed sign: met
         between the samples), and the caution ends once it has travelled D_TRUST_TRAVEL and met the
         reference, or three times as far once the jump left, times the reference response's gain, fits the
         command room on the other side of the balance (the ±15 mm lockstep trip, issues 21/22; the full slew from
         three times as far);
         with the preview, a change of the target beyond the smooth part's own motion by more than
         D_AUTHORITY b2 x the command room is a jump, summed into J; the law's reference q = target - J
         (without the preview q = target); with D_JUMP_SPREAD and a seal known, a jump of at most
         D_JUMP_SPREAD_MAX from a standing q is summed into J_s instead (q = target - J - J_s); shift y, q (and
         J, J_s) into their histories; T = Am / b2 of the design in use (preview), Ao G(1) / Ao(1) (two degrees
         of freedom) or T = G
      4. v = T q - G y + (Ao - F) u_a - (Ao - 1) v   (anti-windup form; else F v = T q - G y); with the
         preview also + Ao G(1) / Ao(1) J(t - 2 - d): the jumps get the robust reference response (J_s: on the
         mean of J_s(t - 2 - d + lead - j), j = 0..n, n = D_JUMP_SPREAD, lead = (n + 1) // 2)
      5. friction compensation c = friction_step(fr, target, y, y', v) (issue 22, `friction_comp`)
      6. u' = clip(v + Bp + c) (eq. 3); u_a = u' - Bp - c; the regressor's u' - c; shift histories; k += 1
    """
    k = hist[H_K]
    w = hist[H_WINDOW]  # y' and the regressor need consecutive measured samples
    d = int(dcfg[D_DELAY])
    hy = hh[HH_Y]
    hr = hh[HH_R]
    hua = hh[HH_UA]
    hv = hh[HH_V]
    hup = hh[HH_UP]
    if k == 0.0 and hist[H_STARTED] == 0.0:  # at rest before the run: position y and reference y
        str_fill(hist, hh, y)
    dy = 0.0
    if w >= 1.0:
        dy = y - hy[0]
    if w >= 2.0 + d:
        phi = V[V_PHI]
        phi[0] = hist[H_DYPREV]
        phi[1] = hup[1 + d]
        phi[2] = 1.0
    # stuck: the load stood still over both samples of the regression while the model expected it to
    # move (seal friction holding it): such data fit no linear model, so the estimator skips them
    gate = dcfg[D_MOTION]
    stuck = False
    if gate > 0.0 and w >= 2.0 + d and abs(dy) < gate and abs(hist[H_DYPREV]) < gate:
        yhat = 0.0
        for i in range(3):
            yhat += V[V_S, i] * V[V_TH, i] * V[V_PHI, i]
        stuck = abs(yhat) >= gate
    hist[H_SEAL_RUN] = seal_evidence(hist[H_SEAL_RUN], stuck)
    # a seal known and the caution on: its slew is slower than the plant's, and the seal sticks and slips behind
    # it, so the estimator's data say the plant is slower than it is (b2 0.019-0.024 on the nominal lip seal against
    # 0.026-0.039 later; the first free step of an envelope square overshot 50 % median): no update until the
    # caution ends (D_SEAL_HOLD; benchmarks/early_steps.py, docs/control.md "The estimator
    # held while a seal's caution slews"); they stand where they were when the seal became known
    hold = dcfg[D_SEAL_HOLD] != 0.0 and hist[H_CAUTIOUS] != 0.0 and hist[H_SEAL_RUN] >= SEAL_EVIDENCE_SAMPLES
    if stuck:
        hist[H_GATED] += 1.0
    elif w >= 2.0 + d and not hold:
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
                for i in range(W):
                    poly[P_F, i] = poly[P_FC, i]
                    poly[P_G, i] = poly[P_GC, i]
                hist[H_B2D] = b2
                hist[H_DESIGN_OK] = 1.0
                hist[H_ACCEPTED] += 1.0
            else:
                hist[H_DESIGN_OK] = 0.0
                hist[H_REJECTED] += 1.0
                hist[H_REASON] = code
                hist[H_LAST_REJECT_K] = k
            if b2 > 0.0:
                hist[H_BAL] = -(s[2] * th[2]) / b2
    if w >= 1.0:
        hist[H_DYPREV] = dy
    preview = dcfg[D_PREVIEW] != 0.0 and not math.isnan(ra)
    target = ra if preview else r
    tp0 = hist[H_TPREV]
    if hist[H_CAUTIOUS] != 0.0:  # authority limited: the reference moves by small steps
        step = dcfg[D_SLEW]
        # seal friction has held the load: slower still, until three times the travel (then the full slew, so it
        # meets the reference given if the jump left does not fit the room: below)
        if hist[H_GATED] > 0.0 and hist[H_TRAVEL] < 3.0 * dcfg[D_TRUST_TRAVEL]:
            # once a seal is known, D_SEAL_SLEW instead: behind the quarter slew a seal's first 10 mm took 4 s,
            # sticking and slipping, and fine positioning pulsed the rest; at 40 mm/s (opt-in) the law lands it short
            if dcfg[D_SEAL_SLEW] > 0.0 and hist[H_SEAL_RUN] >= SEAL_EVIDENCE_SAMPLES:
                step = dcfg[D_SEAL_SLEW]
            else:
                step *= STUCK_SLEW_FACTOR
        tgt = min(tp0 + step, target) if target >= tp0 else max(tp0 - step, target)
        # a moving target that passed the slewed reference since the last sample met it between the samples
        # (CROSSING_REACH): the law's reference takes it, if it lies within reach
        if hist[H_GAP] * (target - tp0) < 0.0 and abs(target - tp0) <= CROSSING_REACH * step:
            tgt = target
        hist[H_GAP] = target - tgt
        hist[H_TRAVEL] += abs(tgt - tp0)
        # it ends once the reference has travelled far enough and met the reference given, or three times as far
        travel = hist[H_TRAVEL]
        if travel >= dcfg[D_TRUST_TRAVEL] and tgt == target:
            hist[H_CAUTIOUS] = 0.0
        elif travel >= 3.0 * dcfg[D_TRUST_TRAVEL]:
            # three times as far but not met: the law takes the gap left as one jump, its first command step the
            # reference response's gain times the gap (the ±15 mm lockstep trip of issues 21/22: 16 mm on a
            # seal-held lip seal, b2 2.5x low, u' 127 -> -196 kPa and the load on the bottom stop).  It ends only
            # once that step fits the command room on the other side of the balance: the braking after it asks
            # for as much of the opposite sign (down there: 256 kPa up to the valves' limit).  Until then the full
            # slew goes on, to meet the reference given (a plateau, a sine's crossing) if the jump never fits.
            kick = reference_gain(poly[P_G], poly[P_AO]) if preview or dcfg[D_SETPOINT] != 0.0 else poly[P_G, 0]
            du = kick * (target - tgt)
            brake = hist[H_BAL] - dcfg[D_ULO] if du > 0.0 else dcfg[D_UHI] - hist[H_BAL]
            if not abs(du) > max(brake, 0.0):
                hist[H_CAUTIOUS] = 0.0
    else:
        tgt = target
    q = tgt
    if preview:  # split the reference ahead: jumps (beyond what the valves give) and the smooth rest
        acc = math.inf
        if dcfg[D_AUTHORITY] > 0.0:  # b2 x the command room, mm per sample^2
            room = min(dcfg[D_UHI] - hist[H_BAL], hist[H_BAL] - dcfg[D_ULO])
            acc = dcfg[D_AUTHORITY] * hist[H_B2D] * max(room, 0.0)
        if dcfg[D_AMAX] > 0.0 and dcfg[D_AMAX] < acc:
            acc = dcfg[D_AMAX]
        e = (tgt - tp0) - (hist[H_Q] - hist[H_QPREV])  # the change beyond the smooth part's own motion
        if abs(e) > acc or hist[H_PREVIEWED] == 0.0:  # the first previewed sample: where the target stands is a jump
            # a seal known and the smooth reference standing (a square's step): the response spread (issue 22)
            seal = hist[H_SEAL_RUN] >= SEAL_EVIDENCE_SAMPLES
            if dcfg[D_JUMP_SPREAD] > 0.0 and seal and hist[H_Q] == hist[H_QPREV] and abs(e) <= dcfg[D_JUMP_SPREAD_MAX]:
                hist[H_JUMP_S] += e
            else:
                hist[H_JUMP] += e
        q = tgt - hist[H_JUMP] - hist[H_JUMP_S]
        _shift_in(hh[HH_J], hist[H_JUMP])
        _shift_in(hh[HH_JS], hist[H_JUMP_S])
        hist[H_PREVIEWED] = 1.0
    else:  # no preview this sample: the law without it, and no jumps pending
        hist[H_JUMP] = 0.0
        hist[H_JUMP_S] = 0.0
        _shift_in(hh[HH_J], 0.0)
        _shift_in(hh[HH_JS], 0.0)
        hist[H_PREVIEWED] = 0.0
    hist[H_TPREV] = tgt
    hist[H_QPREV] = hist[H_Q]
    hist[H_Q] = q
    _shift_in(hy, y)
    _shift_in(hr, q)
    bal = hist[H_BAL]
    F = poly[P_F]
    G = poly[P_G]
    ao = poly[P_AO]
    v = 0.0
    if preview:  # T = Am / b2: y follows q 2 + d samples later, i.e. r now (Tomizuka 1987: B has no zeros)
        am = poly[P_AM]
        tb = 1.0 / hist[H_B2D]
        for i in range(W):
            v += am[i] * tb * hr[i] - G[i] * hy[i]
        # the jumps take the robust reference response, T = Ao G(1) / Ao(1), at their own time (2 + d later)
        t0 = reference_gain(G, ao)
        h = 2 + d
        for i in range(W - h):
            v += ao[i] * t0 * hh[HH_J, h + i]
        spread = int(dcfg[D_JUMP_SPREAD])
        if spread > 0:  # the spread jumps: the mean of spread + 1 samples of J_s, from `lead` samples early
            lead = (spread + 1) // 2  # centred on the jump's own time: the preview knows it this early
            wj = t0 / (spread + 1)
            for i in range(W - h + lead - spread):
                js = 0.0
                for j in range(spread + 1):
                    js += hh[HH_JS, h - lead + i + j]
                v += ao[i] * wj * js
    elif dcfg[D_SETPOINT] != 0.0:
        t0 = reference_gain(G, ao)
        for i in range(W):
            v += ao[i] * t0 * hr[i] - G[i] * hy[i]
    else:
        for i in range(W):
            v += G[i] * (hr[i] - hy[i])
    if dcfg[D_ANTIWINDUP] != 0.0:
        for i in range(1, W):
            v += (ao[i] - F[i]) * hua[i - 1] - ao[i] * hv[i - 1]
    else:
        for i in range(1, W):
            v -= F[i] * hv[i - 1]
    fc = friction_step(fr, tgt, y, dy, v)  # issue 22: 0 when off
    up: float = v + bal + fc
    if up < dcfg[D_ULO]:
        up = dcfg[D_ULO]
    elif up > dcfg[D_UHI]:
        up = dcfg[D_UHI]
    hist[H_V0] = v
    _shift_in(hua, up - bal - fc)
    _shift_in(hv, v)
    _shift_in(hup, up - fc)  # the regressor's command: what acts against the friction left
    hist[H_K] = k + 1.0
    hist[H_WINDOW] = w + 1.0
    return up


@njit()
def str_fill(hist: FloatArray, hh: FloatArray, y: float) -> None:
    """The position and reference histories at `y` (the load at rest there before the run), q = y.

    After the first step (fine positioning's hand-back, `SelfTuningController._resume`) with a seal known
    (`seal_caution.seal_evidence`), it also ends the cautious start (`seal_caution`; H_HANDBACK set)."""
    for i in range(W):
        hh[HH_Y, i] = y
        hh[HH_R, i] = y
        hh[HH_J, i] = 0.0
        hh[HH_JS, i] = 0.0
    hist[H_JUMP] = 0.0
    hist[H_JUMP_S] = 0.0
    hist[H_GAP] = 0.0  # the slewed reference starts at y: no side yet
    # after the first step this is fine positioning's hand-back: with a seal known it ends the caution (issue 22)
    if hist[H_HANDBACK] != 0.0:
        hist[H_CAUTIOUS] = caution_after_fill(hist[H_CAUTIOUS], hist[H_K], hist[H_SEAL_RUN])
    hist[H_Q] = y
    hist[H_QPREV] = y
    hist[H_TPREV] = y


@njit()
def str_start(hist: FloatArray, hh: FloatArray, dcfg: FloatArray, y: float, balance_kpa: float) -> None:
    """Before the first step (issue 21): the histories at the measured position `y`; a finite
    `balance_kpa` (what the valves hold now) becomes the balance in use.  The RLS's d = -b2 Bp is the
    caller's to set (it owns the estimator)."""
    str_fill(hist, hh, y)
    hist[H_STARTED] = 1.0
    if math.isfinite(balance_kpa):
        b = balance_kpa
        if dcfg[D_PROJECT_BAL] != 0.0:
            b = min(max(b, dcfg[D_BLO]), dcfg[D_BHI])
        hist[H_BAL] = b


@njit()
def str_gap(hist: FloatArray) -> None:
    """A sample passed without a measurement: restart the estimator's data window.

    y'(t) and the regressor [y'(t-1), u'(t-2-d), 1] need consecutive measured samples, so the
    next 2 + d steps make no RLS update; estimates, covariance, design and the law's memory
    are kept.
    """
    hist[H_WINDOW] = 0.0

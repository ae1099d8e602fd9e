r"""The SOCP of the joint Q/L synthesis for one Q-filter, its grids and its diagnostic.

For a fixed zero-phase ``Q`` the taps ``l`` of the learning filter solve one second-order
cone program (:func:`_solve_taps`; the problem is stated in
:mod:`liftedilc.synthesis.robust_design`): every member's robust constraint
``|Q| (|1 - g_m L| + W |g_m L| + r |L|) <= rho_d`` on a frequency grid and at the points
of a measured FRF, the task-band objective, ``|L| <= max_gain``. The grid starts denser
near lightly damped poles and zeros (:func:`_initial_grid`). :func:`diagnose` solves the
same constraints as ``min max f_m`` (no objective in the band): its optimum is the
smallest robust level any ``L`` of these taps reaches on the grid, and its maximizer the
member and frequency that limit the candidate.
"""

from __future__ import annotations

import control as ct
import cvxpy as cp
import numpy as np
import scipy.signal as sig

from liftedilc._validate import as_int
from liftedilc.operators.frequency import realization_frequency_response, realization_responses
from liftedilc.operators.statespace import invariant_zeros, realization
from liftedilc.uncertainty import shared_envelope

from .solve import _solve

#: Damping ratio down to which lightly damped poles and zeros get extra grid points.
LIGHT_DAMPING_MIN = 1e-3

#: Members (all delays of each) in the diagnostic problem; beyond, the nominal plant only
#: (with the measured FRF, if any).
DIAGNOSE_MEMBERS = 64

#: A member's point joins the SOCP's working set when its ``f_m`` at the current taps is
#: within this of the design margin (:func:`_solve_taps`); the points left out end with
#: ``f_m <= margin - WORKING_SET_BAND``, strictly inactive.
WORKING_SET_BAND = 0.1

#: Solves on a growing working set before :func:`_solve_taps` builds every point.
WORKING_SET_ROUNDS = 12

#: Below this many member points (after the ones implied by ``|L| <= max_gain``) the SOCP
#: is built on every point at once: it is fast, and it returns the point of the optimal
#: face the full problem's interior-point path ends at (a working set ends at another one
#: where the optimum is not unique, e.g. taps that only the Q-filtered band sees).
WORKING_SET_MIN_POINTS = 4096


# -----------------------------------------------------------------------------------------
# grids
# -----------------------------------------------------------------------------------------
def _resonance_points(reals, dt: float) -> np.ndarray:
    """Extra frequencies at lightly damped poles and zeros: ``w_n (1 +- k zeta)``."""
    pts = []
    for real in reals:
        roots = np.concatenate([real.poles(), _zeros(real)])
        for z in roots:
            if abs(z) < 1e-12 or abs(abs(z) - 1) > 0.5:
                continue
            s = np.log(z) / dt                       # continuous equivalent
            wn = abs(s)
            if wn == 0 or s.imag <= 0:
                continue
            zeta = max(-s.real / wn, LIGHT_DAMPING_MIN)
            if zeta >= 0.2:
                continue
            w = wn * dt * (1 + zeta * np.array([-3, -1.5, -0.5, 0, 0.5, 1.5, 3]))
            pts.append(w[(w > 0) & (w < np.pi)])
    return np.concatenate(pts) if pts else np.zeros(0)


def _zeros(real) -> np.ndarray:
    try:
        return np.asarray(invariant_zeros(real), dtype=complex)
    except (ValueError, np.linalg.LinAlgError):  # zeros are only a grid hint
        return np.zeros(0, dtype=complex)


def _q_abs(F: ct.TransferFunction, omega: np.ndarray) -> np.ndarray:
    """``|Q(e^{jw})| = |F(e^{jw})|^2`` of the zero-phase filter, exactly (not truncated)."""
    num, den = (np.ravel(v) for v in ct.tfdata(F)[:2])
    _, h = sig.freqz(num, den, worN=np.asarray(omega, dtype=float))
    return np.abs(h) ** 2


def _initial_grid(grid: int, reals, dt: float, band: tuple[float, float]) -> np.ndarray:
    w = np.linspace(0.0, np.pi, as_int(grid, "grid", minimum=16))
    # Logarithmic points resolve the low band where the bearing's loop lives.
    wlog = np.geomspace(max(band[0] * 2 * np.pi * dt, 1e-6), np.pi, grid // 2)
    return np.unique(np.concatenate([w, wlog, _resonance_points(reals, dt)]))


# -----------------------------------------------------------------------------------------
# one SOCP for a fixed Q
# -----------------------------------------------------------------------------------------
def _responses(members, omega: np.ndarray):
    """``g_m(w) e^{-jwd}`` for every exactly checked member, stacked (members x points).

    A plant's response is computed once for all its delays (members share realizations).
    """
    cache, out = {}, []
    for real, d in members:
        if id(real) not in cache:
            cache[id(real)] = realization_frequency_response(real, omega)
        out.append(cache[id(real)] * np.exp(-1j * omega * d))
    return np.array(out)


def _dense_responses(members, omega: np.ndarray):
    """:func:`_responses` on a dense grid, by the complex Schur form
    (:func:`~liftedilc.operators.frequency.realization_responses`, a fifth of the work
    per point): the dense screen's responses, computed once per synthesis."""
    idx, reals = {}, []
    for real, _ in members:
        if id(real) not in idx:
            idx[id(real)] = len(reals)
            reals.append(real)
    resp = realization_responses(reals, omega)
    phase = {d: np.exp(-1j * omega * d) for d in {d for _, d in members}}
    return np.array([resp[idx[id(real)]] * phase[d] for real, d in members])


def _weight_on(weight, omega: np.ndarray, shared: dict | None = None) -> np.ndarray:
    """``|W|`` on ``omega``; ``shared``: a dict kept for one ``omega`` (tables with the same
    frequencies share their envelope index through it)."""
    if weight is None:
        return np.zeros(omega.size)
    if weight.is_table:
        if shared is None:
            return weight.envelope(omega, omega)
        return shared_envelope(weight, omega, omega, shared, "points")
    s = weight.weight
    return np.abs(realization_frequency_response(realization(s.A, s.B, s.C, s.D), omega))


def _cones(l, E, q_abs, g, Wm, Rm, bound, max_gain, prune: float | None) -> list:
    """Cones of ``|Q| (|1 - g L| + W |g L| + R |L|) <= bound`` at the rows of ``E``.

    ``bound``: the design margin (a number) or the variable of the diagnostic problem;
    ``prune``: drop the points where ``|L| <= max_gain`` already implies the constraint at
    that level (``None``: keep every point).
    """
    keep = q_abs > 1e-12 * q_abs.max()
    if max_gain is not None and prune is not None:
        # Where |Q| (1 + |G_m| max_gain (1 + |W|)) <= margin the robust constraint is
        # implied by |L| <= max_gain (imposed at every grid point): drop it.
        keep &= q_abs * (1 + np.abs(g) * max_gain * (1 + Wm) + Rm * max_gain) > prune
    if not keep.any():
        return []
    A = (g[:, None] * E)[keep]                                # G_m L = A l
    qa = q_abs[keep]
    if isinstance(bound, cp.Expression):
        # The diagnostic's bound is a variable: scale the cones by |Q| (not the bound by
        # 1/|Q|, which is huge where Q rolls off).
        s1 = cp.Variable(A.shape[0])
        s2 = cp.Variable(A.shape[0])
        s3 = cp.Variable(A.shape[0])
        Ek = E[keep]
        return [cp.SOC(s1, cp.vstack([1 - A.real @ l, -A.imag @ l]), axis=0),
                cp.SOC(s2, cp.vstack([A.real @ l, A.imag @ l]), axis=0),
                cp.SOC(s3, cp.vstack([Ek.real @ l, Ek.imag @ l]), axis=0),
                cp.multiply(qa, s1 + cp.multiply(Wm[keep], s2) + cp.multiply(Rm[keep], s3))
                <= bound]
    if not np.any(Wm[keep]) and not np.any(Rm[keep]):
        # No disk: |1 - A l| <= bound / |Q|, one cone per point and no slacks.
        return [cp.SOC(bound / qa, cp.vstack([1 - A.real @ l, -A.imag @ l]), axis=0)]
    # |Q| (|1 - A l| + |W| |A l|) <= bound, as two cones per point.
    s1 = cp.Variable(A.shape[0])
    s2 = cp.Variable(A.shape[0])
    cons = [cp.SOC(s1, cp.vstack([1 - A.real @ l, -A.imag @ l]), axis=0),
            cp.SOC(s2, cp.vstack([A.real @ l, A.imag @ l]), axis=0)]
    lhs = s1 + cp.multiply(Wm[keep], s2)
    if np.any(Rm[keep]):
        # An additive disk |g - g_m| <= r (a covered cell, a measured FRF) adds |Q| r |L|.
        Ek = E[keep]
        s3 = cp.Variable(Ek.shape[0])
        cons.append(cp.SOC(s3, cp.vstack([Ek.real @ l, Ek.imag @ l]), axis=0))
        lhs = lhs + cp.multiply(Rm[keep], s3)
    cons.append(cp.multiply(qa, lhs) <= bound)
    return cons


def _implied_free(q_abs, Gm, Wabs, Rabs, margin: float, max_gain) -> np.ndarray:
    """Per member and point: whether the robust constraint is not implied by ``|L| <=
    max_gain`` (and ``|Q|`` is not negligible), i.e. whether the SOCP needs its cone."""
    keep = np.broadcast_to(q_abs > 1e-12 * q_abs.max(), Gm.shape)
    if max_gain is None:
        return keep.copy()
    # Where |Q| (1 + |G_m| max_gain (1 + |W|) + r max_gain) <= margin the robust constraint
    # is implied by |L| <= max_gain (imposed at every grid point).
    return keep & (q_abs * (1 + np.abs(Gm) * max_gain * (1 + Wabs) + Rabs * max_gain) > margin)


def _robust_values(q_abs, Gm, Wabs, Rabs, E, taps) -> np.ndarray:
    """``f_m = |Q| (|1 - G_m L| + |W| |G_m L| + r |L|)`` per member and point of ``E``."""
    Lw = E @ taps
    GL = Gm * Lw
    return q_abs * (np.abs(1 - GL) + Wabs * np.abs(GL) + Rabs * np.abs(Lw))


def _shared_cones(l, E, q_abs, Gm, Wabs, Rabs, margin: float, max_gain,
                  points: np.ndarray | None = None) -> list:
    """The members' cones ``|Q| (|1 - G_m L| + |W| |G_m L| + r |L|) <= margin`` on ``E``.

    ``|G_m L| = |g_m| |L|`` at each point, so both disk terms are ``(|W| |g_m| + r) |L|``:
    one cone ``|L(w)| <= s(w)`` per frequency, shared by every member, and per member and
    point one cone ``|Q| |1 - G_m L| <= margin - |Q| c_m s`` (an affine radius, no slack;
    scaled by ``|Q| <= 1``, which keeps Clarabel's status "optimal" where ``margin / |Q|``
    would not). The same feasible set of taps as a cone per term and member with slacks
    (:func:`_cones`; tests/test_robust_design.py), a third of the cones and a thirtieth of
    the variables: on the bearing's last SOCP (26 members, 1176 frequencies) 8.6 s of
    Clarabel instead of 27.5 s, the same optimum to 1e-11 and taps to 5e-7 (measured).
    ``points``: per member the points whose cone is built (default: every point the
    constraint ``|L| <= max_gain`` does not already imply, :func:`_implied_free`).
    """
    cons, disks, need = [], [], np.zeros(E.shape[0], dtype=bool)
    if points is None:
        points = _implied_free(q_abs, Gm, Wabs, Rabs, margin, max_gain)
    for g, Wm, Rm, keep in zip(Gm, Wabs, Rabs, points, strict=True):
        if not keep.any():
            continue
        A = (g[:, None] * E)[keep]                                # G_m L = A l
        qa = q_abs[keep]
        coef = Wm[keep] * np.abs(g[keep]) + Rm[keep]
        if not np.any(coef):
            # No disk: |1 - A l| <= margin / |Q|, one cone per point and no slacks.
            cons.append(cp.SOC(margin / qa, cp.vstack([1 - A.real @ l, -A.imag @ l]),
                               axis=0))
            continue
        disks.append((np.flatnonzero(keep), qa, coef, A))
        need |= keep
    if disks:
        pos = np.cumsum(need) - 1                  # grid index -> entry of s
        En = E[need]
        s_l = cp.Variable(En.shape[0])
        cons.append(cp.SOC(s_l, cp.vstack([En.real @ l, En.imag @ l]), axis=0))
        # Every member's cones in one constraint (members in order, points in order): the
        # same cones as one constraint per member, a fraction of cvxpy's compile time.
        idx = np.concatenate([pos[i] for i, _, _, _ in disks])
        qa = np.concatenate([q for _, q, _, _ in disks])
        qc = np.concatenate([q * c for _, q, c, _ in disks])
        A = np.concatenate([a for _, _, _, a in disks])
        cons.append(cp.SOC(margin - cp.multiply(qc, s_l[idx]),
                           cp.vstack([qa - (qa[:, None] * A.real) @ l,
                                      -(qa[:, None] * A.imag) @ l]), axis=0))
    return cons


def _solve_taps(q_abs, Gm, Wabs, omega, band_mask, n_taps, lead, margin, max_gain,
                options, stats, Rabs=None, frf=None, diagnose: bool = False, start=None):
    """The taps of ``L`` for one Q (module docs); ``frf``: a measured FRF's points
    ``(omega, |Q|, g, W, radius)``, constrained like a member.

    The members' cones are built on a working set of points only (an exchange over the
    points of each member): the points where ``f_m`` at the taps ``start`` (the previous
    round's design; ``None``: no point) is within :data:`WORKING_SET_BAND` of the margin;
    after each solve every point of every member is evaluated, those within the band
    join, and the SOCP is solved again until every point left out has ``f_m <= margin -
    WORKING_SET_BAND``. The reduced problem is a relaxation of the full one whose optimum
    satisfies every dropped constraint (strictly), so it is the full problem's optimum
    (to the solver's accuracy; on the bearing's last round, 26 members x 1176 points,
    1193 of 30576 member points built, two solves of 1.5 s of Clarabel instead of one of
    ~10 s). Where the optimum is not unique (taps that only directions where ``|Q|`` is
    tiny see) the point reached on the optimal face depends on the cones built, as it
    depends on their order in the full problem: the bearing's taps move by 1.3e-6 of the
    largest when the full problem lists its members in reverse, by 8e-8 with the working
    set (measured; objective equal to 1e-9). After :data:`WORKING_SET_ROUNDS` solves
    without that, the full problem is solved; below :data:`WORKING_SET_MIN_POINTS` it is
    solved at once.

    ``diagnose``: instead, minimize the largest ``f_m`` over the members and the FRF (no
    task-band objective) and return ``(taps, that minimum)``: no ``L`` of these taps
    does better on this grid, so a minimum above the margin refutes the candidate there.
    """
    E = np.exp(-1j * np.outer(omega, np.arange(n_taps) - lead))     # L(w) = E l
    Wabs = np.broadcast_to(Wabs, (len(Gm), omega.size))
    Rabs = np.broadcast_to(0.0 if Rabs is None else Rabs, (len(Gm), omega.size))
    args = (q_abs, Gm, Wabs, omega, band_mask, E, lead, margin, max_gain, options, stats,
            Rabs, frf, diagnose)
    if diagnose:
        return _solve_on(*args, None)
    free = _implied_free(q_abs, Gm, Wabs, Rabs, margin, max_gain)
    if np.count_nonzero(free) < WORKING_SET_MIN_POINTS:
        return _solve_on(*args, free)
    level = margin - WORKING_SET_BAND
    work = (np.zeros(free.shape, dtype=bool) if start is None
            else free & (_robust_values(q_abs, Gm, Wabs, Rabs, E, start) > level))
    for _ in range(WORKING_SET_ROUNDS):
        taps = _solve_on(*args, work)
        new = free & ~work & (_robust_values(q_abs, Gm, Wabs, Rabs, E, taps) > level)
        if not new.any():
            return taps
        work |= new
    return _solve_on(*args, free)


def _solve_on(q_abs, Gm, Wabs, omega, band_mask, E, lead, margin, max_gain, options, stats,
              Rabs, frf, diagnose: bool, points):
    """One SOCP of :func:`_solve_taps`, the members' cones at ``points`` (member x point;
    ``None`` with ``diagnose``)."""
    l = cp.Variable(E.shape[1])
    t = cp.Variable()
    # The diagnostic drops the points that cannot reach half the margin (for any L with
    # |L| <= max_gain): its optimum matters only above the margin.
    bound, prune = (t, 0.5 * margin) if diagnose else (margin, margin)
    cons = []
    if diagnose:
        for g, Wm, Rm in zip(Gm, Wabs, Rabs, strict=True):
            cons += _cones(l, E, q_abs, g, Wm, Rm, bound, max_gain, prune)
    else:
        cons += _shared_cones(l, E, q_abs, Gm, Wabs, Rabs, margin, max_gain, points)
    if frf is not None:
        om_f, q_f, g_f, W_f, R_f = frf
        E_f = np.exp(-1j * np.outer(om_f, np.arange(E.shape[1]) - lead))
        cons += _cones(l, E_f, q_f, g_f, W_f, R_f, bound, max_gain, prune)
        if max_gain is not None:
            cons.append(cp.SOC(max_gain * np.ones(om_f.size),
                               cp.vstack([E_f.real @ l, E_f.imag @ l]), axis=0))
    if not diagnose:
        g0 = Gm[0]
        Ab = (g0[:, None] * E)[band_mask]
        qb = q_abs[band_mask]
        cons.append(cp.SOC(t * np.ones(Ab.shape[0]),
                           cp.vstack([cp.multiply(qb, 1 - Ab.real @ l),
                                      cp.multiply(qb, -Ab.imag @ l)]), axis=0))
    if max_gain is not None:
        cons.append(cp.SOC(max_gain * np.ones(omega.size),
                           cp.vstack([E.real @ l, E.imag @ l]), axis=0))
    prob = cp.Problem(cp.Minimize(t), cons)
    _solve(prob, stats, options, l)
    taps = np.asarray(l.value, dtype=float)
    return (taps, float(t.value)) if diagnose else taps


def _dense_screen(F, dense, Wabs, taps, lead, level: float, Rabs=None):
    """Per member, the largest ``f_m`` on a dense uniform grid, and where it exceeds ``level``.

    ``dense = (w, responses)`` with the members' responses on the grid (computed once per
    synthesis). Returns ``(peaks, frequencies)``: the grid maximum of ``f_m`` for every
    member, and the frequencies of all local maxima above ``level`` (any member). A cheap
    screen only; the proof is :func:`~liftedilc.robust.robust_condition`.
    """
    w, resp = dense
    q = _q_abs(F, w)
    Lw = np.exp(-1j * np.outer(w, np.arange(taps.size) - lead)) @ taps
    peaks, found = [], []
    Rabs = np.broadcast_to(0.0 if Rabs is None else Rabs, resp.shape)
    for g, Wm, Rm in zip(resp, np.broadcast_to(Wabs, resp.shape), Rabs, strict=True):
        f = q * (np.abs(1 - g * Lw) + Wm * np.abs(g * Lw) + Rm * np.abs(Lw))
        loc = np.flatnonzero((f[1:-1] >= f[:-2]) & (f[1:-1] >= f[2:])) + 1
        loc = np.concatenate([loc, [0, w.size - 1]])
        peaks.append(float(f.max()))
        found.append(w[loc[f[loc] > level]])
    return np.array(peaks), (np.unique(np.concatenate(found)) if found else np.zeros(0))


def diagnose(q_abs, omega, members, Wabs, Rabs, frf, n_taps, lead, margin, max_gain,
             options, stats, labels) -> dict:
    """The smallest ``max f_m`` over ``L`` for this Q on ``omega``, and where it is set.

    Solves ``min_l max_m f_m`` with ``f_m = |Q| (|1 - g_m L| + W |g_m L| + r |L|)`` over
    the members on ``omega`` and the measured FRF's points (no task-band objective), then
    reports the member and frequency of the largest ``f_m`` at the optimum.

    Parameters
    ----------
    q_abs : ndarray, shape (n_omega,)
        ``|Q(e^{jw})|`` of the candidate Q-filter on ``omega``.
    omega : ndarray, shape (n_omega,)
        Frequency grid, rad/sample, in ``(0, pi]``.
    members : list of (Realization, int)
        ``(realization, delay)`` of every member checked, delay in samples.
    Wabs : float or ndarray, broadcastable to (n_members, n_omega)
        Multiplicative-uncertainty weight ``|W(e^{jw})|`` per member and frequency.
    Rabs : ndarray, broadcastable to (n_members, n_omega), or None
        Additive radius ``r`` per member and frequency (``None``: zero).
    frf : tuple of five ndarrays or None
        A measured FRF's points ``(omega, |Q|, g, W, radius)``, constrained like a member
        (the FRF block of :func:`_solve_taps`), or ``None``.
    n_taps : int
        Number of taps of the learning filter ``L``.
    lead : int
        Its lead in samples: tap ``k`` multiplies ``e^{-jw (k - lead)}``.
    margin : float
        The robust level sought; points that cannot reach ``margin / 2`` for any
        ``|L| <= max_gain`` are dropped from the problem.
    max_gain : float or None
        Bound on ``|L(e^{jw})|`` (``None``: unbounded).
    options : dict
        Keyword options for Clarabel (through ``cvxpy.Problem.solve``).
    stats : _StatsAccumulator
        Collects solver statuses, iterations and times.
    labels : list of str
        A name per member, in the order of ``members``.

    Returns
    -------
    dict
        ``"value"``: the optimum (no ``L`` of these taps does better on this grid);
        ``"label"``: the member (or ``"the measured FRF"``) where ``f`` peaks at the
        optimum; ``"omega"``: that frequency, rad/sample; ``"f"``: that member's ``f`` on
        its grid; ``"i"``: its index in ``members`` (``-1`` for the FRF); ``"grid"``: the
        frequencies of ``"f"`` (``omega``, or the FRF's when it limits).

    Raises
    ------
    SolverFailedError
        If Clarabel returns a status without a solution.

    Examples
    --------
    A static gain 2 with ``|L| <= 0.25``: ``|1 - 2 L|`` is at least 0.5 everywhere.

    >>> import numpy as np
    >>> from liftedilc.operators.statespace import realization
    >>> from liftedilc.synthesis.robust_socp import diagnose
    >>> from liftedilc.synthesis.solve import _StatsAccumulator
    >>> g = realization(np.zeros((0, 0)), np.zeros(0), np.zeros(0), 2.0)
    >>> omega = np.linspace(0.1, 3.0, 5)
    >>> d = diagnose(np.ones(5), omega, [(g, 0)], 0.0, None, None, 1, 0, 0.1, 0.25, {},
    ...              _StatsAccumulator(), ["plant"])
    >>> round(d["value"], 6), d["label"], d["i"]
    (0.5, 'plant', 0)
    """
    G = _responses(members, omega)
    taps, value = _solve_taps(q_abs, G, Wabs, omega, np.zeros(omega.size, bool), n_taps,
                              lead, margin, max_gain, options, stats, Rabs, frf,
                              diagnose=True)
    Lw = np.exp(-1j * np.outer(omega, np.arange(n_taps) - lead)) @ taps
    Wabs = np.broadcast_to(Wabs, G.shape)
    Rabs = np.broadcast_to(0.0 if Rabs is None else Rabs, G.shape)
    f = q_abs * (np.abs(1 - G * Lw) + Wabs * np.abs(G * Lw) + Rabs * np.abs(Lw))
    i, j = np.unravel_index(int(np.argmax(f)), f.shape)
    out = {"value": value, "label": labels[i], "omega": float(omega[j]), "f": f[i],
           "i": int(i), "grid": omega}
    if frf is not None:
        om_f, q_f, g_f, W_f, R_f = frf
        Lf = np.exp(-1j * np.outer(om_f, np.arange(n_taps) - lead)) @ taps
        ff = q_f * (np.abs(1 - g_f * Lf) + W_f * np.abs(g_f * Lf) + R_f * np.abs(Lf))
        if ff.max() >= f[i, j] - 1e-6:           # a tie: the data limits, not the model
            k = int(np.argmax(ff))
            out.update({"label": "the measured FRF", "omega": float(om_f[k]), "f": ff, "i": -1,
                        "grid": om_f})
    return out

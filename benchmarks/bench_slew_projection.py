"""The bearing's limit projection (voltage, coil current, slew): one state recursion vs dense.

The proposal is the first learning update of a P-type law with a 1 kHz Q (0.5 e, the
overshooting design of ``tests/test_apps_amb_limits.py``) on the 10 um, 477 Hz reference:
the bearing's trial N = 1000 with lead 5 (a 1005-sample input window); its model voltage,
current and slew peak at ~146 V, ~5.3 A and ~5.0 V/sample. Timed, best of ``--repeat``:

* ``before``: the previous :class:`~liftedilc.apps.amb.limits.LimitSet` (the slew as dense
  rows ``(1 - z^-1) V`` in :func:`~liftedilc.laws.project_input`; with several limits each
  in turn, then the exact projection onto the stacked dense maps when one still fails);
* ``after``: :meth:`LimitSet.project` (one QP, the voltage, its slew and the current as
  outputs of one state recursion), and since the active-set iteration of
  :func:`~liftedilc.laws.project_input` that iteration first: its time against the QP
  route in the same run, and the two points' distance relative to the step.

Checked: both feasible, and their distance to the exact projection by dense rows (every
map stacked and scaled to one bound, one QP; for the slew alone that is ``before``),
relative to its step ``|x_dense - u|``: ``after`` is that projection, ``before`` was not
when it projected the limits in turn.

``--filter path/to/filter.json`` (of ``liftedilc synthesize examples/scenario.toml``)
adds the shipped design on the nonlinear bearing, 30 trials, without noise and with
``[noise] sigma``, voltage (150 V) and current (2.5 A) enforced as the validation does:
its peak slew, and a slew limit at fractions of the noise-free learned peak (trials
projected, the run's time against the run without it, the slew the nonlinear run
applies). With noise the applied slew is the sensor noise through the controller (trial
0, feedback only, has it too): a feedforward projection limits the model's noise-free
slew, not that.

Run: ``python benchmarks/bench_slew_projection.py [--repeat 2] [--filter filter.json]
[--shipped-only]``.
"""

from __future__ import annotations

import argparse
import json
import time
from types import SimpleNamespace

import control as ct
import numpy as np
import scipy.signal as sig

from liftedilc.apps.amb import limits as lm
from liftedilc.apps.amb import robust as ar
from liftedilc.apps.amb.signals import paper_harmonic_reference
from liftedilc.laws import constrained
from liftedilc.laws.constrained import project_input
from liftedilc.lifting import lift

N, LEAD = 1000, 5


def _proposal():
    b, a = sig.butter(2, 1000.0, fs=1e5)
    d = SimpleNamespace(taps=np.r_[np.zeros(LEAD), 0.5], lead=LEAD,
                        Q_forward=ct.tf(b, a, ar.AMB_DT))
    r = paper_harmonic_reference(N, dt=ar.AMB_DT, amplitude=1e-5)
    loop = ar.bearing_loop()
    run = ar.simulate_bearing(d, r, 1, loop=loop)
    return loop, np.concatenate([np.zeros(LEAD), r])[:N + LEAD], run.input[1]


def _previous_projection(loop, rho, u, v_max, i_max, slew):
    """The previous LimitSet.project: dense slew rows, limits in turn, stacked fallback."""
    n = rho.size
    parts = []
    if i_max is not None:
        parts.append((lift(lm.setpoint_to_current(loop), n, shift=0), i_max))
    V = lift(loop.setpoint_to_voltage, n, shift=0)
    if v_max is not None:
        parts.append((V, v_max))
    if slew is not None:
        parts.append((lift(lm.first_difference(loop.setpoint_to_voltage), n,
                           shift=0).to_dense(), slew))
    dense = [(op if isinstance(op, np.ndarray) else op.to_dense(), lim) for op, lim in parts]
    offs = [D @ rho for D, _ in dense]
    x = u
    for (op, lim), o in zip(parts, offs, strict=True):
        x = project_input(x, output_map=op, output_offset=o, output_max=lim).u
    bad = any(np.max(np.abs(o + D @ x)) > lim * (1 + 1e-9)
              for (D, lim), o in zip(dense, offs, strict=True))
    if len(parts) > 1 and bad:
        M = np.vstack([D / lim for D, lim in dense])
        off = np.concatenate([o / lim for (_, lim), o in zip(dense, offs, strict=True)])
        x = project_input(u, output_map=M, output_offset=off, output_max=1.0).u
    return x


def _best(f, repeat):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return best, out


def _dense_exact(ls, u):
    """The exact projection by dense rows: every limit's map stacked, scaled to one bound."""
    M = np.vstack([D / lim for D, lim in ls.dense])
    off = np.concatenate([o / lim for (_, lim), o in zip(ls.dense, ls.offsets, strict=True)])
    return project_input(u, output_map=M, output_offset=off, output_max=1.0).u


def _qp_route(ls, u):
    """:meth:`LimitSet.project` with the active-set iteration declining: the QP and its
    polish, as before the iteration was added."""
    saved = constrained._active_set
    constrained._active_set = lambda fams, u: None
    try:
        return ls.project(u)
    finally:
        constrained._active_set = saved


def _compare(loop, rho, u, repeat, v_max=None, i_max=None, slew=None):
    ls = lm.LimitSet(loop, rho, v_max, i_max, slew)
    t_new, x_new = _best(lambda: ls.project(u), repeat)
    t_qp, x_qp = _best(lambda: _qp_route(ls, u), repeat)
    t_old, x_old = _best(lambda: _previous_projection(loop, rho, u, v_max, i_max, slew),
                         repeat)
    t_ref, x_ref = (t_old, x_old) if len(ls.dense) == 1 else _best(
        lambda: _dense_exact(ls, u), 1)
    step = np.linalg.norm(x_ref - u)
    print(f"  limits V={v_max} I={i_max} slew={slew}: before {t_old:.2f} s, after "
          f"{t_new:.3f} s, ratio {t_old / t_new:.0f}x (the exact dense QP {t_ref:.2f} s)")
    print(f"    |x_after - x_dense| / |x_dense - u| = "
          f"{np.linalg.norm(x_new - x_ref) / step:.2e}, |x_before - x_dense| / |x_dense - u| "
          f"= {np.linalg.norm(x_old - x_ref) / step:.2e}; feasible: before "
          f"{not ls.exceeded(x_old)}, after {not ls.exceeded(x_new)}; |x - u| before "
          f"{np.linalg.norm(x_old - u):.9e}, after {np.linalg.norm(x_new - u):.9e}, dense "
          f"{step:.9e}")
    status = project_input(u, outputs=ls.outputs).status
    print(f"    active-set iteration against the QP route: {t_qp:.3f} s / {t_new:.3f} s = "
          f"{t_qp / t_new:.1f}x (status {status!r}), |x - x_qp| / |x_qp - u| = "
          f"{np.linalg.norm(x_new - x_qp) / np.linalg.norm(x_qp - u):.2e}")


def _shipped(path, fractions):
    """The shipped design, 30 nonlinear trials, voltage and current enforced (as the
    synthesis validation does); then slew limits at fractions of its noise-free peak."""
    rec = json.loads(open(path).read())
    q = rec["Q"]
    d = SimpleNamespace(taps=np.asarray(rec["taps"], float), lead=int(rec["lead"]),
                        Q_forward=ct.tf(q["num"], q["den"], q["dt"]))
    r = paper_harmonic_reference(N, dt=ar.AMB_DT, amplitude=1e-5)
    shrink = 1 - ar.LIMIT_MODEL_MARGIN
    peak = None
    for sigma in (0.0, ar.AMB_NOISE_SIGMA):
        kw = dict(loop=ar.bearing_loop(), nonlinear=True, sigma=sigma, seed=2,
                  current_limit=shrink * 2.5, voltage_limit=shrink * 150.0)
        t = time.perf_counter()
        free = ar.simulate_bearing(d, r, 30, **kw)
        t_free = time.perf_counter() - t
        rows = lm.trial_limits(free, i0=2.5)
        learned = max(row["peak_slew"] for row in rows[1:])
        peak = learned if peak is None else peak
        print(f"shipped design, sensor noise {sigma:g} m: 30 trials with 150 V and 2.5 A "
              f"enforced ({len(free.projected)} trials projected) {t_free:.1f} s; peak slew "
              f"trial 0 (feedback only) {rows[0]['peak_slew']:.4g}, learned trials "
              f"{learned:.4g} V/sample; final rms error {free.rms('error')[-1]:.3e} m")
        for f in fractions:
            lim = f * peak
            t = time.perf_counter()
            run = ar.simulate_bearing(d, r, 30, slew_limit=shrink * lim, **kw)
            el = time.perf_counter() - t
            rr = lm.trial_limits(run, i0=2.5, slew_limit=lim)
            print(f"  slew limit {lim:.4g} V/sample ({f:g} x the noise-free learned peak): "
                  f"{len(run.projected)} trials projected, {el:.1f} s ({el - t_free:+.1f} s); "
                  f"learned trials' peak slew on the nonlinear run "
                  f"{max(x['peak_slew'] for x in rr[1:]):.4g} (within: "
                  f"{all(x['peak_slew'] <= lim for x in rr[1:])}); final rms error "
                  f"{run.rms('error')[-1]:.3e} m")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--repeat", type=int, default=2)
    p.add_argument("--filter", default=None)
    p.add_argument("--shipped-only", action="store_true")
    a = p.parse_args()
    if not a.shipped_only:
        loop, rho, u = _proposal()
        print(f"window {rho.size} samples; best of {a.repeat}")
        _compare(loop, rho, u, a.repeat, slew=1.0)
        _compare(loop, rho, u, a.repeat, v_max=140.0, i_max=2.5, slew=1.0)
        _compare(loop, rho, u, a.repeat, v_max=140.0, i_max=2.5)
    if a.filter:
        _shipped(a.filter, (0.9, 0.7, 0.5))


if __name__ == "__main__":
    main()

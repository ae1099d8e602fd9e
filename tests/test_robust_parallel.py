"""The rigorous robust check split between two processes gives the serial loop's numbers.

``robust_condition`` bounds the members of a large set in two halves, the second in a forked
worker (``liftedilc.robust._Rows.bounds``). Each member starts its grid refinement on the
grid its predecessor began on, so the worker must find that grid first: these tests compare
every field with the serial loop on sets whose first grids differ, show that the start
matters (a worker started on the coarsest grid gives other grids), and check the fallback
when the worker fails. The bounds themselves are checked against a dense evaluation of
``|Q| |1 - z^-d G L|`` (numpy, independent of the package's cell bounds).
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

import liftedilc.robust as rb
from liftedilc._forking import can_fork
from liftedilc.errors import UnstableLoopError
from liftedilc.uncertainty import InputDelay, ParametricSet

pytestmark = pytest.mark.skipif(not can_fork(2), reason="needs fork and two CPUs")

#: First-order lags (1 - p)/(z - p): the slow pole among the first plants needs a fine grid,
#: which every later member then starts on.
POLES = (0.5, 0.9, 0.995, 0.6, 0.7, 0.8, 0.55, 0.65)
L = ([0.5], 0)


def _set():
    plants = [ct.tf([1 - p], [1, -p], 1.0) for p in POLES]
    return plants[0], [ParametricSet(plants[1:]), InputDelay(1)]


def _check(monkeypatch, processes: int, forked=None):
    monkeypatch.setattr(rb, "ROBUST_PROCESSES", processes)
    monkeypatch.setattr(rb, "ROBUST_FORK_MEMBERS", 1)
    if forked is not None:
        monkeypatch.setattr(rb, "forked", forked)
    nominal, unc = _set()
    return rb.robust_condition(nominal, 1.0, L, unc, margins=False)


def test_split_check_is_the_serial_one_bit_for_bit(monkeypatch):
    used, real = [], rb.forked

    def spy(fn):
        res = real(fn)

        def wait(**kw):
            out = res(**kw)
            used.append(out is not None)
            return out
        return wait

    serial = _check(monkeypatch, 1).to_dict()
    split = _check(monkeypatch, 2, forked=spy).to_dict()
    assert used == [True]                  # the worker's half was used, not redone
    assert split == serial
    # The grids differ between members (the start is what the test is about).
    assert len({m["grid_size"] for m in serial["members"]}) > 2


def test_the_start_grid_matters(monkeypatch):
    """A second half started on the coarsest grid is bounded on other grids: the worker's
    start (a running maximum of the first half's first grids) is needed."""
    nominal, unc = _set()
    monkeypatch.setattr(rb, "ROBUST_PROCESSES", 1)
    captured = {}
    real_run = rb._Rows.run

    def run(self, rows, start, shared):
        captured["rows"] = self
        return real_run(self, rows, start, shared)
    monkeypatch.setattr(rb._Rows, "run", run)
    serial = rb.robust_condition(nominal, 1.0, L, unc, margins=False)
    rows = captured["rows"]
    half = int(rb.ROBUST_SPLIT * len(rows.rows))
    fresh, _ = real_run(rows, rows.rows[half:], 0, {})
    late = serial.members[-len(fresh):]
    assert [m.grid_size for m in fresh] != [m.grid_size for m in late]
    assert rows.start_after(rows.rows[:half]) > 0
    again, _ = real_run(rows, rows.rows[half:], rows.start_after(rows.rows[:half]), {})
    assert again == list(late)


def test_failed_worker_is_redone_here(monkeypatch):
    serial = _check(monkeypatch, 1).to_dict()
    split = _check(monkeypatch, 2, forked=lambda fn: (lambda **kw: None)).to_dict()
    assert split == serial


def test_unstable_member_in_the_worker_half_raises_here(monkeypatch):
    monkeypatch.setattr(rb, "ROBUST_PROCESSES", 2)
    monkeypatch.setattr(rb, "ROBUST_FORK_MEMBERS", 1)
    nominal, _ = _set()
    plants = [ct.tf([1 - p], [1, -p], 1.0) for p in POLES[1:]] + [ct.tf([1.0], [1, -1.2], 1.0)]
    with pytest.raises(UnstableLoopError, match="spectral radius of A = 1.2"):
        rb.robust_condition(nominal, 1.0, L, [ParametricSet(plants)], margins=False)


def test_split_bounds_cover_a_dense_evaluation(monkeypatch):
    """Every member's bound is above ``|1 - z^-d g L|`` on 2^16 frequencies (numpy)."""
    res = _check(monkeypatch, 2)
    w = np.linspace(0.0, np.pi, 2**16)
    z = np.exp(1j * w)
    worst = 0.0
    for p in POLES:
        # The shift of lift: g = z G for these strictly proper lags.
        g = z * (1 - p) / (z - p)
        for d in (0, 1):
            worst = max(worst, float(np.max(np.abs(1 - z**-d * g * 0.5))))
    assert res.upper >= worst
    np.testing.assert_allclose(res.upper, worst, rtol=1e-4)


def test_no_split_while_other_workers_hold_the_cpus(monkeypatch):
    """With workers already running on every other CPU (the mode proofs of ``synthesize``),
    the check proves its members itself: no process beyond the CPUs."""
    import os
    import time

    from liftedilc._forking import forked

    sleepers = [forked(lambda: time.sleep(3) or 1) for _ in range((os.cpu_count() or 2) - 1)]
    calls = []
    try:
        assert not can_fork(2)
        res = _check(monkeypatch, 2, forked=lambda fn: calls.append(fn))
    finally:
        done = [s() for s in sleepers]
    assert calls == [] and res.upper > 1.0
    assert done == [1] * len(sleepers) and can_fork(2)


def test_a_worker_forks_no_workers_of_its_own():
    """Inside a worker the parent's live workers are not its children: can_fork says no,
    and does not raise (is_alive() refuses a sibling)."""
    from liftedilc._forking import forked

    first = forked(lambda: can_fork(2))
    second = forked(lambda: can_fork(2))
    assert first() is False and second() is False and can_fork(2)


def test_one_plant_is_not_split(monkeypatch):
    """One plant with many delays: nothing to split between processes (the caller would
    bound nothing and the worker everything)."""
    monkeypatch.setattr(rb, "ROBUST_FORK_MEMBERS", 1)
    monkeypatch.setattr(rb, "forked", lambda fn: pytest.fail("forked a single plant"))
    res = rb.robust_condition(ct.tf([0.5], [1, -0.5], 1.0), 1.0, L, [InputDelay(3)],
                              margins=False)
    assert len(res.members) == 4

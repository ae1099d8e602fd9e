"""One computation in a forked worker process, its result waited for with a timeout.

The long proofs of the bearing (the box, the mode together with the box) are sums of
independent parts (each amplifier option is its own plant family). On two cores a part in
a forked worker halves the wall time; the numbers are the same bit for bit (the same code
on the same inputs, copied by ``fork``). A worker that fails in any way gives ``None``, and
the caller computes that part itself, so an error surfaces with its own type and message.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import sys
import time
from collections.abc import Callable

#: The workers started by :func:`forked` (their results not yet collected).
_LIVE: set = set()

#: Whether this process is a worker of :func:`forked` (then it forks no workers).
_IN_WORKER = [False]


def _busy() -> int:
    """Workers of this process still running."""
    for proc in [p for p in _LIVE if not p.is_alive()]:
        _LIVE.discard(proc)
    return len(_LIVE)


def can_fork(processes: int) -> bool:
    """Whether ``processes`` > 1 processes (this one and its new workers) can run here:
    ``fork``, not inside a worker, and as many CPUs as the new ones and the workers already
    running need (a check that runs while two proofs are in workers on two cores proves its
    members itself). The caller may go on working beside its workers (the mode proofs
    with ``synthesize``'s validation): the count is of the processes started, not a cap.

    Examples
    --------
    >>> from liftedilc._forking import can_fork
    >>> can_fork(1)
    False
    """
    # Linux only: elsewhere (macOS) CPython deems fork with threads unsafe.
    return (processes > 1 and not _IN_WORKER[0]
            and _busy() + processes <= (os.cpu_count() or 1)
            and sys.platform.startswith("linux")
            and "fork" in multiprocessing.get_all_start_methods())


def forked(fn: Callable, reraise: tuple = ()) -> Callable:
    """Start ``fn()`` in a forked process; return a function that waits for its result.

    The result comes back pickled through a pipe. An exception of a type in ``reraise`` is
    raised again in the caller; any other failure of the worker (an exception, a killed
    process, a result that does not pickle) gives ``None``. ``result(cancel=True)`` stops a
    worker whose result is no longer wanted; ``result(timeout=T)`` gives up on (and stops)
    a worker still running ``T`` s later.

    Examples
    --------
    >>> from liftedilc._forking import forked
    >>> forked(lambda: 6 * 7)()
    42
    >>> print(forked(lambda: 1 / 0)())
    None
    """
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)

    def run():
        # The parent's workers are not this process's children (is_alive() refuses them),
        # and a worker forks none of its own: the CPUs are already the parent's to share.
        _LIVE.clear()
        _IN_WORKER[0] = True
        try:
            send.send(("ok", fn()))
        except reraise as exc:
            send.send(("raise", exc))
        except BaseException:                      # noqa: BLE001 - reported by recomputing
            send.send(("failed", None))
        finally:
            send.close()
            # Leave at once: the normal exit flushes stdio, whose lock another thread of
            # the parent (the progress heartbeat) may have held at the fork.
            os._exit(0)

    proc = ctx.Process(target=run, daemon=True)
    proc.start()
    _LIVE.add(proc)
    send.close()

    def result(cancel: bool = False, timeout: float | None = None):
        kind, value, t0 = "failed", None, time.monotonic()
        try:
            # Poll, so a worker that died (or hangs past ``timeout``) does not block us.
            while not cancel and not recv.poll(1.0):
                if not proc.is_alive() or (timeout is not None
                                           and time.monotonic() - t0 > timeout):
                    cancel = True
            if not cancel:
                kind, value = recv.recv()
        except (EOFError, OSError, pickle.UnpicklingError):   # died mid-message
            kind, value = "failed", None
        finally:
            recv.close()
            if proc.is_alive() and kind == "failed":
                proc.terminate()
            proc.join(10.0)
            if proc.is_alive():                    # stuck on its way out: it has answered
                proc.kill()
                proc.join()
            _LIVE.discard(proc)
        if kind == "raise":
            raise value
        return value if kind == "ok" else None
    return result


class Pending:
    """A result that may be computed in the background: call it to wait for the result;
    :meth:`cancel` stops the work when the result is no longer wanted (an error in the
    caller meanwhile). ``background``: work runs elsewhere (``cancel`` given).

    Parameters
    ----------
    run : callable
        ``run()`` waits for (or computes) the result.
    cancel : callable, optional
        Stops the background work (``None``: nothing runs in the background).

    Examples
    --------
    >>> from liftedilc._forking import Pending
    >>> p = Pending(lambda: 42)
    >>> p(), p.background
    (42, False)
    """

    def __init__(self, run: Callable, cancel: Callable[[], None] | None = None):
        self._run, self._cancel = run, cancel

    @property
    def background(self) -> bool:
        return self._cancel is not None

    def __call__(self):
        return self._run()

    def cancel(self) -> None:
        if self._cancel is not None:
            self._cancel()

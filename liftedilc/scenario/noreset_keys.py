"""The ``[trial] reset`` and ``[disturbance]`` keys of a scenario, checked.

Parsed here (not in :mod:`liftedilc.scenario.noreset`, which builds and certifies) so that
:mod:`liftedilc.scenario.schema` can check them on load without an import circle. The keys
are documented in :mod:`liftedilc.scenario.noreset`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from liftedilc.errors import ScenarioError
from liftedilc.periodic import PeriodicDisturbance

#: Keys of the ``[disturbance]`` table.
DISTURBANCE_KEYS = {"type", "amplitude", "rpm", "frequency", "phase", "B"}

@dataclass(frozen=True)
class NoResetOptions:
    """What a scenario says about resets and periodic disturbances.

    Made by :func:`noreset_options`.

    Parameters
    ----------
    reset : bool
        ``[trial] reset``: whether each trial starts from rest.
    disturbance : PeriodicDisturbance or None
        The ``[disturbance]`` (amplitude, angular frequency [rad/s], phase [rad]).
    B : list or None
        The column through which the disturbance enters the plant state.

    Examples
    --------
    >>> from liftedilc.scenario.noreset_keys import NoResetOptions
    >>> NoResetOptions(True, None, None).reset
    True
    """

    reset: bool
    disturbance: PeriodicDisturbance | None
    B: list | None


def _num(value, where: str, source: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or (positive and value <= 0):
        raise ScenarioError(f"{source}: {where} = {value!r}: must be a finite "
                            + ("positive " if positive else "") + "number")
    return float(value)


def noreset_options(raw: dict, source: str = "<dict>") -> NoResetOptions:
    """Check ``[trial] reset`` and ``[disturbance]`` of a scenario's TOML content.

    Parameters
    ----------
    raw : dict
        The scenario's TOML content.
    source : str
        The file name used in messages.

    Returns
    -------
    NoResetOptions
        ``reset`` (default True), the disturbance (``rpm`` or ``frequency`` [Hz] converted
        to rad/s) and ``B``.

    Raises
    ------
    ScenarioError
        For a non-boolean ``reset``, an unknown key, a type other than ``periodic``, both
        or neither of ``rpm`` and ``frequency``, a missing ``amplitude``, a ``B`` that is
        not a column or is given for a plant that is not state space, a frequency at or
        above the Nyquist frequency of ``[trial] dt``, or a value that is not a finite
        number.

    Examples
    --------
    >>> from liftedilc.scenario.noreset_keys import noreset_options
    >>> o = noreset_options({"trial": {"reset": False},
    ...                      "disturbance": {"frequency": 50.0, "amplitude": 0.1}})
    >>> o.reset, o.disturbance.amplitude, round(o.disturbance.omega, 4)
    (False, 0.1, 314.1593)
    >>> noreset_options({"disturbance": {"amplitude": 0.1}}, "my.toml")
    Traceback (most recent call last):
    ...
    liftedilc.errors.ScenarioError: my.toml: [disturbance] needs exactly one of rpm and ...
    """
    trial = raw.get("trial", {}) if isinstance(raw.get("trial", {}), dict) else {}
    reset = trial.get("reset", True)
    if not isinstance(reset, bool):
        raise ScenarioError(f"{source}: [trial] reset = {reset!r}: must be true or false")
    t = raw.get("disturbance")
    if t is None:
        return NoResetOptions(reset, None, None)
    if not isinstance(t, dict):
        raise ScenarioError(f"{source}: [disturbance] = {t!r}: must be a table")
    extra = sorted(set(t) - DISTURBANCE_KEYS)
    if extra:
        raise ScenarioError(f"{source}: unknown key {extra[0]!r} in [disturbance]; valid: "
                            + ", ".join(sorted(DISTURBANCE_KEYS)))
    if t.get("type", "periodic") != "periodic":
        raise ScenarioError(f"{source}: [disturbance] type = {t.get('type')!r}: must be "
                            "'periodic'")
    if ("rpm" in t) == ("frequency" in t):
        raise ScenarioError(f"{source}: [disturbance] needs exactly one of rpm and frequency "
                            "(Hz)")
    omega = (2 * math.pi * _num(t["rpm"], "[disturbance] rpm", source, positive=True) / 60
             if "rpm" in t else
             2 * math.pi * _num(t["frequency"], "[disturbance] frequency", source,
                                positive=True))
    if "amplitude" not in t:
        raise ScenarioError(f"{source}: [disturbance] needs amplitude")
    B = t.get("B")
    if B is not None and (not isinstance(B, list) or not all(
            isinstance(r, list) and len(r) == 1 for r in B)):
        raise ScenarioError(f"{source}: [disturbance] B = {B!r}: must be a column "
                            "[[b1], [b2], ...] (one row per plant state)")
    plant = raw.get("plant") if isinstance(raw.get("plant"), dict) else {}
    if B is not None and "A" not in plant:
        # A transfer function (or zeros/poles/gain) plant's states are the realization the
        # toolkit chooses, not physical ones: a column over them names nothing.
        raise ScenarioError(f"{source}: [disturbance] B needs a state-space [plant] (A, B, "
                            "C): the states of a num/den or zeros/poles/gain plant are an "
                            "internal realization, so a column over them is meaningless "
                            "(remove B: the disturbance then enters with the plant input)")
    dt = trial.get("dt")
    if isinstance(dt, (int, float)) and not isinstance(dt, bool) and dt > 0 \
            and omega * dt >= math.pi:
        raise ScenarioError(f"{source}: [disturbance] at {omega / (2 * math.pi):g} Hz is at or "
                            f"above the Nyquist frequency {0.5 / dt:g} Hz of [trial] dt = "
                            f"{dt:g} s: sampled, it aliases to another frequency (give the "
                            "frequency the samples see, below Nyquist)")
    d = PeriodicDisturbance(_num(t["amplitude"], "[disturbance] amplitude", source), omega,
                            _num(t.get("phase", 0.0), "[disturbance] phase", source), 0)
    return NoResetOptions(reset, d, None if B is None else
                          [[_num(r[0], "[disturbance] B", source)] for r in B])


__all__ = ["DISTURBANCE_KEYS", "NoResetOptions", "noreset_options"]

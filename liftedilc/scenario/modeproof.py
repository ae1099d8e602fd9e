r"""The ``[uncertainty] mode`` proof of a scenario's law, its claim and its re-check.

:func:`mode_proof` runs :func:`liftedilc.flexible_mode.mode_condition` on the scenario:
the rigid continuous ``[plant]``, the exact rigid loop (the ``[loop]`` closed around it as
``certify`` closes it: ZOH plant, Tustin controller; or, without a loop, the sampled plant
itself with the ILC input at the plant input), the exact loop with the set's centre mode
(the stability anchor), the law's ``Q`` and ``L`` and every ILC delay ``0 .. [uncertainty]
delay``. The bound holds for **every** mode of the set (``docs/theory/parameter-boxes.md``,
"A flexible mode over its band"); ``Delta < 1`` on every cell is the proof that no mode
of the set makes the loop unstable. A loop that some mode may make unstable is refused
(:class:`~liftedilc.errors.ScenarioError`, the mode cell and frequency named): no learning
is certified on it.

What is proven is the mode on the **nominal** plant: a mode together with a coefficient
``box``, ``members``, a ``weight``, a ``sensor_gain`` or a measured FRF is not proven
jointly (each of those is checked on its own by the robust check); :func:`mode_summary`
says so in its claim.

:func:`mode_summary` is the ``mode`` section of ``robust-check.json``;
:func:`mode_problems` recomputes it from the files (``liftedilc verify DIR``).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from liftedilc.errors import LiftedILCError, ParameterError, ScenarioError, UnstableLoopError
from liftedilc.flexible_mode import ModeCondition, mode_condition

#: Relative agreement of a recomputed mode bound with the stored one (the proof is
#: deterministic: only another BLAS's rounding differs).
MODE_RTOL = 1e-6

#: Natural frequencies of the sampled modes across the band (:func:`mode_members`: exact
#: members the synthesis designs against; the proof covers the band between them).
MODE_SAMPLES = 5

#: ``[uncertainty]`` entries a mode is *not* proven together with (checked on their own).
NOT_JOINT = ("box", "members", "weight", "sensor_gain")


def _mode_factor(m) -> ct.TransferFunction:
    """``1 + p w_n^2 / (s^2 + 2 zeta w_n s + w_n^2)`` of ``m = (f_n, zeta, p)``."""
    wn = 2 * math.pi * m[0]
    return ct.tf([1.0, 2 * m[1] * wn, (1 + m[2]) * wn**2], [1.0, 2 * m[1] * wn, wn**2])


def _named(m) -> str:
    return f"f_n = {m[0]:.6g} Hz, zeta = {m[1]:g}, p = {m[2]:g}"


def _unit_circle_poles(ctrl) -> bool:
    """A continuous controller (Tustin) with a pole on the imaginary axis, or a discrete
    one with a pole on the unit circle (the proof needs the controller's off it)."""
    poles = np.atleast_1d(ct.poles(ctrl))
    if not poles.size:
        return False
    if ctrl.isctime(strict=True):
        return bool(np.any(np.abs(poles.real) <= 1e-12 * np.maximum(1.0, np.abs(poles))))
    return bool(np.any(np.abs(np.abs(poles) - 1.0) <= 1e-9))


def mode_loop_at(sc, plant, ctrl):
    """``loop_at`` for :func:`~liftedilc.flexible_mode.mode_condition`.

    Parameters
    ----------
    sc : GenericScenario
        A scenario with ``[uncertainty] mode`` (continuous SISO plant).
    plant : control.StateSpace
        Its rigid continuous plant (:func:`liftedilc.scenario.build.mode_systems`).
    ctrl : control system or None
        Its ``[loop]`` controller (continuous: Tustin at ``[trial] dt``), or ``None``.

    Returns
    -------
    loop_at : callable
        ``loop_at(None)``: the rigid loop ``(T_0, V_0)``; ``loop_at((f_n, zeta, p))``: the
        exact loop with that mode. Without a ``[loop]``, ``T = P_d`` and ``V = 1``.

    Raises
    ------
    ScenarioError
        When the ``[loop]`` controller has a pole on the unit circle (an integrator): the
        proof's stability argument needs none.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.modeproof import mode_loop_at
    >>> sc = parse_generic({"plant": {"num": [314.0], "den": [1.0, 314.0]},
    ...                     "loop": {"num": [5.0], "den": [1.0]},
    ...                     "uncertainty": {"mode": {"band_hz": [400.0, 500.0],
    ...                                              "zeta_min": 0.05,
    ...                                              "participation": [0.0, 0.1]}},
    ...                     "law": {"type": "p", "kp": 0.3}, "trial": {"N": 50, "dt": 1e-4}})
    >>> loop_at = mode_loop_at(sc, ct.ss(ct.tf([314.0], [1.0, 314.0])), ct.tf(5.0, 1.0))
    >>> T0, V0 = loop_at(None)
    >>> round(float(T0.dcgain()), 6)          # 5 P(0) / (1 + 5 P(0)), P(0) = 1
    0.833333
    """
    from liftedilc.loops import inner_loop

    if ctrl is not None and _unit_circle_poles(ctrl):
        raise ScenarioError(f"{sc.source}: [uncertainty] mode: the [loop] controller has a "
                            "pole on the unit circle (an integrator, a PI): the mode proof's "
                            "stability argument needs the open loop's poles off it; not "
                            "supported (a filtered PD or a lead-lag is)")
    one = ct.ss([], [], [], [[1.0]], sc.dt)

    def loop_at(m):
        p = plant if m is None else ct.ss(plant * _mode_factor(m))
        if ctrl is None:
            pd = ct.c2d(p, sc.dt, "zoh")
            rho = float(np.max(np.abs(np.linalg.eigvals(pd.A)))) if pd.nstates else 0.0
            if not rho < 1.0:
                what = "the plant" if m is None else f"the plant with the mode {_named(m)}"
                raise UnstableLoopError(f"{what} is unstable (pole at |z| = {rho:.6g}) and "
                                        "there is no [loop]")
            return pd, one
        try:
            s = inner_loop(p, ctrl, dt=sc.dt).system
        except UnstableLoopError as exc:
            raise UnstableLoopError(f"the loop with the mode {_named(m)}: {exc}") from exc
        return s[0, 0], s[1, 0]
    return loop_at


def mode_proof(sc, Q, L, plant, ctrl) -> ModeCondition | None:
    """The ``[uncertainty] mode`` proof of the law ``(Q, L)`` (``None`` without a mode).

    Parameters
    ----------
    sc : GenericScenario
        The scenario.
    Q, L :
        The law's Q (a number, FIR, stable system or factor; for a zero-phase Q the
        squared filter) and FIR ``L = (taps, lead)``, as the robust check takes them.
    plant, ctrl :
        The rigid continuous plant and the ``[loop]`` controller (or ``None``), as
        :func:`liftedilc.scenario.build.mode_systems` gives them.

    Returns
    -------
    ModeCondition or None
        The bound over every mode of the set, every frequency and every ILC delay ``0 ..
        [uncertainty] delay``, where it is reached and the stability margin.

    Raises
    ------
    ScenarioError
        When some mode of the set may make the loop unstable (the anchor loop unstable,
        or no stability proof on a cell: named), when the plant does not fit the proof
        (not strictly proper, a pole on the imaginary axis) or the controller has a pole
        on the unit circle.

    Examples
    --------
    A first-order plant in a proportional loop, P-type ``L = 0.3`` (lead 1), ``Q = 0.9``:

    >>> import control as ct
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.modeproof import mode_proof
    >>> sc = parse_generic({"plant": {"num": [314.0], "den": [1.0, 314.0]},
    ...                     "loop": {"num": [5.0], "den": [1.0]},
    ...                     "uncertainty": {"mode": {"band_hz": [400.0, 500.0],
    ...                                              "zeta_min": 0.05, "grid": 16384,
    ...                                              "participation": [0.0, 0.1]}},
    ...                     "law": {"type": "p", "kp": 0.3}, "trial": {"N": 50, "dt": 1e-4}})
    >>> plant, ctrl = ct.ss(ct.tf([314.0], [1.0, 314.0])), ct.tf(5.0, 1.0)
    >>> res = mode_proof(sc, 0.9, ([0.3], 1), plant, ctrl)
    >>> res.holds, res.stability_margin > 0
    (True, True)
    """
    spec = sc.uncertainty.get("mode")
    if spec is None:
        return None
    where = f"{sc.source}: [uncertainty] mode ({spec.describe()})"
    loop_at = mode_loop_at(sc, plant, ctrl)
    try:
        return mode_condition(plant, loop_at, Q, L, spec.mode, dt=sc.dt,
                              ilc_delay=sc.uncertainty.get("delay", 0), grid=spec.grid,
                              cell_hz=spec.cell_hz, label="flexible mode")
    except UnstableLoopError as exc:
        raise ScenarioError(f"{where}: {' '.join(str(exc).split())}: the loop is refused "
                            "(no learning is certified on a loop some mode of the set may "
                            "make unstable; the feedback needs e.g. a notch)") from exc
    except (ParameterError, LiftedILCError, ValueError, ArithmeticError) as exc:
        raise ScenarioError(f"{where}: {' '.join(str(exc).split())}") from exc


def mode_summary(sc, res: ModeCondition | None) -> dict | None:
    """The ``mode`` section of ``robust-check.json``: the set, the verdict in words, where.

    Parameters
    ----------
    sc : GenericScenario
        The scenario (its ``[uncertainty] mode``).
    res : ModeCondition or None
        Its proof (:func:`mode_proof`); ``None``: no section.

    Returns
    -------
    dict or None
        ``set`` (the mode set's record), ``holds``, ``upper``, ``frequency_hz``,
        ``omega_peak`` [rad/sample], ``ilc_delay`` (at the bound), ``ilc_delays`` (every
        delay ``0 .. d`` checked), ``mode_cell_hz``, ``stability_margin``, ``grid``,
        ``cell_hz``, ``seconds``, ``not_joint`` (what it is not proven together with) and
        ``claim`` (in words).

    Examples
    --------
    >>> from liftedilc.flexible_mode import ModeCondition
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.modeproof import mode_summary
    >>> sc = parse_generic({"plant": {"num": [314.0], "den": [1.0, 314.0]},
    ...                     "uncertainty": {"mode": {"band_hz": [400.0, 500.0],
    ...                                              "zeta_min": 0.05,
    ...                                              "participation": [0.0, 0.1]}},
    ...                     "law": {"type": "p", "kp": 0.3}, "trial": {"N": 50, "dt": 1e-4}})
    >>> res = ModeCondition(0.86, 0.27, 0, (400.0, 402.0), 0.99, 2**14, 50, 0.2)
    >>> mode_summary(sc, res)["claim"][:57]
    'proven over every mode of f_n in [400, 500] Hz, zeta >= 0'
    """
    if res is None:
        return None
    spec = sc.uncertainty["mode"]
    f_hz = res.omega_peak / (2 * math.pi * sc.dt)
    delays = sc.uncertainty.get("delay", 0)
    c0, c1 = res.mode_cell
    where = (f"limiting mode cell f_n in [{c0:.6g}, {c1:.6g}] Hz near {f_hz:.6g} Hz, ILC "
             f"delay {res.delay}; stability margin 1 - sup Delta = "
             f"{res.stability_margin:.4g} (every mode keeps the loop stable)")
    others = [k for k in NOT_JOINT if k in sc.uncertainty] + (
        ["the measured FRF"] if sc.frf is not None else [])
    joint = ("" if not others else "; not proven together with the [uncertainty] "
             + ", ".join(others) + " (each is checked on its own)")
    what = (f"{spec.describe()}, at the nominal plant and loop, ILC delays 0..{delays}: "
            f"sup_w |Q| |1 - z^-d g_theta L| <= {res.upper:.6g}")
    claim = (f"proven over every mode of {what} < 1; {where}" if res.holds else
             f"NOT proven over the modes of {what}, not below 1 (an upper bound: no mode is "
             f"shown to fail); {where}") + joint
    return {"set": spec.mode.record(), "holds": res.holds, "upper": res.upper,
            "frequency_hz": f_hz, "omega_peak": res.omega_peak, "ilc_delay": res.delay,
            "ilc_delays": delays, "mode_cell_hz": list(res.mode_cell),
            "stability_margin": res.stability_margin, "grid": res.grid,
            "cell_hz": spec.cell_hz, "seconds": res.seconds, "not_joint": others,
            "claim": claim}


def mode_problems(stored: dict, sc, Q, L, systems, where: str) -> list[tuple]:
    """Recompute the mode proof of a claim file and compare (``liftedilc verify DIR``).

    Parameters
    ----------
    stored : dict
        The claim (``robust-check.json``); its ``mode`` section is compared.
    sc : GenericScenario
        The scenario the claim embeds (with the law's ``[law]``).
    Q, L :
        The law, as :func:`mode_proof` takes it.
    systems : tuple
        ``(plant, ctrl)`` of :func:`liftedilc.scenario.build.mode_systems` (read only
        when the scenario states a mode).
    where : str
        The file, for messages.

    Returns
    -------
    list of tuple
        ``(what, stored, recomputed)`` per difference; empty when the section matches
        (or when neither the claim nor the scenario has a mode).

    Examples
    --------
    A claim with a mode section whose scenario has no mode is named:

    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.modeproof import mode_problems
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [1.0, 1.0]},
    ...                     "law": {"type": "p", "kp": 0.3}, "trial": {"N": 50, "dt": 1e-3}})
    >>> mode_problems({"mode": {"upper": 0.9}}, sc, 1.0, ([0.3], 1), None, "robust-check.json")
    [('robust-check.json: mode', 'a mode proof', 'the scenario states no [uncertainty] mode')]
    """
    have = stored.get("mode")
    if "mode" not in sc.uncertainty:
        return [] if have is None else [(f"{where}: mode", "a mode proof",
                                         "the scenario states no [uncertainty] mode")]
    if not isinstance(have, dict):
        return [(f"{where}: mode", "missing", "the scenario states [uncertainty] mode: its "
                 "proof must be in the claim")]
    try:
        mine = mode_summary(sc, mode_proof(sc, Q, L, *systems))
    except ScenarioError as exc:
        return [(f"{where}: mode", "recomputable", f"cannot recompute: {exc}")]
    out = []
    for key in ("set", "holds", "ilc_delay", "ilc_delays", "mode_cell_hz"):
        if have.get(key) != mine[key]:
            out.append((f"{where}: mode {key}", have.get(key), mine[key]))
    for key in ("upper", "stability_margin"):
        a, b = have.get(key), mine[key]
        if not (isinstance(a, (int, float)) and abs(a - b) <= MODE_RTOL * max(abs(a), abs(b))):
            out.append((f"{where}: mode {key}", a, b))
    return out


def mode_report(rep, mode: dict) -> None:
    """The mode proof's verdict in the HTML report (one paragraph, coloured by it).

    Parameters
    ----------
    rep : Report
        The report (:class:`liftedilc.reporting.html.Report`).
    mode : dict
        The ``mode`` section (:func:`mode_summary`).

    Examples
    --------
    >>> from liftedilc.reporting.html import Report
    >>> from liftedilc.scenario.modeproof import mode_report
    >>> rep = Report("r")
    >>> mode_report(rep, {"holds": False, "claim": "NOT proven over the modes of ..."})
    """
    rep.text(f"Flexible mode ([uncertainty] mode): {mode['claim']} "
             "(docs/theory/parameter-boxes.md, \"A flexible mode over its band\").",
             css_class="verdict-ok" if mode["holds"] else "verdict-bad")


def mode_members(sc, plant, ctrl):
    """Sampled modes of the set as exactly checked members (what the synthesis sees).

    :data:`MODE_SAMPLES` natural frequencies across the band, at ``zeta_min`` and each
    non-zero end of the participation interval: a
    :class:`~liftedilc.uncertainty.ParametricSet` of their exact loops. They let the
    synthesis place ``Q`` and ``L`` for the mode and add exact members to the robust
    check; **between** them nothing is claimed by the set itself: the band is proven by
    :func:`mode_proof`.

    Parameters
    ----------
    sc : GenericScenario
        A scenario with ``[uncertainty] mode``.
    plant, ctrl :
        As :func:`mode_proof`.

    Returns
    -------
    ParametricSet
        The sampled loops, labelled ``mode f_n = ... Hz, zeta = ..., p = ...``.

    Raises
    ------
    UnstableLoopError
        When a sampled mode makes the loop unstable (that mode named).

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.modeproof import mode_members
    >>> sc = parse_generic({"plant": {"num": [314.0], "den": [1.0, 314.0]},
    ...                     "uncertainty": {"mode": {"band_hz": [400.0, 500.0],
    ...                                              "zeta_min": 0.05,
    ...                                              "participation": [0.0, 0.1]}},
    ...                     "law": {"type": "p", "kp": 0.3}, "trial": {"N": 50, "dt": 1e-4}})
    >>> ps = mode_members(sc, ct.ss(ct.tf([314.0], [1.0, 314.0])), None)
    >>> len(ps.plants), ps.labels[0]
    (5, 'mode f_n = 400 Hz, zeta = 0.05, p = 0.1')
    """
    from liftedilc.uncertainty import ParametricSet

    spec = sc.uncertainty["mode"]
    m = spec.mode
    loop_at = mode_loop_at(sc, plant, ctrl)
    modes = [(float(f), m.zeta_min, p) for f in np.linspace(*m.band_hz, MODE_SAMPLES)
             for p in sorted(set(m.participation)) if p != 0]
    return ParametricSet([loop_at(x)[0] for x in modes], dt=sc.dt,
                         labels=["mode " + _named(x) for x in modes],
                         name=f"flexible mode samples ({spec.describe()}; the band is proven "
                              "by the mode proof, not by these samples)")


__all__ = ["MODE_RTOL", "MODE_SAMPLES", "NOT_JOINT", "mode_loop_at", "mode_proof",
           "mode_summary", "mode_problems", "mode_report", "mode_members"]

"""Scenario files (TOML): what ``liftedilc certify`` and ``liftedilc synthesize`` read.

A scenario file starts from one of the presets of :mod:`liftedilc.apps.amb.presets` and
overrides what the user wants to change. Every table is optional except ``preset``; unknown
keys are errors (a typo must not silently fall back to a default). The format, with
defaults (see ``examples/scenario.toml`` for a commented copy)::

    schema = 1
    preset = "tang2019-physical"        # or "tang2019-published"
    name = "my-bearing"                 # label in the report

    [plant]                             # AMBParameters fields, SI units
    mass = 1.637                        # kg; also turns, area, pole_angle_deg, x0, i0,
    resistance = 1.0                    # resistance, inductance

    [trial]
    dt = 1e-5                           # s
    N = 1000                            # samples per trial
    trials = 30                         # simulated trials

    [design]                            # physical preset only
    wc = 2000.0                         # inner-loop poles at -wc [1/s]
    beta = 1e-4                         # Q_L = (Gc^T Gc + beta I)^-1 Gc^T
    tau = 5e-5                          # T_f(s) = -(R + Ls s/(tau s + 1))/ki

    [disturbance]
    amplitude = 1.0                     # multiplies the paper's d_k(t)

    [report]
    trials = [2, 5, 10, 30]             # trajectories shown
    references = ["step", "harmonic"]

    [synthesis]                         # liftedilc synthesize (physical preset)
    causal_taps = 40
    lead = 5                            # non-causal taps, pre-actuated window
    q_cutoffs_hz = [700, 1000, 1400]    # Q-filter candidates, tried from the widest down
    q_order = 2                         # Butterworth order of F (Q = |F|^2, zero phase)
    band_hz = [50, 600]                 # task band of the objective
    max_gain = 30.0                     # max |L(e^jw)| (noise amplification)
    design_grid = 128                   # initial SOCP grid (refined automatically)
    certify_N = 1000                    # window of the finite-window certificates (at most
                                        # 1e5 for synthesize; omit: [trial] N)
    window_members = 2                  # worst members certified at certify_N per candidate
    robust_mass = [0.7, 1.8]            # relative mass range; omit: nominal
    robust_resistance = [0.8, 1.25]     # relative resistance range
    amplifier_hz = 5000.0               # amplifier pole of the members; 0: none
    loop_delay = 1                      # samples of delay in the loop of the members
    ilc_delay = 1                       # unknown ILC input delay 0..ilc_delay samples
    lag_hz = 20000.0                    # unmodelled lag of the multiplicative disk; 0: none
    gain_bound = 1e9                    # (accepted for old files; not used; default: none)
    grid = 2048                         # frequencies of the compensation-gain SOCP
    compensation_taps = 16              # causal FIR taps of the synthesized T_f; 0: skip
                                        # (T_f(1) = -R/k_i exactly, always)
    compensation_noise_limit = 1.0      # rms of T_f d_hat under [noise] sigma [V]
    compensation_gain_bound = 10.0      # sup_w |T_f| between grid points [V/N]

    [limits]                            # acceptance limits of synthesize
    voltage = 150.0                     # peak applied voltage [V]
    noise_voltage_rms = 10.0            # trial-stationary voltage rms under sensor noise [V]

    [noise]
    sigma = 1e-7                        # white sensor noise [m rms]

    [reference]
    amplitude = 1e-5                    # harmonic reference of the tracking check [m]
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from liftedilc.apps.amb.model import AMB_DEFAULT
from liftedilc.apps.amb.presets import PRESET_NAMES, Scenario, build_scenario
from liftedilc.errors import LiftedILCError, ScenarioError
from liftedilc.scenario.schema import read_toml

SCHEMA_VERSION = 1

_TABLES = {
    "plant": {f.name for f in dataclasses.fields(AMB_DEFAULT) if f.name != "provenance"},
    "trial": {"dt", "N", "trials"},
    "design": {"wc", "beta", "tau"},
    "disturbance": {"amplitude"},
    "report": {"trials", "references"},
    "synthesis": {"causal_taps", "lead", "grid", "gain_bound", "certify_N", "robust_mass",
                  "robust_resistance", "compensation_taps", "q_cutoffs_hz", "q_order",
                  "band_hz", "max_gain", "design_grid", "window_members", "amplifier_hz",
                  "loop_delay", "ilc_delay", "lag_hz", "compensation_noise_limit",
                  "robust_sensor", "box_cells", "mode_band_hz", "mode_zeta",
                  "mode_participation", "mode_step_hz", "mode_box_participation", "mode_corners",
                  "mode_box_cells", "mode_box_refine", "mode_box_depth",
                  "compensation_gain_bound"},
    "limits": {"voltage", "noise_voltage_rms", "current", "slew"},
    "noise": {"sigma"},
    "reference": {"amplitude"},
}
_TOP = {"schema", "preset", "name"}


@dataclass(frozen=True)
class SynthesisOptions:
    """The ``[synthesis]`` table, with ``[limits]``, ``[noise]`` and ``[reference]``.

    Defaults are those of the module docstring's format; :func:`parse_scenario` builds it
    from a file (each key checked there), so users rarely construct it.

    Parameters
    ----------
    causal_taps, lead : int
        Causal and non-causal (pre-actuated) taps of the learning filter ``L``.
    grid : int
        Frequencies of the compensation-gain SOCP.
    gain_bound : float or None
        Accepted for old files; not used by the robust design (default None).
    certify_N : int or None
        Window of the finite-window certificates (``None``: the scenario's trial ``N``).
    robust_mass, robust_resistance : (float, float) or None
        Relative mass and resistance ranges of the members (``None``: nominal).
    compensation_taps : int
        Causal FIR taps of the synthesized ``T_f`` (0: skip).
    compensation_noise_limit : float
        Largest rms of ``T_f d_hat`` under the sensor noise, V.
    compensation_gain_bound : float
        Bound on ``sup_w |T_f|`` between grid points, V/N.
    q_cutoffs_hz : tuple of float
        Q-filter cutoff candidates, Hz, tried from the widest down.
    q_order : int
        Butterworth order of ``F`` (``Q = |F|^2``, zero phase).
    band_hz : (float, float)
        Task band of the objective, Hz.
    max_gain : float
        Largest ``|L(e^{jw})|``.
    design_grid : int
        Initial SOCP grid (refined automatically).
    window_members : int
        Worst members certified at ``certify_N`` per candidate.
    amplifier_hz, lag_hz : float or None
        Amplifier pole of the members and the unmodelled lag of the multiplicative
        disk, Hz (``None``: none).
    loop_delay, ilc_delay : int
        Samples of delay in the members' loop; unknown ILC input delay ``0..ilc_delay``.
    voltage_limit, noise_voltage_limit : float
        ``[limits] voltage`` (peak applied voltage, V) and ``noise_voltage_rms``
        (trial-stationary voltage rms under sensor noise, V).
    robust_sensor : (float, float) or None
        Sensor-gain interval: with it the mass x R x sensor box is proven as a whole.
    box_cells : (int, int, int)
        Cells of that box per parameter (mass, resistance, sensor).
    current_limit : float or None
        ``[limits] current``: ``|i_c|`` limit, A (``None``: the bias ``i0``).
    slew_limit : float or None
        ``[limits] slew``: voltage slew limit, V/sample (``None``: none).
    mode_band_hz : (float, float) or None
        Band of a flexible rotor mode, Hz (``None``: no mode).
    mode_zeta, mode_participation, mode_step_hz : float
        That mode's least damping, its participation and the sampling step, Hz.
    mode_corners : bool
        Sample the mode at the box's corner loops too (mass, R, sensor gain ends, each
        amplifier option and loop delay), not only at the nominal loop: a design for the mode
        together with the box.
    mode_box_participation : float or None
        With it (and ``robust_sensor``), every participation from 0 to this value is proven
        **together with** the whole box (:func:`~liftedilc.apps.amb.mode_box.mode_box_proof`;
        minutes, not seconds); ``None``: not asked.
    mode_box_cells : (int, int, int) or None
        The cells that proof starts from (``None``: ``box_cells``).
    mode_box_refine, mode_box_depth : float, int
        Its cells whose bound reaches ``mode_box_refine`` are split, at most
        ``mode_box_depth`` times (defaults 1.0 and 3, what folders written before these keys
        were proven with).
    noise_sigma : float
        ``[noise] sigma``: white sensor noise, m rms.
    reference_amplitude : float
        ``[reference] amplitude``: harmonic reference of the tracking check, m.

    Examples
    --------
    >>> from liftedilc.apps.amb.scenariofile import SynthesisOptions, parse_scenario
    >>> SynthesisOptions().q_cutoffs_hz
    (700.0, 1000.0, 1400.0)
    >>> so = parse_scenario({"preset": "tang2019-physical",
    ...                      "synthesis": {"amplifier_hz": 0}}).synthesis
    >>> so.amplifier_hz is None, so.causal_taps
    (True, 40)
    """

    causal_taps: int = 40
    lead: int = 5
    grid: int = 2048
    gain_bound: float | None = None
    #: Window of the finite-window certificates; ``None``: the scenario's trial N.
    certify_N: int | None = None
    robust_mass: tuple[float, float] | None = None
    robust_resistance: tuple[float, float] | None = None
    compensation_taps: int = 16
    compensation_noise_limit: float = 1.0
    compensation_gain_bound: float = 10.0
    q_cutoffs_hz: tuple[float, ...] = (700.0, 1000.0, 1400.0)
    q_order: int = 2
    band_hz: tuple[float, float] = (50.0, 600.0)
    max_gain: float = 30.0
    design_grid: int = 128
    window_members: int = 2
    amplifier_hz: float | None = 5000.0
    loop_delay: int = 1
    ilc_delay: int = 1
    lag_hz: float | None = 20e3
    voltage_limit: float = 150.0
    noise_voltage_limit: float = 10.0
    #: Sensor-gain interval; with it the mass x R x sensor box is **proven** as a whole
    #: (``box_cells`` cells, :mod:`liftedilc.apps.amb.box`) instead of sampled on a grid.
    robust_sensor: tuple[float, float] | None = None
    box_cells: tuple[int, int, int] = (12, 3, 3)
    #: ``|i_c|`` limit of the coil control current [A] (``None``: the bias ``i0``, unipolar
    #: coils) and the voltage slew limit [V/sample] (``None``: none; given, it is enforced
    #: through the constrained update like the voltage and checked on the nonlinear run).
    current_limit: float | None = None
    slew_limit: float | None = None
    #: A flexible rotor mode anywhere in ``mode_band_hz`` (damping ``>= mode_zeta``,
    #: participation ``mode_participation``; sampled every ``mode_step_hz`` at the nominal
    #: loop and both ILC delays as members of the synthesis, then proven over the whole
    #: band for the shipped law by :func:`~liftedilc.apps.amb.box.scenario_mode_proof`;
    #: ``None``: no mode).
    mode_band_hz: tuple[float, float] | None = None
    mode_zeta: float = 0.005
    mode_participation: float = 0.1
    mode_step_hz: float = 4.0
    #: Participation up to which the mode is proven together with the whole box (``None``:
    #: not asked; the mode is then proven at the nominal loop only).
    mode_box_participation: float | None = None
    #: Sample the mode at the box's corners too (a design for the mode with the box).
    mode_corners: bool = False
    #: The cells the proof of the mode with the box starts from (``None``: ``box_cells``),
    #: and its refinement: cells whose bound reaches ``mode_box_refine`` are split in the
    #: parameters that dominate their interpolation term, at most ``mode_box_depth`` times
    #: (:func:`~liftedilc.apps.amb.mode_box.mode_box_proof`). A coarse start refined where
    #: the bound needs it proves the shipped design with about half the vertex proofs of
    #: the uniform 12 x 3 x 3 grid (docs/performance.md).
    mode_box_cells: tuple[int, int, int] | None = None
    mode_box_refine: float = 1.0
    mode_box_depth: int = 3

    def mode_kwargs(self, params, feedback) -> dict | None:
        """:func:`~liftedilc.apps.amb.box.mode_scan` arguments (``None``: no mode band)."""
        if self.mode_band_hz is None:
            return None
        kw = {"band_hz": self.mode_band_hz, "zeta": self.mode_zeta,
              "participation": self.mode_participation, "step_hz": self.mode_step_hz,
              "params": params, "feedback": feedback}
        if self.mode_corners:
            ends = lambda r: tuple(sorted({*(r or (1.0, 1.0))}))      # noqa: E731
            kw.update(masses=ends(self.robust_mass), resistances=ends(self.robust_resistance),
                      sensors=ends(self.robust_sensor),
                      amplifiers=(None,) if self.amplifier_hz is None else (
                          None, self.amplifier_hz),
                      loop_delays=(0,) if not self.loop_delay else (0, self.loop_delay))
        return kw
    noise_sigma: float = 1e-7
    reference_amplitude: float = 1e-5


@dataclass(frozen=True)
class ScenarioFile:
    """A parsed scenario file: the built :class:`~liftedilc.apps.amb.Scenario` and options.

    Made by :func:`parse_scenario` and :func:`load_scenario`.

    Parameters
    ----------
    scenario : Scenario
        The preset with the file's overrides.
    name : str
        Label in the report.
    report_trials : tuple of int
        ``[report] trials``: the trials whose trajectories are shown.
    references : tuple of str
        ``[report] references`` (``"step"``, ``"harmonic"``).
    synthesis : SynthesisOptions
        ``[synthesis]`` with ``[limits]``, ``[noise]`` and ``[reference]``.
    source : str
        Where it was read from (a path, or ``"<dict>"``).
    raw : dict
        The TOML content as read.

    Examples
    --------
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> sf = parse_scenario({"preset": "tang2019-physical", "name": "mine"})
    >>> sf.name, sf.references, sf.source
    ('mine', ('step', 'harmonic'), '<dict>')
    """

    scenario: Scenario
    name: str
    report_trials: tuple[int, ...]
    references: tuple[str, ...]
    synthesis: SynthesisOptions
    source: str
    raw: dict


def _number(value, where: str, *, integer: bool = False, positive: bool = True):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where} must be a number, got {value!r}")
    if integer and not (isinstance(value, int) or float(value).is_integer()):
        raise ScenarioError(f"{where} must be an integer, got {value!r}")
    if not math.isfinite(value):
        raise ScenarioError(f"{where} must be finite, got {value!r}")
    if positive and value <= 0:
        raise ScenarioError(f"{where} must be > 0, got {value!r}")
    return int(value) if integer else float(value)


def _flag(value, where: str) -> bool:
    if not isinstance(value, bool):
        raise ScenarioError(f"{where} must be true or false, got {value!r}")
    return value


def _signed(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not -1 < value < 1:
        raise ScenarioError(f"{where} must be a number in (-1, 1), got {value!r}")
    return float(value)


def _range(value, where: str) -> tuple[float, float]:
    if (not isinstance(value, list) or len(value) != 2):
        raise ScenarioError(f"{where} must be a list [low, high] of relative factors, got "
                            f"{value!r}")
    lo, hi = (_number(v, where) for v in value)
    if not lo <= 1.0 <= hi:
        raise ScenarioError(f"{where} must bracket the nominal value 1.0, got {value!r}")
    return lo, hi


def _check_top(data, source: str) -> None:
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a TOML table, got {type(data)}")
    for key in data:
        if key not in _TOP and key not in _TABLES:
            raise ScenarioError(
                f"{source}: unknown key {key!r}; valid: "
                + ", ".join(sorted(_TOP | set(_TABLES))))


def _tables(data: dict, source: str) -> dict[str, dict]:
    """The optional tables, each checked for unknown keys (a typo must not pass silently)."""
    tables = {}
    for tname, allowed in _TABLES.items():
        t = data.get(tname, {})
        if not isinstance(t, dict):
            raise ScenarioError(f"{source}: [{tname}] must be a table, got {t!r}")
        for key in t:
            if key not in allowed:
                raise ScenarioError(f"{source}: unknown key {key!r} in [{tname}]; valid: "
                                    + ", ".join(sorted(allowed)))
        tables[tname] = t
    return tables


def _header(data: dict, source: str) -> tuple[str, str]:
    """``(preset, name)`` after checking the schema version."""
    schema = data.get("schema", SCHEMA_VERSION)
    if schema != SCHEMA_VERSION:
        raise ScenarioError(f"{source}: schema = {schema!r} is not supported (this version "
                            f"reads schema = {SCHEMA_VERSION})")
    preset = data.get("preset")
    if preset not in PRESET_NAMES:
        raise ScenarioError(f"{source}: preset must be one of "
                            + ", ".join(repr(n) for n in PRESET_NAMES) + f"; got {preset!r}")
    name = data.get("name", preset)
    if not isinstance(name, str) or not name:
        raise ScenarioError(f"{source}: name must be a non-empty string, got {name!r}")
    return preset, name


def _report_options(rep: dict, trials: int, source: str) -> tuple[tuple, tuple]:
    """``(report_trials, references)`` of the ``[report]`` table."""
    rtrials = rep.get("trials", [2, 5, 10, 30])
    if not isinstance(rtrials, list) or not rtrials:
        raise ScenarioError(f"{source}: [report] trials must be a non-empty list, got "
                            f"{rtrials!r}")
    rtrials = tuple(_number(k, "[report] trials", integer=True) for k in rtrials)
    if max(rtrials) > trials:
        raise ScenarioError(f"{source}: [report] trials {max(rtrials)} exceeds [trial] trials "
                            f"= {trials}")
    refs = rep.get("references", ["step", "harmonic"])
    if (not isinstance(refs, list) or not refs
            or any(r not in ("step", "harmonic") for r in refs)):
        raise ScenarioError(f"{source}: [report] references must be a list of 'step', "
                            f"'harmonic'; got {refs!r}")
    return rtrials, tuple(refs)


def _numbers(value, where: str, length: int | None = None) -> tuple[float, ...]:
    if (not isinstance(value, list) or not value
            or (length is not None and len(value) != length)):
        want = f"a list of {length} numbers" if length else "a non-empty list of numbers"
        raise ScenarioError(f"{where} must be {want}, got {value!r}")
    return tuple(_number(v, where) for v in value)


#: Most cells of ``[synthesis] box_cells`` or ``mode_box_cells`` (their product): every cell
#: costs its vertices' loop proofs, tens of milliseconds each (the shipped 12 x 3 x 3 box
#: has 108; this is about an hour of proofs).
MAX_BOX_CELLS = 20_000

#: Largest ``[synthesis] mode_box_depth``: every level may double the cells (and their new
#: vertex proofs) where the bound stays above ``mode_box_refine``.
MODE_BOX_MAX_DEPTH = 10

#: Largest window of the finite-window certificates: structured maps, proven without a
#: dense SVD (docs/theory/structured-maps.md); 1e5 is the longest window the structured
#: bound is measured on (docs/performance.md).
MAX_CERTIFY_N = 100_000


def _cells(value, what: str) -> tuple[int, int, int]:
    """Cells of the box per parameter: three positive integers, at most
    :data:`MAX_BOX_CELLS` cells in all."""
    cells = tuple(int(_number(v, what, integer=True)) for v in _numbers(value, what, 3))
    if math.prod(cells) > MAX_BOX_CELLS:
        raise ScenarioError(f"{what} = {list(cells)} asks for {math.prod(cells)} cells (each "
                            f"with its vertex proofs): at most {MAX_BOX_CELLS}")
    return cells


def _check_mode_box_keys(syn: dict) -> None:
    """The keys that tune the proof of the mode with the box need that proof, and a depth
    within :data:`MODE_BOX_MAX_DEPTH`."""
    tuning = sorted({"mode_box_cells", "mode_box_refine", "mode_box_depth"} & set(syn))
    if tuning and "mode_box_participation" not in syn:
        raise ScenarioError(f"[synthesis] {', '.join(tuning)} tune the proof of the mode with "
                            "the box: they need mode_box_participation")
    if "mode_box_depth" in syn and not 0 <= _number(
            syn["mode_box_depth"], "[synthesis] mode_box_depth", integer=True,
            positive=False) <= MODE_BOX_MAX_DEPTH:
        # Each level may double the cells where the bound stays high.
        raise ScenarioError(f"[synthesis] mode_box_depth must be an integer in 0.."
                            f"{MODE_BOX_MAX_DEPTH}, got {syn['mode_box_depth']!r}")


def _synthesis_options(syn: dict, tables: dict) -> SynthesisOptions:
    d = SynthesisOptions()
    _check_mode_box_keys(syn)
    if "mode_box_participation" in syn and not {"mode_band_hz", "robust_sensor"} <= set(syn):
        raise ScenarioError("[synthesis] mode_box_participation = "
                            f"{syn['mode_box_participation']!r} needs mode_band_hz (the mode) "
                            "and robust_sensor (the box) in [synthesis]")
    if syn.get("mode_box_participation", 1) == 0:
        raise ScenarioError("[synthesis] mode_box_participation must not be 0")

    def num(key, **kw):
        return _number(syn.get(key, getattr(d, key)), f"[synthesis] {key}", **kw)

    def optional(key):
        # 0 switches the effect off (no amplifier pole, no lag disk).
        v = _number(syn.get(key, getattr(d, key) or 0.0), f"[synthesis] {key}",
                    positive=False)
        return v or None
    # Checked against MAX_CERTIFY_N by synthesize only: `certify` ignores the table.
    certify_N = None if "certify_N" not in syn else num("certify_N", integer=True)
    band = (_numbers(syn["band_hz"], "[synthesis] band_hz", 2) if "band_hz" in syn
            else d.band_hz)
    if band[0] >= band[1]:
        raise ScenarioError(f"[synthesis] band_hz must be [low, high] with low < high, got "
                            f"{list(band)}")
    lim, noise, ref = tables["limits"], tables["noise"], tables["reference"]
    return SynthesisOptions(
        causal_taps=num("causal_taps", integer=True),
        lead=num("lead", integer=True, positive=False),
        grid=num("grid", integer=True),
        gain_bound=(None if "gain_bound" not in syn
                    else _number(syn["gain_bound"], "[synthesis] gain_bound")),
        certify_N=certify_N,
        robust_mass=(None if "robust_mass" not in syn
                     else _range(syn["robust_mass"], "[synthesis] robust_mass")),
        robust_resistance=(None if "robust_resistance" not in syn
                           else _range(syn["robust_resistance"],
                                       "[synthesis] robust_resistance")),
        compensation_taps=num("compensation_taps", integer=True, positive=False),
        compensation_noise_limit=num("compensation_noise_limit"),
        compensation_gain_bound=num("compensation_gain_bound"),
        q_cutoffs_hz=(_numbers(syn["q_cutoffs_hz"], "[synthesis] q_cutoffs_hz")
                      if "q_cutoffs_hz" in syn else d.q_cutoffs_hz),
        q_order=num("q_order", integer=True), band_hz=band, max_gain=num("max_gain"),
        design_grid=num("design_grid", integer=True),
        window_members=num("window_members", integer=True, positive=False),
        amplifier_hz=optional("amplifier_hz"),
        loop_delay=num("loop_delay", integer=True, positive=False),
        ilc_delay=num("ilc_delay", integer=True, positive=False),
        lag_hz=optional("lag_hz"),
        voltage_limit=_number(lim.get("voltage", d.voltage_limit), "[limits] voltage"),
        current_limit=(None if "current" not in lim
                       else _number(lim["current"], "[limits] current")),
        slew_limit=None if "slew" not in lim else _number(lim["slew"], "[limits] slew"),
        mode_band_hz=(None if "mode_band_hz" not in syn
                      else _numbers(syn["mode_band_hz"], "[synthesis] mode_band_hz", 2)),
        mode_zeta=num("mode_zeta") if "mode_zeta" in syn else d.mode_zeta,
        mode_participation=(d.mode_participation if "mode_participation" not in syn else
                            _signed(syn["mode_participation"],
                                    "[synthesis] mode_participation")),
        mode_step_hz=num("mode_step_hz") if "mode_step_hz" in syn else d.mode_step_hz,
        mode_box_participation=(None if "mode_box_participation" not in syn else _signed(
            syn["mode_box_participation"], "[synthesis] mode_box_participation")),
        mode_corners=_flag(syn.get("mode_corners", False), "[synthesis] mode_corners"),
        mode_box_cells=(None if "mode_box_cells" not in syn else _cells(
            syn["mode_box_cells"], "[synthesis] mode_box_cells")),
        mode_box_refine=num("mode_box_refine"),
        mode_box_depth=num("mode_box_depth", integer=True, positive=False),
        robust_sensor=(None if "robust_sensor" not in syn
                       else _range(syn["robust_sensor"], "[synthesis] robust_sensor")),
        box_cells=(d.box_cells if "box_cells" not in syn else _cells(
            syn["box_cells"], "[synthesis] box_cells")),
        noise_voltage_limit=_number(lim.get("noise_voltage_rms", d.noise_voltage_limit),
                                    "[limits] noise_voltage_rms"),
        noise_sigma=_number(noise.get("sigma", d.noise_sigma), "[noise] sigma"),
        reference_amplitude=_number(ref.get("amplitude", d.reference_amplitude),
                                    "[reference] amplitude"))


def _build(preset: str, plant: dict, design: dict, trial: tuple, amplitude: float,
           source: str) -> Scenario:
    dt, N, trials = trial
    try:
        params = dataclasses.replace(AMB_DEFAULT, **plant)
        return build_scenario(preset, params=params, dt=dt, N=N, trials=trials,
                              disturbance_amplitude=amplitude, **design)
    except ScenarioError:
        raise
    except (LiftedILCError, ArithmeticError, ValueError, np.linalg.LinAlgError) as exc:
        # Parameters that pass their own checks can still make a degenerate design (e.g.
        # x0 = 1e-9 overflows the stiffness): name the tables that were set.
        given = {k: v for k, v in (("plant", plant), ("design", design)) if v}
        raise ScenarioError(f"{source}: the scenario cannot be built with {given or 'defaults'}"
                            f" (trial dt = {dt}, N = {N}): {exc}") from exc


def parse_scenario(data: dict, *, source: str = "<dict>") -> ScenarioFile:
    """Build a :class:`ScenarioFile` from the TOML content (a dict).

    Parameters
    ----------
    data : dict
        The file's content (the format of the module docstring).
    source : str, optional
        Named in error messages and recorded (default ``"<dict>"``); keyword-only.

    Returns
    -------
    ScenarioFile
        The built scenario with its report and synthesis options.

    Raises
    ------
    ScenarioError
        Naming the table, key and value that are wrong, or why the scenario cannot be built.

    Examples
    --------
    >>> from liftedilc.apps.amb.scenariofile import parse_scenario
    >>> sf = parse_scenario({"preset": "tang2019-physical", "trial": {"N": 200}})
    >>> sf.scenario.N, sf.scenario.dt
    (200, 1e-05)
    """
    _check_top(data, source)
    preset, name = _header(data, source)
    tables = _tables(data, source)
    plant = {}
    for key, val in tables["plant"].items():
        if key == "pole_angle_deg":
            plant[key] = _number(val, f"[plant] {key}", positive=False)
        else:
            plant[key] = _number(val, f"[plant] {key}")
    trial = tables["trial"]
    dt = _number(trial.get("dt", 1e-5), "[trial] dt")
    N = _number(trial.get("N", 1000), "[trial] N", integer=True)
    trials = _number(trial.get("trials", 30), "[trial] trials", integer=True)
    design = {k: _number(v, f"[design] {k}") for k, v in tables["design"].items()}
    if design and preset != "tang2019-physical":
        raise ScenarioError(f"{source}: [design] applies to the physical preset only "
                            f"(preset = {preset!r})")
    amplitude = _number(tables["disturbance"].get("amplitude", 1.0),
                        "[disturbance] amplitude", positive=False)
    rtrials, refs = _report_options(tables["report"], trials, source)
    so = _synthesis_options(tables["synthesis"], tables)
    scenario = _build(preset, plant, design, (dt, N, trials), amplitude, source)
    return ScenarioFile(scenario=scenario, name=name, report_trials=rtrials,
                        references=refs, synthesis=so, source=source, raw=data)


def load_scenario(path: str | os.PathLike) -> ScenarioFile:
    """Read and build a scenario file; :class:`ScenarioError` names what is wrong.

    Parameters
    ----------
    path : path
        The TOML file.

    Returns
    -------
    ScenarioFile
        As :func:`parse_scenario`, with ``source`` the path.

    Raises
    ------
    ScenarioError
        For a file that cannot be read or parsed, or a wrong table, key or value (the
        message names the file).

    Examples
    --------
    >>> import pathlib, tempfile
    >>> from liftedilc.apps.amb.scenariofile import load_scenario
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "s.toml"
    >>> _ = p.write_text('preset = "tang2019-physical"\\n[trial]\\nN = 200\\n')
    >>> load_scenario(p).scenario.N
    200
    """
    path = Path(path)
    data = read_toml(path)
    try:
        return parse_scenario(data, source=str(path))
    except ScenarioError as exc:
        if str(path) in str(exc):
            raise
        # Value checks name the key and the value; the user also needs the file.
        raise ScenarioError(f"{path}: {exc}") from exc

r"""``[uncertainty] box``: a continuous box over a generic plant's coefficients, proven.

A generic scenario states intervals for coefficients of its **continuous-time** plant,

.. code-block:: toml

    [uncertainty]
    box = { "den[1]" = [0.8, 1.25], gain = [0.9, 1.1] }
    box_cells = 4                     # or a table per parameter: { "den[1]" = 6, gain = 2 }

and ``certify`` / ``synthesize`` prove the robust condition for **every** plant of the box
(not only at samples). The names: ``num[i]``, ``den[i]`` (a ``tf`` plant; ``i`` indexes the
coefficient list as written, highest power first), ``zeros[i]``, ``poles[i]`` (a ``zpk``
plant, real roots) and ``gain`` (the ``zpk`` gain, or a factor multiplying a ``tf``'s
numerator, nominally 1). Every plant coefficient is then affine in each parameter
separately (multilinear), which is what the rigorous cover of
:mod:`liftedilc.parameter_box` needs: each parameter interval is split into cells, every
grid vertex is an exactly checked member (the ``[loop]`` closed around the plant at that
vertex, or the plant itself without a loop), and each vertex carries the interpolation
disk ``sum_j h_j^2/8 sup |d_j^2 g|`` of its cells (:func:`liftedilc.parameter_box.
vertex_cover`, ``docs/theory/parameter-boxes.md``). A model weight ``[uncertainty] weight``
around every box member scales that disk by ``1 + |W|`` (the interpolation error of the
weighted term, by the same convexity argument). A vertex or cell whose loop is unstable,
or for which stability of every member cannot be proven, is named (exit 2: the stated set
contains a loop no learning can be certified on).
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field

import numpy as np

from liftedilc.errors import ScenarioError, UnstableLoopError
from liftedilc.uncertainty import ParametricSet

#: Default number of cells per box parameter (``[uncertainty] box_cells``).
BOX_CELLS = 4

_NAME = re.compile(r"^(num|den|zeros|poles)\[(\d+)\]$")


@dataclass(frozen=True)
class BoxSpec:
    """The checked ``[uncertainty] box``: ``(name, low, high)`` per parameter and cells.

    Parameters
    ----------
    params : tuple of (str, float, float)
        Each box parameter with its interval.
    cells : tuple of int
        Cells of each parameter's interval.

    Examples
    --------
    >>> from liftedilc.scenario.parambox import BoxSpec
    >>> BoxSpec((("gain", 0.9, 1.1),), (2,)).edges()
    [array([0.9, 1. , 1.1])]
    """

    params: tuple
    cells: tuple

    def edges(self) -> list[np.ndarray]:
        """The cell edges of each parameter."""
        return [np.linspace(lo, hi, c + 1) for (_, lo, hi), c in
                zip(self.params, self.cells, strict=True)]

    def describe(self) -> str:
        """``den[1] in [0.8, 1.25] x gain in [0.9, 1.1] (4 x 2 cells)``."""
        box = " x ".join(f"{n} in [{lo:.6g}, {hi:.6g}]" for n, lo, hi in self.params)
        return f"{box} ({' x '.join(str(c) for c in self.cells)} cells)"


def _err(source: str, where: str, value, why: str) -> ScenarioError:
    return ScenarioError(f"{source}: {where} = {value!r}: {why}")


def _valid_names(plant) -> list[str]:
    d = plant.data
    if plant.form == "tf":
        return (["gain"] + [f"num[{i}]" for i in range(len(d["num"]))]
                + [f"den[{i}]" for i in range(len(d["den"]))])
    return (["gain"] + [f"zeros[{i}]" for i in range(len(d["zeros"]))]
            + [f"poles[{i}]" for i in range(len(d["poles"]))])


def box_spec(t: dict, plant, source: str) -> BoxSpec | None:
    """Check ``[uncertainty] box`` and ``box_cells`` against the ``[plant]`` model.

    Parameters
    ----------
    t : dict
        The ``[uncertainty]`` table as read.
    plant : SystemSpec or None
        The checked ``[plant]`` model.
    source : str
        The file name, for messages.

    Returns
    -------
    BoxSpec or None
        ``None`` when the table has no ``box``.

    Raises
    ------
    ScenarioError
        For an unknown coefficient, an empty or non-numeric interval, a discrete, state-space,
        MIMO or measured plant, a complex root, bad ``box_cells``, or ``sensor_gain`` with a
        box (naming the key and the value).

    Examples
    --------
    >>> from liftedilc.scenario.schema import SystemSpec
    >>> from liftedilc.scenario.parambox import box_spec
    >>> plant = SystemSpec("tf", {"num": [1.0], "den": [1.0, 2.0, 1.0]})
    >>> box_spec({"box": {"den[1]": [1.5, 2.5]}, "box_cells": 3}, plant, "f.toml").describe()
    'den[1] in [1.5, 2.5] (3 cells)'
    >>> box_spec({"box": {"den[5]": [1.5, 2.5]}}, plant, "f.toml")
    Traceback (most recent call last):
    ...
    liftedilc.errors.ScenarioError: f.toml: [uncertainty] box = {'den[5]': [1.5, 2.5]}: \
unknown coefficient 'den[5]'; valid: gain, num[0], den[0], den[1], den[2]
    """
    if "box" not in t:
        if "box_cells" in t:
            raise _err(source, "[uncertainty] box_cells", t["box_cells"], "needs a box")
        return None
    box, where = t["box"], "[uncertainty] box"
    if not isinstance(box, dict) or not box:
        raise _err(source, where, box, 'must be a table {"name" = [low, high], ...}')
    if plant is None:
        raise _err(source, where, box, "needs a model [plant] (num/den or zeros/poles/gain), "
                   "not a measured impulse response")
    if plant.dt is not None:
        raise _err(source, where, box, f"is a box of a continuous-time plant's coefficients, "
                   f"but [plant] dt = {plant.dt!r} makes it discrete: give the continuous "
                   "model (sampled by ZOH at [trial] dt)")
    if plant.form == "ss" or isinstance(plant.data.get("num", [0])[0], list):
        raise _err(source, where, box, "needs a SISO tf (num/den) or zpk (zeros/poles/gain) "
                   "[plant], whose coefficients are multilinear in the named parameters")
    if "sensor_gain" in t:
        raise _err(source, where, box, "does not combine with [uncertainty] sensor_gain")
    valid = _valid_names(plant)
    params = []
    for name, val in box.items():
        if name not in valid:
            raise _err(source, where, box, f"unknown coefficient {name!r}; valid: "
                       + ", ".join(valid))
        if not isinstance(val, list) or len(val) != 2:
            raise _err(source, f"{where} {name}", val, "must be [low, high]")
        lo, hi = (_number(v, f"{where} {name}", source) for v in val)
        if hi < lo:
            raise _err(source, f"{where} {name}", val, "is an empty interval (high < low)")
        m = _NAME.match(name)
        if m and m.group(1) in ("zeros", "poles") and isinstance(
                plant.data[m.group(1)][int(m.group(2))], complex):
            raise _err(source, f"{where} {name}", val, "names a complex root: a box is over "
                       "real roots only (a complex pair is not multilinear in re, im)")
        if name == "den[0]" and lo <= 0.0 <= hi:
            raise _err(source, f"{where} {name}", val, "contains 0: the leading denominator "
                       "coefficient must keep its sign (the plant's order would change)")
        params.append((name, float(lo), float(hi)))
    return BoxSpec(tuple(params), _cells(t.get("box_cells", BOX_CELLS), params, source))


def _number(value, where: str, source: str, *, cells: bool = False):
    """A finite number (``cells``: an integer >= 1), as the schema's ``number`` checks."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(source, where, value, "must be a number")
    if not math.isfinite(value):
        raise _err(source, where, value, "must be finite")
    if cells and not (float(value).is_integer() and value >= 1):
        raise _err(source, where, value, "must be an integer >= 1")
    return int(value) if cells else float(value)


def _cells(value, params, source: str) -> tuple:
    where = "[uncertainty] box_cells"
    if isinstance(value, dict):
        extra = sorted(set(value) - {n for n, _, _ in params})
        if extra:
            raise _err(source, where, value, f"names {', '.join(extra)}, not in the box")
        return tuple(_number(value.get(n, BOX_CELLS), f"{where} {n}", source, cells=True)
                     for n, _, _ in params)
    c = _number(value, where, source, cells=True)
    return tuple(c for _ in params)


def coefficients(plant, spec: BoxSpec, theta) -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` of the continuous plant with the box parameters set to ``theta``.

    Leading numerator zeros are dropped (the cover needs the true degree, but a zero that
    is itself a box parameter is kept); the denominator is taken as written.

    Parameters
    ----------
    plant : SystemSpec
        The scenario's continuous plant as written (``sc.plant``: a ``tf`` or ``zpk``
        form with its ``data``), not a python-control system.
    spec : BoxSpec
        The box (:func:`box_spec`).
    theta : sequence of float
        One value per box parameter, in the order of ``spec.params``.

    Returns
    -------
    (num, den) : (ndarray, ndarray)
        Polynomial coefficients in ``s``, highest power first; ``num`` includes the gain.

    Raises
    ------
    ValueError
        If ``theta`` has not one value per box parameter.

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.parambox import coefficients
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [0.01, 1.0]},
    ...                     "uncertainty": {"box": {"den[0]": [0.008, 0.012],
    ...                                             "gain": [0.9, 1.1]}},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.001}})
    >>> coefficients(sc.plant, sc.uncertainty["box"], (0.012, 1.1))
    (array([1.1]), array([0.012, 1.   ]))
    """
    d, theta = plant.data, [float(x) for x in theta]
    vals = {n: v for (n, _, _), v in zip(spec.params, theta, strict=True)}
    gain = vals.get("gain", 1.0 if plant.form == "tf" else float(d["gain"]))
    if plant.form == "tf":
        num = [vals.get(f"num[{i}]", c) for i, c in enumerate(d["num"])]
        den = [vals.get(f"den[{i}]", c) for i, c in enumerate(d["den"])]
    else:
        zs = [vals.get(f"zeros[{i}]", z) for i, z in enumerate(d["zeros"])]
        ps = [vals.get(f"poles[{i}]", p) for i, p in enumerate(d["poles"])]
        num, den = (np.atleast_1d(np.real(np.poly(r))).tolist() for r in (zs, ps))
    keep = next((i for i, c in enumerate(num) if c != 0 or f"num[{i}]" in vals), len(num))
    return gain * np.asarray(num[keep:], float), np.asarray(den, float)


def _label(spec: BoxSpec):
    def label(theta) -> str:
        return "box " + ", ".join(f"{n} = {v:.6g}" for (n, _, _), v in
                                  zip(spec.params, theta, strict=True))
    return label


def _loop_at(sc, spec: BoxSpec, label, ctrl):
    """``theta -> (T, V)``: the exact loop at ``theta`` (``V = None`` without a loop)."""
    import control as ct

    from liftedilc.loops import inner_loop

    def loop_at(theta):
        num, den = coefficients(sc.plant, spec, theta)
        plant = ct.ss(ct.tf(num, den))
        if ctrl is None:
            pd = ct.c2d(plant, sc.dt, "zoh")
            rho = float(np.max(np.abs(np.linalg.eigvals(pd.A)))) if pd.nstates else 0.0
            if rho >= 1.0:
                raise UnstableLoopError(f"{label(theta)}: the plant is unstable (pole at "
                                        f"|z| = {rho:.6g}) and there is no [loop]")
            return pd, None
        try:
            s = inner_loop(plant, ctrl, dt=sc.dt).system
        except UnstableLoopError as exc:
            raise UnstableLoopError(f"{label(theta)}: {exc}") from exc
        return s[0, 0], s[1, 0]
    return loop_at


@dataclass(frozen=True)
class BoxMembers(ParametricSet):
    """The vertices of a parameter box with their disks (a :class:`ParametricSet`).

    Its :meth:`record` names the box and its vertices but not the disks (tables of
    ``BOX_GRID / 2`` values per vertex, megabytes for a few dozen vertices): they are
    recomputed from the scenario's ``[uncertainty] box``, as ``liftedilc verify DIR`` does.
    Built by :func:`box_uncertainty`.

    Parameters
    ----------
    plants : sequence of control systems
        The members (the loop or plant at each vertex), as for ``ParametricSet``.
    dt : float, optional
        Sample time in seconds for continuous members; keyword-only.
    labels : sequence of str, optional
        Names of the members (``box name = value, ...``).
    name : str, optional
        Label shown in reports (:func:`box_name`).
    radii : sequence of MultiplicativeWeight or None, optional
        Each vertex's interpolation disk as a weight table.
    box : dict, optional
        ``{"parameters": {name: [low, high]}, "cells": {name: cells}}``, recorded.

    Raises
    ------
    ParameterError, DimensionError, SystemTypeError, SampleTimeError
        As :class:`~liftedilc.uncertainty.ParametricSet`.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc.scenario.parambox import BoxMembers
    >>> m = BoxMembers((ct.tf([1.0], [1.0, -0.5], 1.0),), labels=("box gain = 1",),
    ...                box={"parameters": {"gain": [0.9, 1.1]}, "cells": {"gain": 2}})
    >>> r = m.record()
    >>> r["kind"], r["labels"], r["box"]["cells"]
    ('box', ['box gain = 1'], {'gain': 2})
    """

    box: dict = field(default_factory=dict)
    kind: str = field(default="box", init=False)

    def record(self) -> dict:
        return {"kind": self.kind, "name": self.name, "labels": list(self.labels),
                "box": self.box, "disks": "recomputed from the scenario's [uncertainty] box"}


def box_uncertainty(sc, weight=None, controller=None):
    """The box as exactly checked vertices with interpolation disks (a ParametricSet).

    Parameters
    ----------
    sc : GenericScenario
        A scenario whose ``[uncertainty]`` has a ``box`` (:func:`box_spec`).
    weight : MultiplicativeWeight, optional
        The scenario's model weight (the disks are scaled by ``1 + |W|``).
    controller : control system, optional
        The ``[loop]`` controller (continuous: Tustin at ``[trial] dt``, as ``certify``
        closes it); ``None``: no loop, the ILC acts on the sampled plant.

    Returns
    -------
    BoxMembers
        A :class:`~liftedilc.uncertainty.ParametricSet`: one member per grid vertex
        (labelled ``box name = value, ...``), each with its additive disk; named
        ``parameter box ...: proven over the box``.

    Raises
    ------
    UnstableLoopError
        When a vertex's loop is unstable, or a cell has no proof that every member is
        stable (the first such cell or vertex named; how many there are).

    Examples
    --------
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.parambox import box_uncertainty
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [0.01, 1.0]},
    ...                     "loop": {"num": [2.0], "den": [1.0]},
    ...                     "uncertainty": {"box": {"den[0]": [0.008, 0.012]}, "box_cells": 2},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.001}})
    >>> import control as ct
    >>> ps = box_uncertainty(sc, controller=ct.tf([2.0], [1.0]))
    >>> ps.labels
    ('box den[0] = 0.008', 'box den[0] = 0.01', 'box den[0] = 0.012')
    """
    from liftedilc.parameter_box import BOX_GRID, RationalFamily, vertex_cover
    from liftedilc.robust_members import _weight_values
    from liftedilc.uncertainty import MultiplicativeWeight

    spec = sc.uncertainty["box"]
    label = _label(spec)
    family = RationalFamily(lambda th: coefficients(sc.plant, spec, th),
                            tuple(n for n, _, _ in spec.params))
    edges = spec.edges()
    if not any(coefficients(sc.plant, spec, v)[1][-1]
               for v in itertools.product(*((e[0], e[-1]) for e in edges))):
        # D(0) = 0 at every vertex, so everywhere (multilinear): every member integrates.
        # Say so once, not per cell.
        from liftedilc.errors import ParameterError

        raise ParameterError(
            f"{spec.describe()}: every plant of the box has a pole at s = 0 (the "
            "denominator's constant coefficient is 0): the box cover bounds the plant's "
            "absolute variation, which is unbounded at DC for an integrating plant; not "
            "supported (sampled [uncertainty] members are not a proof between them)")
    cells = [tuple(zip(*((e[i], e[i + 1]) for e, i in zip(edges, idx, strict=True)),
                       strict=True))
             for idx in itertools.product(*(range(c) for c in spec.cells))]
    members, refused = vertex_cover(family, cells, _loop_at(sc, spec, label, controller),
                                    dt=sc.dt,
                                    M=BOX_GRID, label=lambda th: label(th)[4:])
    if refused:
        raise UnstableLoopError(f"{spec.describe()}: {refused[0]}"
                                + (f" (and {len(refused) - 1} more cell(s))"
                                   if len(refused) > 1 else "")
                                + ": nothing is certified on a loop not proven stable")
    radii = [m[3] for m in members]
    if weight is not None:
        om = radii[0].weight[0]
        w = _weight_values(weight, om, 2 * (om.size - 1))
        radii = [MultiplicativeWeight((om, r.weight[1] * (1.0 + w)), name=r.name)
                 for r in radii]
    return BoxMembers(tuple(m[2] for m in members), labels=tuple("box " + m[0]
                                                                 for m in members),
                      radii=tuple(radii), name=box_name(spec),
                      box={"parameters": {n: [lo, hi] for n, lo, hi in spec.params},
                           "cells": dict(zip((n for n, _, _ in spec.params), spec.cells,
                                             strict=True))})


def box_name(spec: BoxSpec) -> str:
    """The uncertainty model's name: what the box is and that it is proven as a whole.

    Parameters
    ----------
    spec : BoxSpec
        The box.

    Returns
    -------
    str
        ``parameter box <spec.describe()>: proven over the box (...)``.

    Examples
    --------
    >>> from liftedilc.scenario.parambox import BoxSpec, box_name
    >>> box_name(BoxSpec((("gain", 0.9, 1.1),), (2,)))[:42]
    'parameter box gain in [0.9, 1.1] (2 cells)'
    """
    return (f"parameter box {spec.describe()}: proven over the box (every vertex exact, "
            "every cell by its interpolation disk)")


def box_summary(sc, check) -> dict | None:
    """The box's part of a robust claim (``None`` without a box): what is proven, where.

    Parameters
    ----------
    sc : GenericScenario
        The scenario.
    check : RobustCheck
        Its robust check over the box members.

    Returns
    -------
    dict or None
        ``parameters`` (name: [low, high]), ``cells``, ``vertices``, ``claim`` (in words),
        ``limiting_member`` and its ``omega_peak`` [rad/sample].

    Examples
    --------
    The check is a stand-in here carrying the fields read (``holds``, ``upper``,
    ``worst.label``, ``worst.omega_peak``); a 2 x 2 cell box has 9 vertices.

    >>> from types import SimpleNamespace
    >>> from liftedilc.scenario.schema import parse_generic
    >>> from liftedilc.scenario.parambox import box_summary
    >>> sc = parse_generic({"plant": {"num": [1.0], "den": [0.01, 1.0]},
    ...                     "uncertainty": {"box": {"den[0]": [0.008, 0.012],
    ...                                             "gain": [0.9, 1.1]}, "box_cells": 2},
    ...                     "law": {"type": "p", "kp": 0.5}, "trial": {"N": 50, "dt": 0.001}})
    >>> check = SimpleNamespace(holds=True, upper=0.5, worst=SimpleNamespace(
    ...     label="box den[0] = 0.012, gain = 1.1", omega_peak=0.3))
    >>> d = box_summary(sc, check)
    >>> d["vertices"], d["cells"], d["limiting_member"]
    (9, {'den[0]': 2, 'gain': 2}, 'box den[0] = 0.012, gain = 1.1')
    """
    spec = sc.uncertainty.get("box")
    if spec is None:
        return None
    verts = math.prod(c + 1 for c in spec.cells)
    w = check.worst
    word = "holds" if check.holds else "FAILS"
    return {"parameters": {n: [lo, hi] for n, lo, hi in spec.params},
            "cells": dict(zip((n for n, _, _ in spec.params), spec.cells, strict=True)),
            "vertices": verts,
            "claim": (f"proven over the box {spec.describe()}: sup_w |Q|(|1 - g L| + ...) <= "
                      f"{check.upper:.6g} ({word}) for every plant of the box, by {verts} "
                      "exactly checked vertices with interpolation disks "
                      "(docs/theory/parameter-boxes.md)"),
            "limiting_member": w.label, "omega_peak": w.omega_peak}


__all__ = ["BOX_CELLS", "BoxSpec", "box_spec", "coefficients", "BoxMembers", "box_uncertainty",
           "box_name", "box_summary"]

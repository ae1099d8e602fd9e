"""The top-level namespace: what a python-control user reads at a glance.

About 60-80 names, in the order the data walks (operators -> lifting -> laws ->
uncertainty -> loops/observers -> trial maps/simulation -> certification -> robust ->
synthesis -> reporting, then the base errors), each with a docstring; everything else is
imported from its module. The reference for "where a name lives" is the object's own
``__module__``, not the export table.
"""

from __future__ import annotations

import importlib
import inspect
import re

import pytest

import liftedilc

#: The data walk: the module prefixes of each stage, in order.
STAGES = (
    ("liftedilc.operators",),
    ("liftedilc.lifting",),
    ("liftedilc.laws",),
    ("liftedilc.uncertainty",),
    ("liftedilc.loops", "liftedilc.observers"),
    ("liftedilc.trialmap", "liftedilc.simulate", "liftedilc.noise", "liftedilc.noreset",
     "liftedilc.periodic", "liftedilc.repetitive"),
    ("liftedilc.certification",),
    ("liftedilc.robust",),
    ("liftedilc.synthesis",),
    ("liftedilc.reporting",),
    ("liftedilc.errors",),
)

#: Names that left the top level in 0.3 (CHANGELOG.md) and the module that still has them.
MOVED = {
    "norm_dense": "liftedilc.certification", "spectral_radius": "liftedilc.certification",
    "Witness": "liftedilc.certification", "d_type": "liftedilc.laws",
    "riccati_sweep": "liftedilc.laws", "realization": "liftedilc.operators",
    "to_dense": "liftedilc.operators", "aslinearoperator": "liftedilc.operators",
    "discretize": "liftedilc.lifting", "sampled_markov_parameters": "liftedilc.lifting",
    "lift_siso": "liftedilc.lifting", "augmented_plant": "liftedilc.observers",
    "compensation_gain": "liftedilc.trialmap", "converged_error": "liftedilc.periodic",
    "repetitive_model": "liftedilc.repetitive", "compute_margins": "liftedilc.robust",
    "certify_design": "liftedilc.synthesis", "plot_bode": "liftedilc.reporting",
    "NotSISOError": "liftedilc.errors", "PaperDisturbance": "liftedilc.apps.amb",
}

#: Aliases removed outright (pre-1.0: no deprecation period).
REMOVED = ("learning_update", "markov", "NormOptimalILC")


def _stage(name: str) -> int:
    module = getattr(getattr(liftedilc, name), "__module__", None)
    for i, prefixes in enumerate(STAGES):
        if any(module == p or str(module).startswith(p + ".") for p in prefixes):
            return i
    raise AssertionError(f"{name}: module {module!r} is in no stage of the data walk")


def test_the_top_level_has_60_to_80_distinct_names():
    names = liftedilc.__all__
    assert 60 <= len(names) <= 80, len(names)
    assert len(set(names)) == len(names), [n for n in names if names.count(n) > 1]


def test_every_top_level_name_resolves_and_has_a_docstring():
    # Resolving every name imports cvxpy and matplotlib (a few seconds alone, nothing in a
    # session that has already imported them).
    for name in liftedilc.__all__:
        obj = getattr(liftedilc, name)
        doc = inspect.getdoc(obj)
        assert doc and doc.strip(), name
        assert getattr(obj, "__module__", "").startswith("liftedilc."), name


def test_the_order_follows_the_data_walk():
    stages = [_stage(n) for n in liftedilc.__all__]
    names = liftedilc.__all__
    back = [(names[i - 1], names[i]) for i in range(1, len(names)) if stages[i] < stages[i - 1]]
    assert not back, f"names out of data-walk order (previous, next): {back}"
    assert set(stages) == set(range(len(STAGES))), "a stage of the data walk has no name"


def test_dir_is_the_public_names_and_nothing_else_resolves_lazily():
    public = {n for n in dir(liftedilc) if not n.startswith("_")}
    assert set(liftedilc.__all__) <= public
    for name in MOVED:
        with pytest.raises(AttributeError, match=name):
            getattr(liftedilc, name)


@pytest.mark.parametrize("name", sorted(MOVED))
def test_a_moved_name_is_importable_from_its_module(name):
    assert getattr(importlib.import_module(MOVED[name]), name) is not None


@pytest.mark.parametrize("name", REMOVED)
def test_removed_aliases_are_gone_everywhere(name):
    for module in ("liftedilc", "liftedilc.lifting", "liftedilc.laws", "liftedilc.synthesis"):
        assert not hasattr(importlib.import_module(module), name), (module, name)


def test_every_exported_law_class_is_named_law_and_updates_from_u_and_e():
    from liftedilc.laws import LearningLaw

    laws = [n for n in liftedilc.__all__ if _stage(n) == 2
            and inspect.isclass(getattr(liftedilc, n)) and getattr(liftedilc, n) is not LearningLaw
            and hasattr(getattr(liftedilc, n), "update")]
    assert {"ArimotoLaw", "FIRLaw", "QFilteredLaw", "NormOptimalLaw"} <= set(laws)
    for name in laws:
        assert name.endswith("Law"), name
        params = list(inspect.signature(getattr(liftedilc, name).update).parameters)
        assert params[:3] == ["self", "u", "e"], (name, params)


#: Public callables whose ``dt`` may stay positional (none: every one is keyword-only).
DT_POSITIONAL_PENDING: set = set()

#: First arguments spelled another way on purpose (none).
FIRST_ARGUMENT_PENDING: set = set()


def _public_modules():
    import pkgutil

    names = ["liftedilc"]
    for info in pkgutil.walk_packages(liftedilc.__path__, "liftedilc."):
        if not any(part.startswith("_") for part in info.name.split(".")[1:]):
            names.append(info.name)
    return [importlib.import_module(n) for n in names]


def _public_callables():
    """``(dotted name, callable)`` for every public function, class and public method."""
    seen = {}
    for module in _public_modules():
        names = getattr(module, "__all__", None) or [n for n in vars(module)
                                                     if not n.startswith("_")]
        for name in names:
            obj = getattr(module, name, None)
            if not getattr(obj, "__module__", "").startswith("liftedilc"):
                continue
            if not (inspect.isclass(obj) or inspect.isfunction(obj)):
                continue
            seen.setdefault(f"{obj.__module__}.{obj.__qualname__}", obj)
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if isinstance(member, (staticmethod, classmethod)):
                        member = member.__func__
                    if not attr.startswith("_") and inspect.isfunction(member):
                        seen.setdefault(f"{obj.__module__}.{member.__qualname__}", member)
    return sorted(seen.items())


def test_the_public_callables_are_found():
    names = {n for n, _ in _public_callables()}
    assert len(names) > 300, len(names)
    assert {"liftedilc.trialmap.ILCScheme", "liftedilc.loops.inner_loop",
            "liftedilc.periodic.PeriodicDisturbance.trial"} <= names


def test_dt_is_keyword_only_in_every_public_callable():
    positional = []
    for name, obj in _public_callables():
        try:
            params = inspect.signature(obj).parameters
        except (TypeError, ValueError):
            continue
        p = params.get("dt")
        if p is not None and p.kind is not p.KEYWORD_ONLY and name not in DT_POSITIONAL_PENDING:
            positional.append(name)
    assert not positional, f"dt is positional in: {positional}"


def test_a_positional_dt_is_refused():
    import control as ct

    from liftedilc.loops import inner_loop

    with pytest.raises(TypeError):
        inner_loop(ct.tf([1.0], [1.0, 1.0]), None, 1e-3)


#: Other spellings of the first-argument kinds (docs/architecture.md, "Argument names"):
#: ``plant`` (a python-control system under control), ``system`` (any python-control system
#: being transformed), ``G`` (a lifted plant), ``T`` (an operator being analysed).
FIRST_ARGUMENT_SYNONYMS = {"sys": "system", "sysdata": "system", "op": "T", "operator": "T",
                           "lifted": "G", "Gl": "G", "lifted_plant": "G"}
_SYSTEM_TYPE = r"statespace|transferfunction|python-control|\blti\b|control\.|\bsystem"
_OPERATOR_TYPE = r"operator|toeplitz|lifted|ndarray|array"


def _first_parameter(obj):
    try:
        params = list(inspect.signature(obj).parameters.values())
    except (TypeError, ValueError):
        return None
    if params and params[0].name in ("self", "cls"):
        params = params[1:]
    if not params or params[0].kind not in (params[0].POSITIONAL_ONLY,
                                            params[0].POSITIONAL_OR_KEYWORD):
        return None
    return params[0].name


def _documented_type(obj, parameter: str) -> str | None:
    """The numpydoc type of ``parameter`` in ``obj``'s Parameters section, lower case."""
    doc = inspect.getdoc(obj) or ""
    section = re.search(r"^Parameters\n-+\n(.*?)(?:\n\n[A-Z][a-z]+\n-+\n|\Z)", doc, re.S | re.M)
    if not section:
        return None
    for line in section.group(1).splitlines():
        entry = re.match(r"^([\w, *]+?)\s*:\s*(.*)$", line)
        if entry and parameter in [n.strip() for n in entry.group(1).split(",")]:
            return entry.group(2).lower()
    return None


def test_one_first_argument_name_per_kind():
    bad = []
    for name, obj in _public_callables():
        first = _first_parameter(obj)
        if first is None:
            continue
        if first in FIRST_ARGUMENT_SYNONYMS and name not in FIRST_ARGUMENT_PENDING:
            bad.append(f"{name}({first}): call it {FIRST_ARGUMENT_SYNONYMS[first]}")
            continue
        kind = _documented_type(obj, first)
        if kind is None:
            continue
        if first in ("plant", "plants") and not re.search(_SYSTEM_TYPE, kind):
            bad.append(f"{name}({first}: {kind}): a lifted plant is G")
        if first in ("G", "T") and not re.search(_OPERATOR_TYPE, kind):
            bad.append(f"{name}({first}: {kind}): a python-control system is plant or system")
    assert not bad, bad


def test_the_kind_check_sees_a_lifted_plant_called_plant():
    def law(plant, we=1.0):
        """A law.

        Parameters
        ----------
        plant : operator
            The lifted plant.
        we : float
            Weight.
        """
    assert _documented_type(law, "plant") == "operator"
    assert not re.search(_SYSTEM_TYPE, "operator or none")


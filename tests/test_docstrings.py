"""Public functions and classes carry numpydoc Parameters / Returns / Examples sections.

The check reads each docstring the way numpydoc does: a section starts at a line holding
only its title, followed by a line of dashes. The examples themselves are run by
``pytest --doctest-modules``; this test only makes sure they exist.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import re
import textwrap

import pytest

#: Modules whose public names are fully documented. The list grows as modules are covered;
#: a module is added here once every public function and class in it passes.
COVERED_MODULES = [
    "liftedilc.jsonio",
    "liftedilc.loops",
    "liftedilc.observers",
    "liftedilc.trialmap",
    "liftedilc.simulate",
    "liftedilc.noise",
    "liftedilc.noreset",
    "liftedilc.periodic",
    "liftedilc.repetitive",
    "liftedilc.laws.base",
    "liftedilc.laws.filters",
    "liftedilc.laws.arimoto",
    "liftedilc.laws.current_iteration",
    "liftedilc.laws.norm_optimal",
    "liftedilc.laws.fir",
    "liftedilc.laws.q_filtered",
    "liftedilc.laws.constrained",
    "liftedilc.laws.constrained_norm_optimal",
    "liftedilc.certification.radius",
    "liftedilc.certification.norms",
    "liftedilc.certification.witness",
    "liftedilc.certification.ultimate",
    "liftedilc.certification.verdict",
    "liftedilc.certification.certificate",
    "liftedilc.certification.verify",
    "liftedilc.certification.conditioning",
    "liftedilc.scenario.schema",
    "liftedilc.scenario.build",
    "liftedilc.scenario.data",
    "liftedilc.scenario.jobs",
    "liftedilc.scenario.synthesize",
    "liftedilc.scenario.claims", "liftedilc.scenario.claimfile",
    "liftedilc.scenario.trials",
    "liftedilc.scenario.designrun",
    "liftedilc.scenario.runcheck",
    "liftedilc.scenario.status",
    "liftedilc.scenario.export",
    "liftedilc.scenario.tables",
    "liftedilc.scenario.mimo",
    "liftedilc.scenario.noreset",
    "liftedilc.scenario.noreset_keys",
    "liftedilc.reporting.html",
    "liftedilc.reporting.jobs",
    "liftedilc.outputs",
    "liftedilc.lifting",
    "liftedilc.errors",
    "liftedilc.operators.block",
    "liftedilc.operators.base",
    "liftedilc.operators.convolution",
    "liftedilc.operators.frequency",
    "liftedilc.operators.statespace",
    "liftedilc.operators.toeplitz",
    "liftedilc.certification.bounds",
    "liftedilc.certification.blocks",
    "liftedilc.certification.symbol",
    "liftedilc.certification.noreset",
    "liftedilc.reporting.plots",
    "liftedilc.cli",
    "liftedilc.apps.rotor.model",
    "liftedilc.apps.rotor.design",
    "liftedilc.apps.rotor.analysis",
    "liftedilc.synthesis.causal",
    "liftedilc.synthesis.fir",
    "liftedilc.synthesis.compensation",
    "liftedilc.synthesis.mimo",
    "liftedilc.apps.amb.model",
    "liftedilc.apps.amb.box",
    "liftedilc.apps.amb.mode_box",
    "liftedilc.apps.amb.limits",
    "liftedilc.synthesis.robust_design",
    "liftedilc.synthesis.results",
    "liftedilc.certification.sections",
    "liftedilc.flexible_mode",
    "liftedilc.mode_regions",
    "liftedilc.parameter_box",
    "liftedilc.robust_factors",
    "liftedilc.robust_members",
    "liftedilc.robust",
    "liftedilc.uncertainty",
    "liftedilc.operators.sections",
    "liftedilc.synthesis.robust_socp",
    "liftedilc.synthesis.notches",
    "liftedilc.scenario.parambox",
    "liftedilc.apps.amb.signals",
    "liftedilc.apps.amb.workflows",
    "liftedilc.apps.amb.trials",
    "liftedilc.apps.amb.scenariofile",
    "liftedilc.apps.amb.design",
    "liftedilc.apps.amb.presets",
    "liftedilc.apps.amb.unbalance",
    "liftedilc.apps.amb.analysis",
    "liftedilc.scenario.modeproof",
    "liftedilc.scenario.modespec",
    "liftedilc.synthesis.design_certificate",
    "liftedilc.apps.amb.claims",
    "liftedilc.apps.amb.robust",
    "liftedilc.apps.amb.synthesize",
]

_SECTION = re.compile(r"^[ \t]*([A-Z][A-Za-z ]*?)[ \t]*\n[ \t]*-{3,}[ \t]*$", re.M)


def sections(doc: str | None) -> set[str]:
    """Titles of the numpydoc sections in ``doc`` (a title line over a line of dashes)."""
    if not doc:
        return set()
    return {m.group(1) for m in _SECTION.finditer(textwrap.dedent(doc))}


def public_names(module) -> list[str]:
    """Functions and classes defined in ``module`` that a user is meant to call."""
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n in vars(module) if not n.startswith("_")]
    out = []
    for name in names:
        obj = getattr(module, name)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) \
                and getattr(obj, "__module__", None) == module.__name__:
            out.append(name)
    return sorted(out)


def _takes_arguments(obj) -> bool:
    if inspect.isclass(obj) and getattr(obj, "_is_protocol", False):
        return False  # a typing.Protocol describes members; it is never constructed
    if inspect.isclass(obj) and issubclass(obj, BaseException) and not any(
            "__init__" in vars(c) for c in obj.__mro__ if c.__module__ != "builtins"):
        return False  # raised with its message (the builtin exception's own *args)
    target = obj.__init__ if inspect.isclass(obj) else obj
    if inspect.isclass(obj) and target is object.__init__:
        return False
    try:
        params = list(inspect.signature(target).parameters.values())
    except (TypeError, ValueError):  # builtin __init__ without a signature
        return False
    return any(p.name not in ("self", "cls") for p in params)


def _returns_value(fn) -> bool:
    """Whether ``fn`` returns (or yields) a value: a non-None ``return`` in its own body."""
    try:
        source = textwrap.dedent(inspect.getsource(fn))
    except (OSError, TypeError):
        return True
    node = ast.parse(source).body[0]
    stack = list(node.body)
    while stack:
        child = stack.pop()
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)):
            continue  # a nested definition's return is not ours
        if isinstance(child, (ast.Yield, ast.YieldFrom)):
            return True
        if isinstance(child, ast.Return) and child.value is not None and not (
                isinstance(child.value, ast.Constant) and child.value.value is None):
            return True
        stack.extend(ast.iter_child_nodes(child))
    return False


def missing_sections(obj) -> list[str]:
    """Sections ``obj``'s docstring lacks: Parameters, Returns, Examples, as they apply."""
    found = sections(inspect.getdoc(obj))
    needed = ["Examples"]
    if _takes_arguments(obj):
        needed.append("Parameters")
    if not inspect.isclass(obj) and _returns_value(obj):
        needed.append("Returns")
    return [s for s in needed if s not in found]


# -- the checker can fail -------------------------------------------------------------------

def _documented(x: float) -> float:
    """Double a number.

    Parameters
    ----------
    x : float
        The number.

    Returns
    -------
    float
        ``2 x``.

    Examples
    --------
    >>> _documented(2.0)
    4.0
    """
    return 2 * x


def _undocumented(x: float) -> float:
    """Double a number (the sections are named in prose, never as numpydoc sections).

    Parameters: x. Returns 2 x. Examples: none.
    """
    return 2 * x


def _no_return(x: float) -> None:
    """Print a number.

    Parameters
    ----------
    x : float
        The number.

    Examples
    --------
    >>> _no_return(1.0)
    1.0
    """
    print(x)


class _Bare:
    """A class whose constructor takes an argument it never documents."""

    def __init__(self, gain: float) -> None:
        self.gain = gain


def test_checker_accepts_a_documented_function_and_rejects_others():
    assert missing_sections(_documented) == []
    assert missing_sections(_undocumented) == ["Examples", "Parameters", "Returns"]
    assert missing_sections(_no_return) == []  # nothing returned: no Returns section needed
    assert missing_sections(_Bare) == ["Examples", "Parameters"]  # classes: no Returns
    assert sections("Summary.\n\n    Raises\n    ------\n    ValueError\n") == {"Raises"}
    assert sections("Summary.\n\nParameters are described elsewhere.\n") == set()


# -- the covered modules ----------------------------------------------------------------------

@pytest.mark.parametrize("module_name", COVERED_MODULES)
def test_public_names_have_numpydoc_sections(module_name):
    module = importlib.import_module(module_name)
    names = public_names(module)
    assert names, f"{module_name} has no public functions or classes to check"
    gaps = {name: missing for name in names
            if (missing := missing_sections(getattr(module, name)))}
    assert not gaps, f"{module_name}: docstring sections missing: {gaps}"

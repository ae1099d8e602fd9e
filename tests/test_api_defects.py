"""Small API defects, each pinned by a test that failed before its fix."""

from __future__ import annotations

import ast
import typing
from pathlib import Path

import control as ct
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent / "liftedilc"


def test_closed_loop_maps_annotations_name_what_the_fields_hold():
    from liftedilc.lifting import LiftedSystem
    from liftedilc.loops import ClosedLoopMaps, inner_loop
    from liftedilc.operators.toeplitz import CausalToeplitz

    hints = typing.get_type_hints(ClosedLoopMaps)
    plant = ct.ss([[0.0, 1.0], [-1.0, -0.5]], [[0.0, 0.0], [1.0, 1.0]], [[1.0, 0.0]], 0)
    maps = inner_loop(ct.c2d(plant, 0.05), ct.ss([], [], [], [[2.0]], 0.05),
                      dt=0.05).maps(10)
    for name, hint in hints.items():
        kinds = typing.get_args(hint) or (hint,)
        assert LiftedSystem in kinds and CausalToeplitz in kinds, (name, hint)
        assert isinstance(getattr(maps, name), kinds), name
    assert type(maps.y_input) is LiftedSystem            # what the old annotation hid


def test_certification_checks_use_the_one_validator():
    import liftedilc.certification._operator as ops
    from liftedilc.certification.norms import norm_lanczos
    from liftedilc.errors import ParameterError, SystemTypeError

    # The wrappers caught a DimensionError that as_int / as_positive never raise.
    assert not hasattr(ops, "positive") and not hasattr(ops, "integer")
    with pytest.raises(ParameterError, match="maxiter must be >= 1"):
        norm_lanczos(np.eye(3), maxiter=0)
    with pytest.raises(SystemTypeError, match="maxiter must be an integer"):
        norm_lanczos(np.eye(3), maxiter="many")


def test_constrained_norm_optimal_refuses_a_matrix_weight_by_name():
    from liftedilc.errors import ParameterError
    from liftedilc.laws import ConstrainedNormOptimalLaw
    from liftedilc.lifting import lift

    P = ct.ss([[0.5, 0.1], [0.0, 0.7]], np.eye(2), np.eye(2), np.zeros((2, 2)), 0.1)
    G = lift(P, 5)
    with pytest.raises(ParameterError, match=r"scalar weights, got we = \[\[1.0, 0.0\]"):
        ConstrainedNormOptimalLaw(G, we=np.eye(2), wdu=1e-2, upper=1.0)
    law = ConstrainedNormOptimalLaw(lift(ct.tf([1], [1, 1]), 5, dt=0.1), we=2.0, wdu=1e-2)
    assert law.we == 2.0


def test_certificate_equality_is_content_equality():
    from liftedilc.certification import certify
    from liftedilc.certification.certificate import Certificate

    # A diagonal map's certificate holds arrays (witness vectors) in its sections.
    cert = certify(np.diag([0.5, 0.25]))
    back = Certificate.from_json(cert.to_json())
    assert cert == back and len({cert, back}) == 1
    assert cert != cert.with_notes("checked")
    assert cert != "a certificate"


def test_no_former_name_aliases():
    aliases = []
    for path in ROOT.rglob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                doc = ast.get_docstring(node) or ""
                if doc.lower().startswith(("former name", "deprecated alias", "alias of")):
                    aliases.append(f"{path.relative_to(ROOT)}:{node.name}")
    assert not aliases, aliases


def test_a_data_file_is_prefixed_once_when_a_scenario_is_embedded_again(tmp_path):
    from liftedilc.scenario.claimfile import portable_scenario
    from liftedilc.scenario.schema import parse_generic

    h = 0.3 * 0.8 ** np.arange(40)
    h[0] = 0.0
    text = "time [s], h [m/N]\n" + "\n".join(f"{0.01 * k!r}, {float(v)!r}"
                                             for k, v in enumerate(h))
    (tmp_path / "nominal-loop.csv").write_text(text)

    def scenario(impulse, base):
        return parse_generic({"plant": {"impulse": impulse, "input_unit": "N",
                                        "output_unit": "m"},
                              "law": {"type": "p", "kp": 1.0}, "trial": {"N": 20, "dt": 0.01}},
                             source=str(base / "s.toml"), base=base)

    tables, files = portable_scenario(scenario("nominal-loop.csv", tmp_path))
    name = tables["plant"]["impulse"]
    assert name == "plant-impulse-nominal-loop.csv" and list(files) == [name]
    # The run folder's copy, embedded again (init --design from a claim): same name.
    run = tmp_path / "run"
    run.mkdir()
    (run / name).write_text(text)
    again, files = portable_scenario(scenario(name, run))
    assert again["plant"]["impulse"] == name and list(files) == [name]


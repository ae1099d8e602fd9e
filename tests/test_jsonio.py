"""One JSON writer, one non-finite policy (liftedilc/jsonio.py).

References: the standard library's ``json`` module (canonical bytes of finite data, which
every stored seal was taken of) and a strict RFC 8259 reading (no NaN/Infinity literals).
"""

from __future__ import annotations

import json
import math
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from liftedilc.jsonio import decode_floats, dumps, jsonable, loads, roundtrip

ROOT = Path(__file__).resolve().parent.parent / "liftedilc"

#: JSON still written outside jsonio, with the reason (a module edited in parallel).
WRITERS_PENDING: set = set()


def _rfc8259(text: str):
    """A reader that refuses what RFC 8259 does not allow (Python's NaN/Infinity)."""
    def refuse(name):
        raise ValueError(f"non-standard literal {name}")
    return json.loads(text, parse_constant=refuse)


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
values = st.recursive(
    st.none() | st.booleans() | st.integers(-2**60, 2**60) | floats | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4)
    | st.dictionaries(st.text(max_size=4), inner, max_size=4), max_leaves=20)


def _same(a, b) -> bool:
    """Equal, with NaN equal to NaN and floats compared bit for bit."""
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack("<d", a) == struct.pack("<d", b) or (math.isnan(a) and math.isnan(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


@settings(max_examples=200, deadline=None)
@given(values)
def test_every_value_round_trips_exactly_through_standard_json(value):
    text = dumps(value)
    _rfc8259(text)                      # standard JSON: no NaN/Infinity literal
    assert _same(loads(text), value)
    assert _same(loads(dumps(value, canonical=True)), value)


@settings(max_examples=200, deadline=None)
@given(values)
def test_finite_data_is_written_byte_for_byte_as_the_json_module_does(value):
    text = json.dumps(value, sort_keys=True, separators=(",", ":"))
    assume(not re.search(r"\bNaN\b|\bInfinity\b", text))
    # The seal of every stored claim and certificate was taken of these bytes.
    assert dumps(value, canonical=True) == text
    assert dumps(value, indent=1) == json.dumps(value, sort_keys=True, indent=1)


def _reference(obj):
    """The policy element by element, independently of jsonio's fast paths."""
    if isinstance(obj, np.ndarray):
        return _reference(obj.tolist())
    if isinstance(obj, (list, tuple)):
        return [_reference(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): _reference(v) for k, v in obj.items()}
    if isinstance(obj, float) and not math.isfinite(obj):
        return {"__float__": "nan" if math.isnan(obj) else ("inf" if obj > 0 else "-inf")}
    if isinstance(obj, complex):
        return [_reference(obj.real), _reference(obj.imag)]
    return obj


@settings(max_examples=200, deadline=None)
@given(st.lists(floats, max_size=6), st.integers(1, 3),
       st.sampled_from(["f8", "f4", "i8", "u1", "?", "c16"]), st.booleans())
def test_arrays_and_flat_lists_follow_the_policy_element_by_element(xs, rows, dtype, as_list):
    # The fast paths (a finite float array's tolist, a flat list of finite numbers passed
    # through) must give what converting every element gives.
    a = np.array(xs * rows, dtype=float)
    if dtype in ("i8", "u1", "?"):
        a = np.nan_to_num(a, nan=0.0, posinf=1.0, neginf=-1.0) % 200
    with np.errstate(over="ignore"):  # float32 of a large float is inf: a case wanted
        a = a.astype(dtype).reshape(rows, -1) if a.size else a.astype(dtype)
    obj = a.tolist() if as_list else a
    got = jsonable({"a": obj})
    assert _same(got, {"a": _reference(obj)})
    assert all(type(v) in (float, int, bool, list, dict)
               for v in np.ravel(np.array(got["a"], dtype=object)))


def test_what_the_fast_paths_must_leave_to_the_element_by_element_path():
    # Found by a review: long-double arrays (tolist keeps numpy scalars) and ints beyond a
    # float's range (math.isfinite overflows) were written before the fast paths.
    assert dumps({"a": np.array([0.1, 1.0], np.longdouble)}, canonical=True) == \
        '{"a":[0.1,1.0]}'
    assert dumps([10**400, 1.5], canonical=True) == "[" + str(10**400) + ",1.5]"


def test_the_non_finite_policy():
    text = dumps({"upper": float("inf"), "rho": float("nan"), "low": -math.inf})
    assert "Infinity" not in text and "NaN" not in text
    assert _rfc8259(text) == {"upper": {"__float__": "inf"}, "rho": {"__float__": "nan"},
                              "low": {"__float__": "-inf"}}
    back = loads(text)
    assert back["upper"] == math.inf and back["low"] == -math.inf and math.isnan(back["rho"])


def test_numpy_values_become_json_types():
    got = jsonable({"a": np.array([[1.0, np.nan]]), "n": np.int64(3), "b": np.bool_(True),
                    "z": np.complex128(1 - 2j), "t": (np.float32(0.5),)})
    assert got == {"a": [[1.0, {"__float__": "nan"}]], "n": 3, "b": True, "z": [1.0, -2.0],
                   "t": [0.5]}
    assert type(got["n"]) is int and type(got["b"]) is bool
    r = roundtrip({"x": np.float64(np.inf)})
    assert r == {"x": math.inf} and type(r["x"]) is float


def test_the_reader_refuses_literals_duplicates_and_bad_tags():
    with pytest.raises(ValueError, match="NaN"):
        loads('{"a": NaN}')
    with pytest.raises(ValueError, match="Infinity"):
        loads("[Infinity]")
    with pytest.raises(ValueError, match="twice"):
        loads('{"a": 1, "a": 2}')
    with pytest.raises(ValueError, match="corrupted"):
        decode_floats({"__float__": "big"})
    with pytest.raises(ValueError, match="corrupted"):
        decode_floats({"__float__": "inf", "other": 1})
    with pytest.raises(TypeError, match="object"):
        dumps({"a": object()})
    assert dumps({"a": object()}, default=lambda o: "obj") == '{\n "a": "obj"\n}'


def test_a_claim_with_a_non_finite_number_seals_reads_back_and_detects_an_edit():
    from liftedilc.errors import CertificateError
    from liftedilc.scenario.claimfile import read_claim_text, seal

    text = seal("liftedilc.claims.filter/1", {"bound": float("inf"), "taps": [0.5, np.nan]})
    _rfc8259(text)
    doc = read_claim_text(text, "filter.json")
    assert doc["bound"] == math.inf and math.isnan(doc["taps"][1])
    with pytest.raises(CertificateError, match="does not match"):
        read_claim_text(text.replace('"inf"', '"-inf"'), "filter.json")


def test_a_certificate_stores_non_finite_numbers_the_same_way():
    from liftedilc.certification import certify
    from liftedilc.certification.certificate import Certificate

    # A diagonal map's certificate leaves the spectral radius uncomputed: NaN.
    cert = certify(np.diag([0.5, 0.25]))
    text = cert.to_json()
    assert _rfc8259(text)["spectral_radius"]["value"] == {"__float__": "nan"}
    assert math.isnan(Certificate.from_json(text).spectral_radius["value"])


def test_json_is_written_by_jsonio_only():
    writers = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*.py")
               if p.name != "jsonio.py" and "json.dump" in p.read_text(encoding="utf-8")]
    assert set(writers) <= WRITERS_PENDING, writers

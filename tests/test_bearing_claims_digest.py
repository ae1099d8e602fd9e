"""The digest of oversized uncertainty fields in the bearing's robust.json."""

from __future__ import annotations

import hashlib
import json

import numpy as np

from liftedilc.apps.amb.claims import RECORD_LIMIT, _compact


def test_small_fields_verbatim_large_numeric_fields_digested():
    rng = np.random.default_rng(0)
    n = RECORD_LIMIT // 2 + 10                              # > RECORD_LIMIT / 2 numbers
    radii = [None, {"omega": rng.random(n // 2).tolist(), "magnitude": rng.random(n // 2)
                    .tolist()}, {"omega": [0.0, 1.0], "magnitude": [2.0, 3]}]
    small = {"A": [[0.5, 1.0]], "dt": 1e-5}
    check = {"upper": 0.9, "uncertainty": [{"kind": "parametric", "labels": ["a", "b"],
                                            "plants": [small], "radii": radii}]}
    out = _compact(check)
    rec = out["uncertainty"][0]
    assert rec["labels"] == ["a", "b"] and rec["plants"] == [small] and out["upper"] == 0.9
    # independent reference: the numbers in JSON order, None as NaN, little-endian float64
    flat = [np.nan] + radii[1]["omega"] + radii[1]["magnitude"] + [0.0, 1.0, 2.0, 3.0]
    ref = hashlib.sha256(np.array(flat, dtype="<f8").tobytes()).hexdigest()
    assert rec["radii"]["numbers"] == len(flat)
    assert rec["radii"]["float64_sha256"] == ref
    assert check["uncertainty"][0]["radii"] is radii        # the input is not modified


def test_large_non_numeric_field_digested_as_json():
    words = ["x" * 50] * (RECORD_LIMIT // 40)
    out = _compact({"uncertainty": [{"labels": words}]})
    blob = json.dumps(words).encode()
    assert out["uncertainty"][0]["labels"] == {
        "omitted": "rebuilt from the scenario by verify", "bytes": len(blob),
        "sha256": hashlib.sha256(blob).hexdigest()}

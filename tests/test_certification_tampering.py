"""verify_certificate recomputes or rejects every field that carries meaning (issue 10).

Each tampering recomputes the content hash, as a forger would: the hash proves integrity
against accidents, not authorship, so verification must rest on recomputation.
"""

import copy

import control as ct
import numpy as np
import pytest

from liftedilc import CausalToeplitz, lift
from liftedilc.certification import certify, content_hash, verify_certificate
from liftedilc.operators import CausalBlockToeplitz


def _causal_map(N=120):
    G = lift(ct.tf([1.0], [0.02, 1.0]), N, dt=1e-3)
    return CausalToeplitz.identity(N) - G.as_causal() * (0.5 / float(np.sum(np.abs(G.column))))


def _block_map(N):
    """``I - G L`` of a coupled 2 x 2 plant (two lags mixed by ``[[1, 0.7], [0.7, 1]]``)."""
    G = lift(ct.ss(np.diag([-100.0, -50.0]), np.diag([100.0, 50.0]),
                   np.array([[1.0, 0.7], [0.7, 1.0]]), np.zeros((2, 2))), N, dt=1e-3)
    L0 = 0.5 * np.linalg.inv(G.markov[0])
    L = CausalBlockToeplitz(np.concatenate([L0[None], np.zeros((N - 1, 2, 2))]))
    return CausalBlockToeplitz.identity(N, 2) - G @ L


@pytest.fixture(scope="module")
def honest():
    # "causal": every bound (evidence="all"), so that its frequency and N-independent
    # sections are there to tamper with; "dense": the default (the dense bound decides).
    return {"causal": certify(_causal_map(), evidence="all").to_dict(),
            "dense": certify(np.array([[0.5, 0.0], [3.0, 0.4]])).to_dict(),
            "long": certify(CausalToeplitz(np.r_[0.5, 10.0, np.zeros(3000)])).to_dict(),
            "block": certify(_block_map(100)).to_dict(),
            "block_long": certify(_block_map(3000), lanczos=False).to_dict()}


def _set(path):
    def edit(d):
        *head, last = path
        for k in head:
            d = d[k]
        d[last] = edit.value(d[last])
    return edit


def _tamper(which, path, value):
    edit = _set(path)
    edit.value = value
    return which, edit


def _delete(which, path):
    def edit(d):
        *head, last = path
        for k in head:
            d = d[k]
        del d[last]
    return which, edit


def _add(which, path, key, value):
    def edit(d):
        for k in path:
            d = d[k]
        d[key] = value
    return which, edit


TAMPERINGS = {
    "top-level N": _tamper("causal", ["N"], lambda v: v + 1),
    "top-level kind": _tamper("causal", ["kind"], lambda v: "toeplitz"),
    "operator.N": _tamper("causal", ["operator", "N"], lambda v: v - 1),
    "frequency_bound.grid_size": _tamper("causal", ["frequency_bound", "grid_size"],
                                         lambda v: v * 2),
    "frequency_bound.tail": _tamper("causal", ["frequency_bound", "tail"], lambda v: v + 1e-3),
    "frequency_bound.n_taps": _tamper("causal", ["frequency_bound", "n_taps"], lambda v: v - 1),
    "frequency_bound.omega_peak": _tamper("causal", ["frequency_bound", "omega_peak"],
                                          lambda v: v + 0.1),
    "sup_bound.all_N": _tamper("causal", ["sup_bound", "all_N"], lambda v: not v),
    "sup_bound.tail": _tamper("causal", ["sup_bound", "tail"], lambda v: v * 10 + 1e-6),
    "sup_bound.upper lowered": _tamper("causal", ["sup_bound", "upper"],
                                       lambda v: v * (1 - 1e-12)),
    "norm.upper lowered within rtol": _tamper("causal", ["norm", "upper"],
                                              lambda v: v * (1 - 1e-11)),
    "dense singular values": _tamper("dense", ["norm", "dense", "singular_values"],
                                     lambda v: {**v, "data": v["data"][::-1]}),
    "dense engine": _tamper("dense", ["norm", "dense", "engine"], lambda v: "svd"),
    "options.evidence": _tamper("dense", ["options", "evidence"], lambda v: "all"),
    "deleted witness": _tamper("long", ["witness"], lambda v: None),
    "deleted witness list entry": _tamper("long", ["witnesses"], lambda v: v[:-1]),
    "unknown top-level field": _add("causal", [], "approved_by", "the lab"),
    "unknown nested field": _add("causal", ["norm"], "extra_margin", 0.5),
    "matvec_rtol": _tamper("causal", ["tolerances", "matvec_rtol"], lambda v: 1.0),
    "fft_rounding_factor": _tamper("causal", ["tolerances", "fft_rounding_factor"],
                                   lambda v: 1e6),
    "deleted tolerance": _delete("causal", ["tolerances", "tail_safety"]),
    "spectral_radius.method": _tamper("dense", ["spectral_radius", "method"],
                                      lambda v: "proven by inspection"),
    "norm.upper_method": _tamper("causal", ["norm", "upper_method"], lambda v: "trust me"),
    "options.witness": _tamper("long", ["options", "witness"], lambda v: False),
    "reason": _tamper("causal", ["reason"], lambda v: "because"),
    "certifier's own note dropped": _tamper("causal", ["notes"], lambda v: v[1:]),
    # block maps (schema 2)
    "block: forged verdict": _tamper("block_long", ["verdict"], lambda v: "monotonic"),
    "block: blocks": _tamper("block", ["blocks"], lambda v: [1, 1]),
    "block: operator blocks": _tamper("block", ["operator", "blocks"], lambda v: [1, 4]),
    "block: Markov parameters": _tamper("block", ["operator", "data", "markov"],
                                        lambda v: {**v, "data": v["data"][::-1]}),
    "block: frequency bound lowered": _tamper("block_long", ["frequency_bound", "upper"],
                                              lambda v: v * (1 - 1e-12)),
    "block: norm.upper lowered": _tamper("block_long", ["norm", "upper"],
                                         lambda v: v * 0.9),
    "block: witness lower raised": _tamper("block_long", ["witness", "lower"],
                                           lambda v: v * (1 + 1e-11)),
    "block: witness direction": _tamper("block_long", ["witness", "generator",
                                                       "direction_imag"],
                                        lambda v: [x + 0.1 for x in v]),
    "block: witness taps": _tamper("block_long", ["witness", "generator", "n_taps"],
                                   lambda v: v // 2),
    "block: rho lower raised": _tamper("block", ["spectral_radius", "lower"],
                                       lambda v: 1.0),
    "block: block_svd_factor weakened": _tamper("block", ["tolerances", "block_svd_factor"],
                                                lambda v: 1.0),
    "block: deleted block_svd_factor": _delete("block", ["tolerances", "block_svd_factor"]),
    "block: schema 1 claimed": _tamper("block", ["schema"],
                                       lambda v: "liftedilc.certification.certificate/1"),
}


@pytest.mark.parametrize("name", sorted(TAMPERINGS))
def test_tampering_with_the_hash_recomputed_is_rejected(honest, name):
    which, edit = TAMPERINGS[name]
    d = copy.deepcopy(honest[which])
    assert verify_certificate(d).ok
    edit(d)
    d["certificate_sha256"] = content_hash(d)
    try:
        res = verify_certificate(d)
    except Exception as exc:   # a corrupted field may also be refused outright
        from liftedilc.errors import CertificateError

        assert isinstance(exc, CertificateError), exc
        return
    assert not res.ok, name
    assert res.mismatches


def test_caller_notes_and_label_are_free_text(honest):
    d = copy.deepcopy(honest["causal"])
    d["notes"] = [*d["notes"], "checked by the report stage"]
    d["label"] = "another label"
    d["certificate_sha256"] = content_hash(d)
    # Free text carries no claim: appended notes verify, the label is recomputed as given.
    assert verify_certificate(d).ok


# -- forgeries the decoder and the work limits refuse (issue 21) -----------------------------
def _rehash(d):
    d["certificate_sha256"] = content_hash(d)
    return d


def test_complex_array_is_refused_not_cast():
    """A column stored as complex128 (real part = a contraction): refused, never cast.

    Cast to float the imaginary part vanishes, and the stored operator hash (taken of the
    float data) still matches: before issue 21 this forgery verified as "monotonic".
    """
    import base64

    from liftedilc.errors import CertificateError

    c = np.r_[0.5, 0.1 * 0.6 ** np.arange(40)]
    d = certify(CausalToeplitz(c)).to_dict()
    assert d["verdict"] == "monotonic"
    forged = c + 1j * np.r_[0.0, 3.0 * 0.9 ** np.arange(40)]
    # The map the file would hold: its norm is far above 1 (dense reference).
    from scipy.linalg import toeplitz
    assert np.linalg.norm(toeplitz(forged, np.zeros(41)), 2) > 5
    d["operator"]["data"]["column"] = {
        "__ndarray__": "base64", "dtype": "<c16", "shape": [41],
        "data": base64.b64encode(forged.astype("<c16").tobytes()).decode()}
    with pytest.raises(CertificateError, match="dtype '<c16' is not '<f8'"):
        verify_certificate(_rehash(d))
    # An integer or big-endian dtype, a shape that lies, a list in place of an array.
    for dtype, shape in (("<i8", [41]), (">f8", [41]), ("<f8", [40]), ("<f8", [-41])):
        e = certify(CausalToeplitz(c)).to_dict()
        e["operator"]["data"]["column"]["dtype"] = dtype
        e["operator"]["data"]["column"]["shape"] = shape
        with pytest.raises(CertificateError, match="corrupted array"):
            verify_certificate(_rehash(e))
    e = certify(CausalToeplitz(c)).to_dict()
    e["operator"]["data"]["column"] = c.tolist()
    with pytest.raises(CertificateError, match="must be a float64 array"):
        verify_certificate(_rehash(e))


def test_duplicate_keys_are_refused(tmp_path):
    """Two "verdict" keys: Python keeps the last, other parsers the first; refused."""
    from liftedilc.errors import CertificateError

    text = certify(np.diag([0.5, 0.2])).to_json()
    assert '"verdict": "monotonic"' in text
    forged = text.replace('"verdict": "monotonic"',
                          '"verdict": "not monotonic", "verdict": "monotonic"', 1)
    p = tmp_path / "dup.json"
    p.write_text(forged)
    with pytest.raises(CertificateError, match="'verdict' appears twice"):
        verify_certificate(p)
    nested = text.replace('"upper": ', '"upper": 0.1, "upper": ', 1)
    p.write_text(nested)
    with pytest.raises(CertificateError, match="'upper' appears twice"):
        verify_certificate(p)


@pytest.mark.parametrize("key, value", [("grid_rtol", 1e-300), ("max_grid", 2**26),
                                        ("tail_rtol", 0.0), ("lanczos_maxiter", 10**9),
                                        ("power_iterations", 10**6), ("grid_rtol", True)])
def test_stored_work_settings_are_bounded(key, value):
    """Tolerances that would make verify run without bound are refused before any work."""
    import time

    from liftedilc.errors import CertificateError

    d = certify(_causal_map()).to_dict()
    d["tolerances"][key] = value
    t = time.perf_counter()
    with pytest.raises(CertificateError, match=f"tolerances.{key}"):
        verify_certificate(_rehash(d))
    assert time.perf_counter() - t < 2.0


@pytest.mark.slow
def test_tight_but_bounded_settings_still_verify():
    """A certificate made with tolerances 1000x tighter than the defaults verifies."""
    T = _causal_map()
    cert = certify(T, grid_rtol=1e-12, tail_rtol=1e-13)
    assert verify_certificate(cert.to_dict()).ok


def test_witness_is_rechecked_for_what_it_proves(honest):
    """A witness frequency a few ulps away (another numpy's search) still verifies; a
    witness whose stored lower bound exceeds its re-evaluation does not."""
    d = copy.deepcopy(honest["causal"])
    i = next(i for i, w in enumerate(d["witnesses"]) if w["generator"]["kind"] == "sinusoid")
    w = d["witnesses"][i]
    from liftedilc.certification.witness import sinusoid_witness

    T = _causal_map()
    om = float(w["generator"]["omega"]) * (1 - 1e-4)
    moved = sinusoid_witness(T, om, power_iterations=0, n_taps=w["generator"].get("n_taps"))
    assert moved.lower != w["lower"]          # a different witness, proving nearly as much
    d["witnesses"][i] = {**moved.to_dict(include_vector=False)}
    res = verify_certificate(_rehash(d))
    if d["witness"]["generator"]["kind"] == "sinusoid":
        # It is also the best witness: the top-level copy moves with it.
        d["witness"] = {**moved.to_dict()}
        d["norm"]["lower"] = moved.lower
        d["norm"]["lower_method"] = moved.method
        res = verify_certificate(_rehash(d))
    assert res.ok, res.report()
    e = copy.deepcopy(honest["causal"])
    e["witnesses"][i]["lower"] *= 1 + 1e-6
    names = [m[0] for m in verify_certificate(_rehash(e)).mismatches]
    assert f"witnesses[{i}].lower" in names

"""Certificates never contradict themselves, are immutable, and ask operators capabilities."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.sparse.linalg import LinearOperator

from liftedilc import CausalToeplitz, Toeplitz
from liftedilc.certification import (
    Certificate,
    SpectralRadius,
    certify,
    verdict,
    verify_certificate,
)
from liftedilc.errors import (
    CertificateError,
    InvalidChoiceError,
    ParameterError,
    SystemTypeError,
)


def teaching(N=40):
    c = np.zeros(N)
    c[:2] = [0.5, 10.0]
    return CausalToeplitz(c)


# -- a complex matvec behind a real dtype (issue 10) --------------------------------------
def test_complex_valued_linear_operator_is_refused():
    # Declared float, returns 2j x: densifying dropped the imaginary part and the map was
    # certified monotonic with lower bound 2 > upper bound 0.
    op = LinearOperator((3, 3), dtype=float, matvec=lambda x: 2j * x,
                        rmatvec=lambda x: -2j * x)
    with pytest.raises(SystemTypeError, match="complex"):
        certify(op)
    with pytest.raises(SystemTypeError, match="complex"):
        certify(op, dense=False, lanczos=True)


# -- no self-contradictory certificate is ever issued --------------------------------------
def test_lying_frequency_bound_is_refused(monkeypatch):
    honest = verdict.frequency_bound

    def liar(T, **kw):
        b = honest(T, **kw)
        return dataclasses.replace(b, upper=0.5, poly_upper=0.5)   # witness is > 10

    monkeypatch.setattr(verdict, "frequency_bound", liar)
    with pytest.raises(CertificateError, match="self-contradictory.*lower bound"):
        certify(teaching(), dense=False)


def test_lying_dense_norm_is_refused(monkeypatch):
    honest = verdict.norm_dense

    def liar(T, **kw):
        return dataclasses.replace(honest(T, **kw), upper=0.1)

    monkeypatch.setattr(verdict, "norm_dense", liar)
    with pytest.raises(CertificateError, match="witness lower bound .* > upper bound"):
        certify(np.array([[0.5, 0.0], [3.0, 0.5]]))


def test_reversed_spectral_radius_enclosure_is_refused(monkeypatch):
    monkeypatch.setattr(verdict, "spectral_radius",
                        lambda T, **kw: SpectralRadius(0.5, 0.6, 0.4, "a lie", False))
    with pytest.raises(CertificateError, match="enclosure .* reversed"):
        certify(Toeplitz([2.0, 0.5, 2.0], 1, 30))


def test_rho_above_the_norm_bound_is_refused(monkeypatch):
    # rho <= ||T||_2 always: a proven rho >= 1.5 with ||T|| <= 1.2 is a contradiction.
    monkeypatch.setattr(verdict, "spectral_radius",
                        lambda T, **kw: SpectralRadius(1.5, 1.5, 1.5, "a lie", True))
    with pytest.raises(CertificateError, match="spectral radius"):
        certify(Toeplitz([0.5, 0.1, 0.6], 1, 30))


def test_verdict_not_implied_by_the_bounds_is_refused(monkeypatch):
    honest = verdict.decide
    calls = []

    def liar(*args):
        calls.append(args)
        return ("monotonic", "a lie") if len(calls) == 1 else honest(*args)

    monkeypatch.setattr(verdict, "decide", liar)
    with pytest.raises(CertificateError, match="verdict 'monotonic' is not the one"):
        certify(teaching())


def test_realization_that_does_not_describe_the_column_loses_the_every_N_claim():
    # The realization is checked against the column only on its first samples: tap 5 is
    # changed after that. The realization's sup (0.1) lies below a witness for the column
    # (>= 0.5); the certificate withdraws the every-N claim instead of contradicting it.
    from liftedilc.operators.statespace import realization

    a, N = 0.9, 200
    real = realization(a, 1.0, 0.1 * (1 - a), 0.0)      # sum of |h_k| = 0.1 = sup at w = 0
    col = np.r_[0.0, 0.1 * (1 - a) * a ** np.arange(N - 1)]
    np.testing.assert_allclose(real.markov(N), col, rtol=1e-12, atol=1e-15)
    col[5] += 0.5
    T = CausalToeplitz(col, realization=real)
    cert = certify(T, evidence="all")      # (by default the dense bound alone decides)
    sigma = float(sla.svdvals(T.to_dense())[0])
    assert cert.lower <= sigma <= cert.upper
    assert cert.sup is None
    assert any("does not describe" in n for n in cert.notes)


# -- immutability -------------------------------------------------------------------------
def test_certificate_is_immutable():
    cert = certify(teaching())
    with pytest.raises(dataclasses.FrozenInstanceError):
        cert.verdict = "monotonic"
    with pytest.raises(AttributeError):
        cert.notes.append("late note")
    with pytest.raises(TypeError, match="immutable"):
        cert.norm["upper"] = 0.5
    with pytest.raises(TypeError, match="immutable"):
        cert.witness["generator"]["omega"] = 0.0
    with pytest.raises(ValueError):
        cert.norm["dense"]["singular_values"][0] = 0.0
    assert isinstance(cert.to_dict()["norm"], dict)     # the encoded copy is plain JSON data


def test_notes_at_creation_and_with_notes():
    cert = certify(teaching(), notes=("from the report stage",))
    assert cert.notes[-1] == "from the report stage"
    h0 = cert.to_dict()["certificate_sha256"]
    more = cert.with_notes("checked again", "and again")
    assert isinstance(more, Certificate) and more is not cert
    assert more.notes == (*cert.notes, "checked again", "and again")
    assert cert.notes[-1] == "from the report stage"          # the original is unchanged
    assert more.to_dict()["certificate_sha256"] != h0
    assert more.upper == cert.upper and more.created == cert.created
    assert verify_certificate(more.to_json()).ok
    again = Certificate.from_json(more.to_json())
    assert again.notes == more.notes
    with pytest.raises(SystemTypeError, match="notes"):
        certify(teaching(), notes="one string, not a sequence")


# -- errors by cause ------------------------------------------------------------------------
@pytest.mark.parametrize("kw, error", [
    ({"dense": "yes"}, InvalidChoiceError),
    ({"lanczos": "sometimes"}, InvalidChoiceError),
    ({"sup": 2}, InvalidChoiceError),
    ({"dense_factor": 0.5}, ParameterError),
    ({"tail_rtol": 0.0}, ParameterError),
    ({"max_grid": 8}, ParameterError),
    ({"lanczos_maxiter": 0}, ParameterError),
    ({"power_iterations": -1}, ParameterError),
])
def test_bad_options_by_cause(kw, error):
    with pytest.raises(error):
        certify(teaching(), **kw)


# -- capabilities, not classes ----------------------------------------------------------------
class _Proxy:
    """A lifted operator that is no class the certifier knows: it forwards the protocol."""

    def __init__(self, inner):
        self._inner = inner
        self.kind = "proxy"

    shape = property(lambda self: self._inner.shape)
    N = property(lambda self: self._inner.N)
    blocks = property(lambda self: (1, 1))
    is_toeplitz = property(lambda self: True)
    is_lower_triangular = property(lambda self: self._inner.is_lower_triangular)
    realization = property(lambda self: getattr(self._inner, "realization", None))

    def matvec(self, x):
        return self._inner.matvec(x)

    def rmatvec(self, x):
        return self._inner.rmatvec(x)

    def to_dense(self):
        return self._inner.to_dense()

    def record_data(self):
        return None

    def toeplitz_taps(self):
        return self._inner.toeplitz_taps()

    def symbol(self, omega):
        return self._inner.symbol(omega)


@pytest.mark.parametrize("inner", [teaching(60), Toeplitz([0.3, 0.4, -0.2, 0.1], 2, 60)])
def test_any_protocol_operator_is_certified_by_its_capabilities(inner):
    proxy = _Proxy(inner)
    cert = certify(proxy, dense=False)
    sigma = float(sla.svdvals(inner.to_dense())[0])
    assert cert.lower <= sigma <= cert.upper
    assert cert.frequency_bound is not None        # the Toeplitz capability was used
    assert cert.kind == "proxy" and not cert.operator["stored"]
    assert cert.verdict == certify(inner, dense=False).verdict

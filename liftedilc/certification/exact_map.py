"""Certificates that hold the norm of a formed matrix's *exact* map too.

A law's trial map reaches :func:`~liftedilc.certification.certify` as a matrix formed in
floating point; its bracket is of that matrix. Where the exact map's norm has a proven
enclosure (the norm-optimal law with scalar weights on its own plant:
:func:`liftedilc.laws.norm_optimal.norm_enclosure`), ``certify(T, exact_norm=...)`` widens
the bracket to contain it, and the certificate stores the enclosure as ``norm.exact_map``
(:func:`exact_map_record`), which verification recomputes (:func:`enclosure_from_record`).
:func:`~liftedilc.certification.norm_optimal.certify_norm_optimal` does both for a law
(``docs/theory/what-a-certificate-proves.md``).
"""

from __future__ import annotations

from liftedilc.errors import CertificateError
from liftedilc.laws.norm_optimal import NormEnclosure, norm_enclosure

from .certificate import operator_from_record, operator_record


def exact_map_record(enc: NormEnclosure, *, store: bool = True) -> dict:
    """The certificate's ``norm.exact_map`` section (what verification recomputes).

    Parameters
    ----------
    enc : NormEnclosure
        From :func:`~liftedilc.laws.norm_optimal.norm_enclosure`.
    store : bool
        Store the plant's data (else only its hash: verification then cannot recompute
        the enclosure).

    Returns
    -------
    dict
        ``kind`` (``"norm_optimal"``), ``space``, the weights, ``plant`` (an operator
        record), ``lower``, ``upper`` and the terms they rest on, ``method``.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import lift
    >>> from liftedilc.certification.exact_map import exact_map_record
    >>> from liftedilc.laws.norm_optimal import norm_enclosure
    >>> rec = exact_map_record(norm_enclosure(lift(ct.tf([1], [1, -0.5], 1.0), 20),
    ...                                       we=1.0, wdu=1.0))
    >>> rec["kind"], rec["plant"]["kind"], rec["lower"] <= rec["upper"]
    ('norm_optimal', 'causal_toeplitz', True)
    """
    return {"kind": "norm_optimal", "space": enc.space, "we": float(enc.we),
            "wdu": float(enc.wdu), "wu": float(enc.wu),
            "plant": operator_record(enc.plant, store=store),
            "lower": enc.lower, "upper": enc.upper,
            "s_min_lower": enc.s_min[0], "s_min_upper": enc.s_min[1],
            "svd_min": enc.svd_min, "residual": enc.residual,
            "orthogonality_u": enc.orthogonality[0],
            "orthogonality_v": enc.orthogonality[1], "method": enc.method}


def enclosure_from_record(rec: dict) -> NormEnclosure:
    """Recompute the enclosure of a certificate's ``norm.exact_map`` section.

    Parameters
    ----------
    rec : dict
        The section, as :func:`exact_map_record` wrote it.

    Returns
    -------
    NormEnclosure
        Recomputed from the stored plant and weights.

    Raises
    ------
    CertificateError
        When the section is not a norm-optimal enclosure, or its plant is not stored.

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import lift
    >>> from liftedilc.certification.exact_map import enclosure_from_record, exact_map_record
    >>> from liftedilc.laws.norm_optimal import norm_enclosure
    >>> enc = norm_enclosure(lift(ct.tf([1], [1, -0.5], 1.0), 20), we=1.0, wdu=1.0)
    >>> enclosure_from_record(exact_map_record(enc)).upper == enc.upper
    True
    """
    if rec.get("kind") != "norm_optimal":
        raise CertificateError(f"unknown exact_map kind {rec.get('kind')!r} in certificate")
    plant = rec.get("plant") or {}
    if plant.get("data") is None:
        raise CertificateError("the certificate's norm-optimal enclosure (norm.exact_map) "
                               "does not store its plant: it cannot be recomputed")
    G = operator_from_record(plant)
    return norm_enclosure(G, we=rec["we"], wdu=rec["wdu"], wu=rec["wu"], space=rec["space"])


__all__ = ["exact_map_record", "enclosure_from_record"]

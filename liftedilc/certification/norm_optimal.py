"""Certificates of norm-optimal laws that hold the exact map's norm, not only the matrix's.

The law's trial map is formed in floating point (from the SVD of ``G`` or by a solve); its
construction error is in no allowance of the matrix's own bracket. With scalar weights on
the law's own plant the exact map's norm has a proven enclosure
(:func:`liftedilc.laws.norm_optimal.norm_enclosure`), and :func:`certify_norm_optimal`
passes it to :func:`~liftedilc.certification.certify` (``exact_norm=``;
``docs/theory/what-a-certificate-proves.md``).
"""

from __future__ import annotations

from .certificate import Certificate
from .verdict import certify


def certify_norm_optimal(law, G=None, *, space: str = "error", **options) -> Certificate:
    """Certificate of a norm-optimal law's trial map whose bracket holds the *exact* map's norm.

    :func:`~liftedilc.certification.certify` of the formed matrix (``law.trial_maps(G)``,
    bit for bit) with ``exact_norm=`` the enclosure of the exact map
    (:meth:`~liftedilc.laws.NormOptimalLaw.map_with_enclosure`): the bracket
    ``[lower, upper]`` then holds ``||T||_2`` of the matrix and of the map the law defines
    (the matrix's construction error, about ``sqrt(cond) eps`` relative by the SVD and more
    by the solve, is in no allowance of the matrix's own bracket). Where no enclosure is
    proven (matrix weights, a model other than ``G``) the certificate is of the matrix and
    a note says so.

    Parameters
    ----------
    law : NormOptimalLaw
        The law (bound to its plant).
    G : operator, optional
        The lifted plant (default: the law's).
    space : {"error", "input"}
        ``T_e`` or ``T_u``.
    **options
        Keywords of :func:`~liftedilc.certification.certify`.

    Returns
    -------
    Certificate

    Raises
    ------
    InvalidChoiceError
        For another ``space``.
    SystemTypeError
        When the error map is not defined (``wu > 0`` on a non-square block plant).

    Examples
    --------
    >>> import control as ct
    >>> from liftedilc import NormOptimalLaw, lift
    >>> from liftedilc.certification import certify_norm_optimal
    >>> G = lift(ct.tf([1], [1, -0.9], 1.0), 40)
    >>> cert = certify_norm_optimal(NormOptimalLaw(G, we=1.0, wdu=1e-2))
    >>> cert.verdict, cert.norm["exact_map"]["kind"]
    ('monotonic', 'norm_optimal')
    """
    T, enc, why = law.map_with_enclosure(G, space=space)
    if enc is None:
        notes = (f"the bracket is of the formed matrix only: no enclosure of the law's "
                 f"exact map is proven ({why}: no closed form in the singular values of "
                 f"G), so the matrix's construction error is in no allowance",
                 *options.pop("notes", ()))
        return certify(T, notes=notes, **options)
    return certify(T, exact_norm=enc, **options)


__all__ = ["certify_norm_optimal"]

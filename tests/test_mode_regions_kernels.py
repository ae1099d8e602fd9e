"""The rewritten region kernels against the formulas they replace, bit for bit.

:mod:`liftedilc.mode_regions` evaluates ``max |1/(x - c) - t|`` over a region and
``dist(c, X)`` in place, each corner once, from squared distances with one root (H49);
:func:`liftedilc.flexible_mode._finish` shares ``m`` and ``Delta`` across the ILC delays.
The references below are the straightforward per-edge formulas of the previous version
(every edge its own ends, ``np.where(on, max(full, ends), ends)``, ``sqrt`` per distance),
written out here from the region's corners and directions (not through the code under
test). The rewrite changes no rounding, so the numbers must be equal, not close.
"""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from liftedilc.flexible_mode import MODE_ROUNDING, _delta_base, _finish, _loop_part
from liftedilc.mode_regions import _box_region, _cone

_TOL = 1e-9                     # the on-edge tolerance of the previous version


def _norm(x, y, careful):
    return np.hypot(x, y) if careful else np.sqrt(x * x + y * y)


def _ref_geometry(points, edges, c, careful):
    """Corners ``s = p - c`` (with ``|s|`` and ``1/s``) and, per edge, ``(i, j or None,
    len, ux, uy)`` as the previous version formed them."""
    pts = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for p in points:
            sr, si = p.real - c.real, p.imag - c.imag
            a = _norm(sr, si, careful)
            if careful:
                inv = (sr / a / a, -si / a / a)
            else:
                a2 = sr * sr + si * si
                inv = (sr / a2, -si / a2)
            pts.append(((sr, si), a, inv))
        geo = []
        for e in edges:
            D = points[e[1]] - points[e[0]] if isinstance(e[1], int) else e[1]
            n = np.abs(D)
            geo.append((e[0], e[1] if isinstance(e[1], int) else None, n, np.real(D) / n,
                        np.imag(D) / n))
    return pts, geo


def _ref_edge(pts, g, careful):
    i, j, ln, ux, uy = g
    (s1r, s1i), a1, _ = pts[i]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        d = s1r * uy - s1i * ux
        half = np.where(d < 0, -0.5, 0.5) / np.abs(d)
        cr, ci, R = uy * half, ux * half, np.abs(half)
        l0 = s1r * ux + s1i * uy
        lam = (ux / ln, uy / ln, l0 / ln)
        far_min = None
        if j is not None:
            lim = 2 * (a1 + pts[j][1]) + 1e-300
            far_min = 1.0 / lim if careful else 1.0 / (lim * lim)
    return cr, ci, R, l0, lam, far_min


def _ref_image_max(points, edges, c, t, careful):
    # A point t beyond the plain range takes hypot (the previous version rebuilt the region).
    careful = careful or not float(np.max(np.abs(t), initial=0.0)) <= 1e100
    pts, geo = _ref_geometry(points, edges, c, careful)
    tr, ti, t_abs = t.real, t.imag, np.abs(t)
    out = None
    for g in geo:
        i, j = g[0], g[1]
        cr, ci, R, _, (a, b, lc), far_min = _ref_edge(pts, g, careful)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            qr, qi = pts[i][2]
            ends = _norm(qr - tr, qi - ti, careful)
            if j is None:
                ends = np.maximum(ends, t_abs)
            else:
                qr, qi = pts[j][2]
                ends = np.maximum(ends, _norm(qr - tr, qi - ti, careful))
            gr, gi = cr - tr, ci - ti
            dist = _norm(gr, gi, careful)
            k = R / dist
            fr, fi = cr + k * gr, ci + k * gi
            full = dist + R
            if careful:
                n = np.hypot(fr, fi)
                pr, pi, size = fr / n / n, fi / n / n, n
            else:
                size = fr * fr + fi * fi
                pr, pi = fr / size, fi / size
            lam = pr * a - pi * b - lc
            if j is None:
                on = (lam >= -_TOL * pts[i][1]) | (size <= (1e-300 if careful else 0.0))
            else:
                on = (lam >= -_TOL) & (lam <= 1 + _TOL) & (size >= far_min)
            on &= np.isfinite(full)
        e = np.where(on, np.maximum(full, ends), ends)
        out = e if out is None else np.maximum(out, e)
    return out


def _ref_distance(points, edges, c, inside, careful):
    pts, geo = _ref_geometry(points, edges, c, careful)
    d = None
    for g in geo:
        i, j, ln, ux, uy = g
        (sr, si), _, _ = pts[i]
        _, _, _, l0, _, _ = _ref_edge(pts, g, careful)
        lam = np.maximum(-l0, 0.0) if j is None else np.clip(-l0, 0.0, ln)
        with np.errstate(invalid="ignore"):
            move = ln > 0
            e = _norm(sr + np.where(move, lam * ux, 0.0), si + np.where(move, lam * uy, 0.0),
                      careful)
        d = e if d is None else np.minimum(d, e)
    return np.where(inside, 0.0, d)


_coord = st.floats(-3, 3, allow_nan=False)
_arr = st.lists(st.tuples(_coord, st.floats(0, 2), st.floats(0.0, 3), st.floats(0, 2),
                          _coord, _coord, _coord, _coord), min_size=1, max_size=12)


def _same(a, b):
    assert np.array_equal(a, b, equal_nan=True), np.max(np.abs(a - b))


@settings(max_examples=80, deadline=None)
@given(_arr, st.booleans(), st.booleans())
def test_box_region_image_max_and_distance_bit_for_bit(rows, open_top, careful):
    xl, yl, w, yr, cr, ci, tr, ti = (np.array(v) for v in zip(*rows, strict=True))
    xr = xl + w
    yt = np.full(xl.size, math.inf) if open_top else np.maximum(yl, yr) + 1.0
    region = _box_region(xl, yl, xr, yr, yt)
    c, t = cr + 1j * ci, tr + 1j * ti
    at = region.at(c) if not careful else type(region.at(c))(region, c, careful=True)
    _same(at.image_max(t), _ref_image_max(region.points, region.edges, c, t, at.careful))
    _same(at.distance(), _ref_distance(region.points, region.edges, c, region.inside(c),
                                       at.careful))


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(st.floats(-2, 2), st.floats(0.01, 2), st.floats(0.01, 3),
                          st.floats(0.01, 2), st.floats(0.05, 5), _coord, _coord, _coord,
                          _coord), min_size=1, max_size=12), st.booleans())
def test_cone_region_image_max_and_distance_bit_for_bit(rows, careful):
    xl, yl, w, yr, pb, cr, ci, tr, ti = (np.array(v) for v in zip(*rows, strict=True))
    xr = xl + w
    a, b = (xl + 1j * yl) / pb, (xr + 1j * yr) / pb
    dl = np.where(xl >= 0, 1j, a / np.abs(a))
    dr = np.where(xr >= 0, b / np.abs(b), 1j)
    region = _cone(a, b, dl, dr)
    c, t = cr + 1j * ci, tr + 1j * ti
    at = region.at(c) if not careful else type(region.at(c))(region, c, careful=True)
    _same(at.image_max(t), _ref_image_max(region.points, region.edges, c, t, at.careful))
    # The reference's inside test, written out: left of a -> b, right of the left ray, left
    # of the right ray.
    def unit(z):
        return z * (1.0 / np.abs(z))

    def cross(p, q):
        return (np.conj(p) * q).imag

    ca, cb = unit(c - a), unit(c - b)
    inside = (cross(unit(b - a), ca) >= 0) & (cross(dl, ca) <= 0) & (cross(dr, cb) >= 0)
    _same(at.distance(), _ref_distance(region.points, region.edges, c, inside, at.careful))


def _ref_finish(points, edges, c_of, sign, Ac, Bc, bc, rho, careful=False):
    """The previous ``_loop_part`` + ``_finish``: ``W``, ``Phi``, ``Delta`` and the bound."""
    c = -sign * bc
    small = np.abs(bc) < 1e-300
    bsafe = np.where(small, 1.0, bc)
    W = np.where(small, 1.0, np.abs(bc) * _ref_image_max(points, edges, c, sign / bsafe,
                                                         careful))
    dist = _ref_distance(points, edges, c, c_of(c), careful)
    kb = Bc * bc
    ksmall = np.abs(kb) < 1e-300
    ksafe = np.where(ksmall, 1.0, kb)
    phi = np.where(ksmall, np.abs(Ac) + np.abs(Bc) * W, np.abs(kb) * _ref_image_max(
        points, edges, c, sign * (Ac + Bc) / ksafe, careful))
    rho_A, rho_B, rho_beta, rho_gamma = rho
    with np.errstate(divide="ignore"):
        m = np.where(dist > 0, 1.0 / dist, np.inf)
    with np.errstate(invalid="ignore"):
        delta = rho_beta * m + rho_gamma * W
        delta = np.where(np.isfinite(delta) & np.isfinite(phi), delta, np.inf)
        up = phi + rho_A + (rho_B + np.abs(Bc) * delta) * W / (1 - delta)
    up = np.where(delta < 1, up * (1 + MODE_ROUNDING), np.inf)
    return up, delta


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(-2, 2), st.floats(0.01, 2), st.floats(0.01, 3),
                          st.floats(0.01, 2), st.floats(0.05, 5), _coord, _coord, _coord,
                          _coord, _coord, _coord, st.floats(0, 0.1), st.floats(0, 0.1)),
                min_size=1, max_size=12), st.sampled_from([1.0, -1.0]))
def test_finish_bit_for_bit(rows, sign):
    xl, yl, w, yr, pb, br, bi, ar, ai, qr, qi, r1, r2 = (np.array(v) for v in zip(
        *rows, strict=True))
    xr = xl + w
    a, b = (xl + 1j * yl) / pb, (xr + 1j * yr) / pb
    dl = np.where(xl >= 0, 1j, a / np.abs(a))
    dr = np.where(xr >= 0, b / np.abs(b), 1j)
    region = _cone(a, b, dl, dr, sign)
    bc, Ac, Bc = br + 1j * bi, ar + 1j * ai, qr + 1j * qi
    rho = (r1, r2, 0.5 * r1, 0.5 * r2)
    lp = _loop_part(region, bc)
    up, delta = _finish(lp, _delta_base(lp, rho[2], rho[3]), Ac, Bc, bc, rho[0], rho[1])
    ref_up, ref_delta = _ref_finish(region.points, region.edges, region.inside, sign, Ac, Bc,
                                    bc, rho, lp[0].careful)
    _same(up, ref_up)
    _same(delta, ref_delta)

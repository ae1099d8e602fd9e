r"""The regions of a flexible-mode proof and the largest distance over their images.

A region ``X`` of the complex plane (a box above a chord, or the cone of a participation
cell reaching 0; ``docs/theory/parameter-boxes.md``, "A flexible mode over its band") is
given by its corners and edges; :func:`region_image_max` and :func:`cone_image_max` bound
``max |1/(x - c) - t|`` over ``X`` (``1/(x - c)`` is analytic on ``X``, so the maximum is on
the edges, each mapped to a circle arc), :func:`region_distance` and
:func:`cone_distance` give ``dist(c, X)``. :mod:`liftedilc.flexible_mode` evaluates them
per (``f_n`` cell, frequency cell) for every loop; what does not depend on the loop is
kept with the region, what does not depend on ``t`` is shared by every ``t`` of a loop.
"""

from __future__ import annotations

import numpy as np

from liftedilc.errors import ParameterError

# -----------------------------------------------------------------------------------------
# geometry: the largest distance over the image of a box under x -> 1/(x - c)
# -----------------------------------------------------------------------------------------
#: Tolerance of the test that the farthest point's preimage lies on an edge (it favours the
#: larger value: a point within it counts as on the edge).
_ON_EDGE_TOL = 1e-9

#: Magnitudes the plain arithmetic of :class:`_Edge` takes: with every point, pole and
#: ``t`` below the upper and every distance from the pole (and edge length) above the lower,
#: no square over- or underflows; otherwise a region is evaluated with ``hypot``.
_PLAIN_RANGE = (1e-100, 1e100)


def _norm(x, y, careful: bool):
    return np.hypot(x, y) if careful else np.sqrt(x * x + y * y)


class _Point:
    """A corner ``s = p - c`` of a region: its coordinates, ``|s|`` and ``1/s``."""

    def __init__(self, sr, si, careful: bool):
        self.s = (sr, si)
        with np.errstate(divide="ignore", invalid="ignore"):
            if careful:
                self.abs = np.hypot(sr, si)
                self.inv = (sr / self.abs / self.abs, -si / self.abs / self.abs)
            else:
                a2 = sr * sr
                a2 += si * si
                self.abs = np.sqrt(a2)                  # _norm's sqrt(x * x + y * y)
                self.inv = (sr / a2, -si / a2)


class _Edge:
    """The segment ``[p1, p2]`` (or the ray ``p1 + direction [0, inf)``) in the coordinates
    ``s = x - c`` (:class:`_Point` s, real arrays), with everything of :meth:`raise_to`
    that does not depend on the point ``t`` (computed once per loop: the loop's part and
    every ILC delay share it).

    The line ``Re(s conj(n)) = d`` (``n`` a unit normal, ``d >= 0``) maps under ``s -> 1/s``
    to the circle through 0 of centre ``C = conj(n)/(2d)``, radius ``R = 1/(2d)``.
    """

    def __init__(self, p1: _Point, p2: _Point | None, geo: tuple, careful: bool = False):
        self.ray, self.careful, self.p1, self.p2 = p2 is None, careful, p1, p2
        (s1r, s1i), (self.len, ux, uy, a, b) = p1.s, geo   # the direction: no c in it
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            d = s1r * uy                                    # n = -j u
            d -= s1i * ux
            # C = conj(n)/(2d) is the same for (n, d) and (-n, -d): no sign to fix (and
            # 0.5/d is -0.5/|d| exactly for d < 0); R = 1/(2|d|).
            half = np.divide(0.5, d, out=d)
            self.cr, self.ci, self.R = uy * half, ux * half, np.abs(half)
            self.l0 = s1r * ux
            self.l0 += s1i * uy                             # Re(s1 conj u)
            # lam = Re((pre - s1) conj u) / |D|, the preimage's place on the edge.
            self.lam = (a, b, self.l0 / self.len)
            if self.ray:
                self.lam_min = -_ON_EDGE_TOL * p1.abs
            else:
                lim = p1.abs + p2.abs
                lim *= 2
                lim += 1e-300                               # |1/far| <= lim
                self.far_min = 1.0 / lim if careful else 1.0 / (lim * lim)
        self.u = (ux, uy)

    def raise_to(self, out: np.ndarray, tr, ti) -> None:
        """Raise ``out`` (in place) to the farthest point of the full circle from ``t`` where
        its preimage lies on the edge: with ``out`` at least the ends' distances this is
        ``max |1/s - t|`` over the edge (:meth:`_RegionAt.image_max`)."""
        if self.careful:
            self._raise_careful(out, tr, ti)
            return
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            # The plain arithmetic in place: each step is the operation (and rounding) of
            # ``sqrt(x * x + y * y)``, ``c + k g``, ... written out, into reused buffers.
            gr = np.subtract(self.cr, tr)
            gi = np.subtract(self.ci, ti)
            full = np.multiply(gr, gr)
            k = np.multiply(gi, gi)
            full += k
            np.sqrt(full, out=full)                         # dist
            # t at the centre (dist = 0): every point of the circle is as far as the ends.
            np.divide(self.R, full, out=k)                  # k = R / dist
            fr, fi = np.multiply(k, gr, out=gr), np.multiply(k, gi, out=gi)
            fr += self.cr                                   # the farthest point
            fi += self.ci
            full += self.R                                  # dist + R
            size = np.multiply(fr, fr, out=k)
            size += fi * fi
            pr, pi = np.divide(fr, size, out=fr), np.divide(fi, size, out=fi)
            a, b, c = self.lam                              # the preimage is pr - j pi
            lam = np.multiply(pr, a, out=pr)
            lam -= np.multiply(pi, b, out=pi)
            lam -= c
            tol = _ON_EDGE_TOL
            if self.ray:
                # lam is a length here: the tolerance is relative to the corner's distance.
                on = lam >= self.lam_min
                on |= size <= 0.0
            else:
                # A bounded segment holds no preimage beyond its ends (rounding can put the
                # preimage of the image point 0, x = inf, anywhere on the line).
                on = lam >= -tol
                on &= lam <= 1 + tol
                on &= size >= self.far_min
            # ``full`` is finite here (d = 0 would be R = inf: the plain arithmetic is only
            # kept with every R and |t| <= 1e100, so no isfinite test is needed).
            np.maximum(out, full, out=out, where=on)

    def _raise_careful(self, out: np.ndarray, tr, ti) -> None:
        """:meth:`raise_to` with ``hypot`` (no square over- or underflows)."""
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            gr, gi = self.cr - tr, self.ci - ti
            dist = np.hypot(gr, gi)
            k = self.R / dist
            fr, fi = self.cr + k * gr, self.ci + k * gi     # the farthest point
            full = dist + self.R
            n = np.hypot(fr, fi)
            pr, pi = fr / n / n, fi / n / n
            a, b, c = self.lam
            lam = pr * a - pi * b - c
            tol = _ON_EDGE_TOL
            if self.ray:
                on = (lam >= self.lam_min) | (n <= 1e-300)
            else:
                on = (lam >= -tol) & (lam <= 1 + tol) & (n >= self.far_min)
            on &= np.isfinite(full)
            np.maximum(out, full, out=out, where=on)

    def distance(self) -> np.ndarray:
        """Distance from 0 (``x = c``) to the edge."""
        x, y = self._nearest()
        return _norm(x, y, self.careful)

    def distance2(self) -> np.ndarray:
        """The square ``x * x + y * y`` whose root is :meth:`distance` in plain arithmetic."""
        x, y = self._nearest()
        x *= x
        x += y * y
        return x

    def _nearest(self) -> tuple:
        """The edge's point nearest to 0, ``(x, y)``."""
        lam = np.negative(self.l0)
        if self.ray:
            np.maximum(lam, 0.0, out=lam)
        else:
            np.clip(lam, 0.0, self.len, out=lam)
        (sr, si), (ux, uy) = self.p1.s, self.u
        with np.errstate(invalid="ignore"):
            move = self.len > 0                             # a point: itself
            if np.all(move):                                # (np.where would keep every one)
                x, y = lam * ux, lam * uy
            else:
                x, y = np.where(move, lam * ux, 0.0), np.where(move, lam * uy, 0.0)
            x += sr
            y += si
            return x, y


def _cross(a, b):
    return (np.conj(a) * b).imag


def _unit(z):
    with np.errstate(divide="ignore", invalid="ignore"):
        return z * (1.0 / np.abs(z))


class _Region:
    """A convex region ``X`` per (row, frequency cell), by its corners (complex arrays), its
    edges (segments ``(i, j)`` between corners, rays ``(i, direction)``) and an ``inside(c)``
    test: ``max |1/(x - c) - t|`` over ``X`` is the largest over its edges (``1/(x - c)`` is
    analytic on ``X``; the image of ``x = inf`` is 0, an end of every ray), ``dist(c, X)``
    the smallest."""

    def __init__(self, points, edges, inside, sign: float = 1.0):
        self.points, self.edges, self.inside, self.sign = points, edges, inside, sign
        # The corners' real and imaginary parts, contiguous (read for every pole c).
        self.parts = [(np.ascontiguousarray(p.real), np.ascontiguousarray(p.imag))
                      for p in points]
        lo, hi = _PLAIN_RANGE
        big = max(float(np.max(np.abs(p), initial=0.0)) for p in points)
        # Each edge's direction (no pole in it): length, unit vector, unit / length.
        self.geo = []
        with np.errstate(divide="ignore", invalid="ignore"):
            for e in edges:
                D = points[e[1]] - points[e[0]] if isinstance(e[1], int) else e[1]
                n = np.abs(D)
                ux, uy = np.real(D) / n, np.imag(D) / n
                self.geo.append((n, ux, uy, ux / n, uy / n))
        lens = [g[0] for g, e in zip(self.geo, edges, strict=True) if isinstance(e[1], int)]
        self.tame = big <= hi and all(np.all((x == 0) | (x >= lo)) for x in lens)
        self._d0 = None
        #: What a caller derives from the region alone (kept with it, read only).
        self.memo: dict = {}

    def at(self, c, c_abs=None) -> _RegionAt:
        """The region seen from ``c`` (``c_abs``: ``|c|``, if known)."""
        return _RegionAt(self, np.asarray(c, complex), c_abs=c_abs)

    def distance_from_zero(self) -> np.ndarray:
        if self._d0 is None:                      # the same for every loop: kept
            self._d0 = self.at(0j).distance()
        return self._d0


class _RegionAt:
    """A :class:`_Region` seen from the pole ``c``: the edges in ``s = x - c``, in plain
    arithmetic where every magnitude lies in :data:`_PLAIN_RANGE` (``hypot`` otherwise)."""

    def __init__(self, region: _Region, c, careful: bool = False, c_abs=None):
        self.region, self.c = region, c
        lo, hi = _PLAIN_RANGE
        c_abs = np.abs(c) if c_abs is None else c_abs
        careful = careful or not (region.tame and float(np.max(c_abs, initial=0.0)) <= hi)
        self._build(careful)
        if not careful and not (all(float(np.max(e.R, initial=0.0)) <= hi for e in self.edges)
                                and float(np.min(self._dist, initial=hi)) >= lo):
            self._build(True)

    def _build(self, careful: bool) -> None:
        cr, ci = self.c.real, self.c.imag
        pts = [_Point(pr - cr, pi - ci, careful) for pr, pi in self.region.parts]
        self.careful, self.points = careful, pts
        self.edges = [_Edge(pts[e[0]], pts[e[1]] if isinstance(e[1], int) else None, g,
                            careful) for e, g in zip(self.region.edges, self.region.geo,
                                                     strict=True)]
        if careful:
            d = self.edges[0].distance()
            for e in self.edges[1:]:
                d = np.minimum(d, e.distance())
        else:
            # The least square, then its root (sqrt is monotone and correctly rounded: the
            # same as the least root).
            d = self.edges[0].distance2()
            for e in self.edges[1:]:
                np.minimum(d, e.distance2(), out=d)
            np.sqrt(d, out=d)
        self._dist = np.where(self.region.inside(self.c), 0.0, d)

    def image_max(self, t) -> np.ndarray:
        """``max |1/(x - c) - t|`` over the region: the largest over its edges, each the
        farther of its ends or the farthest point of its arc (:meth:`_Edge.raise_to`). An
        end is shared by two edges: every corner's distance (and ``|t|``, the image of ``x
        = inf``, with a ray) is taken once, the arcs raise their maximum in place."""
        t = np.asarray(t, complex)
        t_abs = np.abs(t)
        if not self.careful and not float(np.max(t_abs, initial=0.0)) <= _PLAIN_RANGE[1]:
            return _RegionAt(self.region, self.c, careful=True).image_max(t)
        tr, ti = t.real, t.imag
        cf = self.careful
        out = None
        with np.errstate(invalid="ignore", over="ignore"):
            for p in self.points:
                qr, qi = p.inv
                if cf:
                    e = np.hypot(qr - tr, qi - ti)
                else:
                    # The squares (sqrt is monotone and correctly rounded: the root of the
                    # largest is the largest root, bit for bit).
                    e = np.subtract(qr, tr)
                    y = np.subtract(qi, ti)
                    e *= e
                    y *= y
                    e += y
                out = e if out is None else np.maximum(out, e, out=out)
            if not cf:
                np.sqrt(out, out=out)
            if any(e.ray for e in self.edges):
                out = np.maximum(out, t_abs, out=out)           # x = inf maps to 0
        for e in self.edges:
            e.raise_to(out, tr, ti)
        return out

    def distance(self) -> np.ndarray:
        return self._dist


def _box_region(xl, yl, xr, yr, yt, sign: float = 1.0) -> _Region:
    """The region of :func:`region_image_max` (one kind of top for every element)."""
    xl, yl, xr, yr, yt = np.broadcast_arrays(*(np.asarray(v, float) for v in (
        xl, yl, xr, yr, yt)))
    open_top = bool(np.isinf(yt).all())
    if not open_top and np.isinf(yt).any():
        raise ParameterError("a region is open above for every element or for none")
    bl, br = xl + 1j * yl, xr + 1j * yr
    if open_top:
        points, edges = [bl, br], [(0, 1), (0, 1j), (1, 1j)]
    else:
        points, edges = [bl, br, xl + 1j * yt, xr + 1j * yt], [(0, 1), (0, 2), (1, 3), (2, 3)]
    width = xr - xl

    def inside(c):
        with np.errstate(divide="ignore", invalid="ignore"):
            chord = np.where(width > 0, yl + (c.real - xl) / width * (yr - yl),
                             np.minimum(yl, yr))
        return (c.real >= xl) & (c.real <= xr) & (c.imag >= chord) & (c.imag <= yt)
    return _Region(points, edges, inside, sign)


def _cone(a, b, dl, dr, sign: float = 1.0) -> _Region:
    """The region of :func:`cone_image_max`."""
    a, b, dl, dr = np.broadcast_arrays(*(np.asarray(v, complex) for v in (a, b, dl, dr)))
    ab = _unit(b - a)                     # no c in it: once per region

    def inside(c):
        # Left of a -> b, right of the left ray (outward), left of the right ray; the
        # differences from the corners as directions (no product underflows).
        ca, cb = _unit(c - a), _unit(c - b)
        out = _cross(ab, ca) >= 0
        out &= _cross(dl, ca) <= 0
        out &= _cross(dr, cb) >= 0
        return out
    return _Region([a, b], [(0, 1), (0, dl), (1, dr)], inside, sign)


def _per_top(f, *args) -> np.ndarray:
    """``f`` on the elements open above (``yt = inf``, the fifth argument) and on the rest
    apart: a region has one kind of top (:func:`_box_region`)."""
    v = np.broadcast_arrays(*(np.asarray(x) for x in args))
    out = np.empty(v[0].shape)
    open_top = np.isinf(v[4])
    for m in (open_top, ~open_top):
        if m.any():
            out[m] = f(m, [x[m] for x in v])
    return out


def region_image_max(xl, yl, xr, yr, yt, c, t) -> np.ndarray:
    r"""``max |1/(x - c) - t|`` over the convex region ``R`` above the chord from ``xl + j
    yl`` to ``xr + j yr`` (``xl <= xr``), between the verticals ``Re x = xl``, ``Re x = xr``
    and below ``Im x = yt`` (``yt`` may be ``inf``), elementwise; ``c`` must lie outside.

    ``1/(x - c)`` is analytic on ``R``, so the maximum is on its edges (and at ``x = inf``,
    the image 0, when ``yt = inf``), each mapped to a circle arc (:class:`_Edge`). A box
    is the case ``yl = yr``.

    Parameters
    ----------
    xl, yl : array_like of float
        Left end of the bottom chord, ``xl + j yl``.
    xr, yr : array_like of float
        Right end of the bottom chord, ``xr + j yr`` (``xr >= xl``).
    yt : array_like of float
        Top of the region (``inf``: open above).
    c : array_like of complex
        The pole of the map, outside the region.
    t : array_like of complex
        The point distances are measured from.

    Returns
    -------
    ndarray of float
        The maximum, elementwise over the broadcast arguments.

    Examples
    --------
    The unit square ``[1, 2] x [0, 1]``, ``c = 0``: ``1/x`` is largest in modulus at ``x =
    1``.

    >>> import numpy as np
    >>> from liftedilc.flexible_mode import region_image_max
    >>> v = [np.array([x]) for x in (1.0, 0.0, 2.0, 0.0, 1.0, 0.0, 0.0)]
    >>> float(region_image_max(*v)[0])
    1.0
    """
    return _per_top(lambda m, v: _box_region(*v[:5]).at(v[5]).image_max(v[6]),
                    xl, yl, xr, yr, yt, c, t)


def region_distance(xl, yl, xr, yr, yt, c) -> np.ndarray:
    """Distance from ``c`` to the region of :func:`region_image_max` (0 inside).

    Parameters
    ----------
    xl, yl : array_like of float
        Left end of the bottom chord, ``xl + j yl``.
    xr, yr : array_like of float
        Right end of the bottom chord, ``xr + j yr`` (``xr >= xl``).
    yt : array_like of float
        Top of the region (``inf``: open above).
    c : ndarray of complex
        The points (an array: its ``.real`` and ``.imag`` are read).

    Returns
    -------
    ndarray of float
        The distance, elementwise; 0 for a point inside the region.

    Examples
    --------
    The square ``[1, 2] x [0, 1]``: the origin is 1 away, its centre inside:

    >>> import numpy as np
    >>> from liftedilc.flexible_mode import region_distance
    >>> c = np.array([0j, 1.5 + 0.5j, 3.0 + 0j])
    >>> region_distance(1.0, 0.0, 2.0, 0.0, 1.0, c).tolist()
    [1.0, 0.0, 1.0]
    """
    return _per_top(lambda m, v: _box_region(*v[:5]).at(v[5]).distance(), xl, yl, xr, yr, yt,
                    c)


def cone_image_max(a, b, dl, dr, c, t) -> np.ndarray:
    """``max |1/(x - c) - t|`` over the convex region above the segment ``[a, b]``, bounded
    by the rays ``a + dl [0, inf)`` and ``b + dr [0, inf)`` (and ``x = inf``), elementwise.

    The region of a participation cell reaching 0 (:func:`_cell_region`).

    Parameters
    ----------
    a, b : array_like of complex
        Ends of the bottom segment.
    dl, dr : array_like of complex
        Directions of the rays from ``a`` and from ``b``.
    c : array_like of complex
        The pole of the map, outside the region.
    t : array_like of complex
        The point distances are measured from.

    Returns
    -------
    ndarray of float
        The maximum, elementwise.

    Examples
    --------
    The half-strip above ``[1, 2]``: ``|1/x|`` is largest at ``x = 1``:

    >>> import numpy as np
    >>> from liftedilc.flexible_mode import cone_image_max
    >>> a, b, up = np.array([1 + 0j]), np.array([2 + 0j]), np.array([1j])
    >>> cone_image_max(a, b, up, up, np.array([0j]), np.array([0j])).tolist()
    [1.0]
    """
    return _cone(a, b, dl, dr).at(c).image_max(t)


def cone_distance(a, b, dl, dr, c) -> np.ndarray:
    """Distance from ``c`` to the region of :func:`cone_image_max` (0 inside).

    Parameters
    ----------
    a, b : array_like of complex
        Ends of the bottom segment.
    dl, dr : array_like of complex
        Directions of the rays from ``a`` and from ``b``.
    c : array_like of complex
        The points.

    Returns
    -------
    ndarray of float
        The distance, elementwise; 0 for a point inside the region.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.flexible_mode import cone_distance
    >>> a, b, up = np.array([1 + 0j]), np.array([2 + 0j]), np.array([1j])
    >>> cone_distance(a, b, up, up, np.array([0j])).tolist()
    [1.0]
    >>> cone_distance(a, b, up, up, np.array([1.5 + 5j])).tolist()
    [0.0]
    """
    return _cone(a, b, dl, dr).at(c).distance()


__all__ = ["region_image_max", "region_distance", "cone_image_max", "cone_distance"]

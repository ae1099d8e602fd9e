"""JSON in and out: the one writer and reader of every file liftedilc writes.

**The non-finite policy.** Every JSON file liftedilc writes is standard JSON (RFC 8259:
no ``NaN`` or ``Infinity`` literals, which Python writes by default and most other
parsers refuse). A non-finite float is written as the object
``{"__float__": "nan" | "inf" | "-inf"}`` and :func:`loads` turns it back into the float,
so a value round-trips exactly, and a reader that does not know the tag sees an object,
never a number it could take for a bound. Certificates have stored non-finite numbers this
way since 0.2; claim files, run folders, exports and data files now do too.

:func:`jsonable` converts what the package holds (numpy arrays and scalars, tuples,
complex numbers as ``[re, im]``) to JSON types under that policy; :func:`dumps` writes it
(sorted keys; ``canonical=True``: no spaces, the form every content hash is taken of);
:func:`loads` reads strictly (duplicate keys and the non-standard literals refused).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from liftedilc.errors import DuplicateKeyError

#: The key of a non-finite float's object, ``{"__float__": "inf"}``.
NONFINITE_KEY = "__float__"
#: The values that key may hold.
NONFINITE_VALUES = ("nan", "inf", "-inf")
#: Element types of a list that :func:`jsonable` passes through when all are finite
#: (``bool`` is not among them: it is written as ``true``/``false``, never tested here).
_PLAIN_NUMBERS = frozenset({float, int})


def encode_float(x: float) -> float | dict:
    """``x`` itself when finite, else its tagged object ``{"__float__": "inf"}``.

    Parameters
    ----------
    x : float
        Any real number (numpy floats included).

    Returns
    -------
    float or dict
        The float, or ``{"__float__": "nan" | "inf" | "-inf"}``.

    Examples
    --------
    >>> from liftedilc.jsonio import encode_float
    >>> encode_float(0.5), encode_float(float("-inf"))
    (0.5, {'__float__': '-inf'})
    """
    x = float(x)
    if math.isfinite(x):
        return x
    return {NONFINITE_KEY: "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")}


def jsonable(obj: Any, *, default: Callable[[Any], Any] | None = None) -> Any:
    """``obj`` as JSON types, with the module's non-finite policy, recursively.

    Parameters
    ----------
    obj : object
        Dicts (keys become strings), lists, tuples, numpy arrays (nested lists), numpy
        scalars, bools, ints, floats (non-finite ones tagged), complex numbers
        (``[re, im]``), strings and ``None``.
    default : callable, optional
        Called on any other object; its result is converted in turn. ``None``: such an
        object is refused.

    Returns
    -------
    object
        Plain ``dict``, ``list``, ``str``, ``int``, ``float``, ``bool`` or ``None``.

    Raises
    ------
    TypeError
        For an object of another type when ``default`` is ``None``.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.jsonio import jsonable
    >>> jsonable({"taps": np.array([1.0, np.inf]), 2: (np.int64(3), 1j)})
    {'taps': [1.0, {'__float__': 'inf'}], '2': [3, [0.0, 1.0]]}
    """
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v, default=default) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        # A flat list of finite floats is already JSON: tested in C (map), since a
        # per-element call took ~2.7 s of the bearing's synthesis for ~4 MB of claims.
        if set(map(type, obj)) <= _PLAIN_NUMBERS and _all_finite(obj):
            return list(obj)
        return [jsonable(v, default=default) for v in obj]
    if isinstance(obj, np.ndarray):
        # (float128's tolist keeps numpy scalars: element by element, as before)
        if obj.dtype.kind in "iu" or (obj.dtype.kind == "f" and obj.dtype.itemsize <= 8
                                      and np.isfinite(obj).all()):
            return obj.tolist()
        return jsonable(obj.tolist(), default=default)
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return encode_float(obj)
    if isinstance(obj, (complex, np.complexfloating)):
        return [encode_float(obj.real), encode_float(obj.imag)]
    if default is None:
        raise TypeError(f"cannot write a {type(obj).__name__} as JSON")
    return jsonable(default(obj), default=default)


def _all_finite(values) -> bool:
    """Every number finite; an int too large for a float is written as it is (False:
    the element-by-element path)."""
    try:
        return all(map(math.isfinite, values))
    except OverflowError:
        return False


def dumps(obj: Any, *, indent: int | None = 1, canonical: bool = False,
          default: Callable[[Any], Any] | None = None, sort_keys: bool = True) -> str:
    """JSON text of ``obj`` (through :func:`jsonable`), keys sorted, never a NaN literal.

    Parameters
    ----------
    obj : object
        What :func:`jsonable` accepts.
    indent : int or None, optional
        Indentation (default 1); ``None``: one line with ``", "`` and ``": "``.
    canonical : bool, optional
        The hashed form: one line, no spaces (``indent`` is ignored).
    default : callable, optional
        As in :func:`jsonable`.
    sort_keys : bool, optional
        Sort the keys (default; always for ``canonical``); ``False``: insertion order, for
        text shown to a reader.

    Returns
    -------
    str
        The text, without a final newline.

    Raises
    ------
    TypeError
        As :func:`jsonable`.

    Examples
    --------
    >>> from liftedilc.jsonio import dumps, loads
    >>> dumps({"b": float("nan"), "a": 1}, canonical=True)
    '{"a":1,"b":{"__float__":"nan"}}'
    >>> loads(dumps([float("inf")]))
    [inf]
    """
    data = jsonable(obj, default=default)
    if canonical:
        return json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return json.dumps(data, sort_keys=sort_keys, indent=indent, allow_nan=False)


def _unique_keys(pairs):
    seen = {}
    for key, value in pairs:
        if key in seen:
            raise DuplicateKeyError(f"the key {key!r} appears twice in one object (JSON "
                                    "parsers disagree on which value counts)")
        seen[key] = value
    return seen


def _no_constant(name: str):
    raise ValueError(f"non-standard JSON constant {name} (non-finite numbers are stored as "
                     '{"__float__": ...})')


def strict_loads(text: str | bytes) -> Any:
    """``json.loads`` refusing duplicate keys and the ``NaN``/``Infinity`` literals.

    Tagged non-finite floats stay tagged (a certificate decodes them with its arrays);
    :func:`loads` also decodes them.

    Parameters
    ----------
    text : str or bytes
        The JSON text.

    Returns
    -------
    object
        The parsed value.

    Raises
    ------
    ValueError
        ``json.JSONDecodeError``, a non-standard constant, or :class:`DuplicateKeyError`
        naming the key.

    Examples
    --------
    >>> from liftedilc.jsonio import strict_loads
    >>> try:
    ...     strict_loads('{"verdict": "monotonic", "verdict": "divergent"}')
    ... except ValueError as exc:
    ...     print(exc)
    the key 'verdict' appears twice in one object (JSON parsers disagree on which value counts)
    """
    return json.loads(text, object_pairs_hook=_unique_keys, parse_constant=_no_constant)


def decode_floats(obj: Any) -> Any:
    """``obj`` with every ``{"__float__": ...}`` object turned back into its float.

    Parameters
    ----------
    obj : object
        Parsed JSON.

    Returns
    -------
    object
        The same structure, tags decoded.

    Raises
    ------
    ValueError
        For a tag holding anything but ``"nan"``, ``"inf"`` or ``"-inf"``, or with other keys.

    Examples
    --------
    >>> from liftedilc.jsonio import decode_floats
    >>> decode_floats({"upper": {"__float__": "inf"}})
    {'upper': inf}
    """
    if isinstance(obj, dict):
        if NONFINITE_KEY in obj:
            value = obj[NONFINITE_KEY]
            if len(obj) != 1 or value not in NONFINITE_VALUES:
                raise ValueError(f"corrupted non-finite float {obj!r}: expected "
                                 f'{{"{NONFINITE_KEY}": "nan" | "inf" | "-inf"}}')
            return float(value)
        return {k: decode_floats(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [decode_floats(v) for v in obj]
    return obj


def roundtrip(obj: Any, *, default: Callable[[Any], Any] | None = None) -> Any:
    """What ``loads(dumps(obj))`` returns: JSON types, non-finite floats kept as floats.

    The in-memory form of what a file will hold (a record compared with one read back).

    Parameters
    ----------
    obj : object
        What :func:`jsonable` accepts.
    default : callable, optional
        As in :func:`jsonable`.

    Returns
    -------
    object
        Plain dicts, lists, strings, numbers (``nan``/``inf`` as floats), bools, ``None``.

    Raises
    ------
    TypeError
        As :func:`jsonable`.

    Examples
    --------
    >>> import numpy as np
    >>> from liftedilc.jsonio import roundtrip
    >>> roundtrip({"upper": np.float64("inf"), "shape": (2, 2)})
    {'upper': inf, 'shape': [2, 2]}
    """
    return decode_floats(jsonable(obj, default=default))


def loads(text: str | bytes) -> Any:
    """Read what :func:`dumps` wrote: strict JSON, non-finite floats decoded.

    Parameters
    ----------
    text : str or bytes
        The JSON text.

    Returns
    -------
    object
        The parsed value.

    Raises
    ------
    ValueError
        As :func:`strict_loads` and :func:`decode_floats`.

    Examples
    --------
    >>> from liftedilc.jsonio import loads
    >>> loads('{"a": [1.5, {"__float__": "-inf"}]}')
    {'a': [1.5, -inf]}
    """
    return decode_floats(strict_loads(text))


__all__ = ["NONFINITE_KEY", "NONFINITE_VALUES", "decode_floats",
           "dumps", "encode_float", "jsonable", "loads", "roundtrip", "strict_loads"]

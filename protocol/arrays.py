"""Numpy arrays as msgpack maps of raw little-endian bytes, checked on the way out and in.

An array travels as ``{"dtype": "<f4", "shape": [R, 31], "data": <bytes>}`` (pyzmq's
``send_array`` idea): the bytes are the C-order buffer, so packing is one copy and unpacking is
zero-copy (a read-only view of the received bytes). Lists of floats were measured 20x slower
(docs/performance.md, Probes behind the design).

Both directions check an array against the dtype and shape the receiver expects (a ``None``
axis may have any length), and check its values: floats finite, bools 0 or 1. This runs for
every array of every message, and numpy's per-call overhead (~2 us here) dwarfs the work for
arrays of a few rows, so the value checks look at the bytes first and call numpy only when the
bytes cannot decide, and the functions are kept flat.

A message's codec reads its arrays through ``ArrayField``: each field's dtype, row size and
value check are worked out once, so a well-formed array costs a few comparisons and one numpy
call; anything else goes to ``pack_array``/``unpack_array``, which word every refusal.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

DTYPES = {code: np.dtype(code) for code in ("<f4", "<i4", "|u1", "|b1")}
"""The dtypes the protocol uses, by their wire code (numpy's ``dtype.str``)."""
MAX_ELEMENTS = 2**31 - 1
"""Bound on the product of an empty array's non-zero dimensions (a non-empty one is bounded by
its data), so that a shape like ``[0, 2**40, 2**40]`` cannot overflow numpy's size arithmetic."""

Shape = tuple[int | None, ...]

_KEYS = frozenset(("dtype", "shape", "data"))
_F4 = DTYPES["<f4"]
_B1 = DTYPES["|b1"]
_BOOL_BYTES = b"\x00\x01"
_SCAN_MAX_BYTES = 4096
"""Up to this size a byte scan is cheaper than one numpy call; above it numpy is (measured)."""


class ArrayError(ValueError):
    """An array that breaks the wire rules; the message starts with the field's name."""


def pack_array(a: Any, name: str, code: str, shape: Shape) -> dict[str, Any]:
    """The wire map of ndarray ``a``, which must have dtype ``code`` (any byte order) and
    ``shape``."""
    dtype = DTYPES[code]
    if not isinstance(a, np.ndarray):
        raise ArrayError(f"{name}: expected a numpy array, got {type(a).__name__}")
    if a.dtype != dtype:
        if a.dtype.newbyteorder("<") != dtype:
            raise ArrayError(f"{name}: expected dtype {code}, got {a.dtype.str}")
        a = a.astype(dtype)  # big-endian: the wire is little-endian
    if a.shape != shape and not _shape_fits(a.shape, shape):
        raise ArrayError(f"{name}: expected shape {_text(shape)}, got {a.shape}")
    data = a.tobytes()  # C order whatever the array's layout
    _check_values(data, dtype, name)
    return {"dtype": code, "shape": a.shape, "data": data}


def unpack_array(obj: Any, name: str, code: str, shape: Shape) -> np.ndarray:
    """The read-only ndarray that wire map ``obj`` holds, which must have dtype ``code`` and
    ``shape``; every part of the map is checked before numpy sees it."""
    if type(obj) is not dict or len(obj) != len(_KEYS):
        raise ArrayError(f"{name}: expected a map with keys {', '.join(sorted(_KEYS))}")
    try:
        got_code, dims, data = obj["dtype"], obj["shape"], obj["data"]
    except KeyError as err:
        raise ArrayError(f"{name}: array key {err.args[0]!r} is missing") from None
    if got_code != code:
        raise ArrayError(f"{name}: expected dtype {code}, got {describe(got_code)}")
    if type(dims) is not list:
        raise ArrayError(f"{name}: shape must be a list, got {describe(dims)}")
    count = 1
    for n in dims:
        if type(n) is not int or n < 0:
            raise ArrayError(f"{name}: shape {describe(dims)} must hold non-negative integers")
        count *= n
    got = tuple(dims)
    if got != shape and not _shape_fits(got, shape):
        raise ArrayError(f"{name}: expected shape {_text(shape)}, got {got}")
    if count == 0 and math.prod(filter(None, dims)) > MAX_ELEMENTS:
        raise ArrayError(f"{name}: shape {got} has more than {MAX_ELEMENTS} elements")
    dtype = DTYPES[code]
    if type(data) is str:
        raise ArrayError(f"{name}.data: a msgpack str where bin is expected (pack with "
                         f"use_bin_type=True)")
    if type(data) is not bytes or len(data) != count * dtype.itemsize:
        size = f"{len(data)} bytes" if type(data) is bytes else type(data).__name__
        raise ArrayError(
            f"{name}: data is {size}, shape {got} of {code} needs {count * dtype.itemsize}"
        )
    _check_values(data, dtype, name)
    return np.ndarray(got, dtype, data)


class ArrayField:
    """One array field of a message: wire dtype ``code``, and ``width`` values per row for a 2-D
    array (0 for a 1-D one; no message has more axes).

    ``unpack`` and ``pack`` accept exactly what ``unpack_array`` and ``pack_array`` accept and
    return the same, in fewer steps: the dtype, row size and value check are worked out once,
    and a well-formed array is recognised by a few comparisons. Anything else goes to those
    functions, so that a refusal is theirs, word for word.
    """

    __slots__ = ("label", "code", "width", "tail", "dtype", "row_bytes", "values_ok")

    def __init__(self, label: str, code: str, width: int = 0) -> None:
        self.label, self.code, self.width = label, code, width
        self.tail = (width,) if width else ()
        self.dtype = DTYPES[code]
        self.row_bytes = self.dtype.itemsize * (width or 1)
        self.values_ok = _VALUES_OK.get(code)

    def shape(self, rows: int | None) -> Shape:
        """The shape this field must have, ``rows`` long (any length if None)."""
        return (rows, *self.tail)

    def unpack(self, obj: Any, rows: int | None = None) -> np.ndarray:
        """The read-only array that wire map ``obj`` holds, ``rows`` long (any length if None).

        A header equal to the expected one can still hide a float or bool dimension (``4.0 ==
        4``, ``True == 1``), so the dimensions' types are tested too.
        """
        if type(obj) is dict and len(obj) == 3:
            try:
                code, dims, data = obj["dtype"], obj["shape"], obj["data"]
            except KeyError:
                code = dims = data = None
            if code == self.code and type(data) is bytes:
                row_bytes, width, check, dtype = self.row_bytes, self.width, self.values_ok, self.dtype
                n = len(data) // row_bytes if rows is None else rows
                if width:
                    ok = dims == [n, width] and type(dims[0]) is int and type(dims[1]) is int
                else:
                    ok = dims == [n] and type(dims[0]) is int
                if ok and len(data) == n * row_bytes and (check is None or check(data)):
                    return np.ndarray((n, width), dtype, data) if width else np.frombuffer(data, dtype)
        return unpack_array(obj, self.label, self.code, self.shape(rows))

    def pack(self, a: Any, rows: int | None = None) -> dict[str, Any]:
        """The wire map of ndarray ``a``, ``rows`` long (any length if None)."""
        if type(a) is np.ndarray and a.dtype is self.dtype:
            shape, width, check = a.shape, self.width, self.values_ok
            n = shape[0] if rows is None and shape else rows
            if shape == ((n, width) if width else (n,)):
                data = a.tobytes()
                if check is None or check(data):
                    return {"dtype": self.code, "shape": shape, "data": data}
        return pack_array(a, self.label, self.code, self.shape(rows))


def _shape_fits(got: tuple[int, ...], want: Shape) -> bool:
    return len(got) == len(want) and all(w in (None, g) for g, w in zip(got, want, strict=True))


def _text(shape: Shape) -> str:
    """A shape as Python prints a tuple, with ``N`` for an axis of any length."""
    dims = ["N" if n is None else str(n) for n in shape]
    return f"({dims[0]},)" if len(dims) == 1 else f"({', '.join(dims)})"


def _check_values(data: bytes, dtype: np.dtype, name: str) -> None:
    """Floats must be finite and bools 0 or 1 (numpy would keep any other byte as 'True')."""
    if dtype is _F4 and not all_finite_f4(data):
        flat = np.frombuffer(data, _F4)
        index = int(np.flatnonzero(~np.isfinite(flat))[0])
        raise ArrayError(f"{name}: value {flat[index]} at flat index {index} is not finite")
    if dtype is _B1 and not bools_ok(data):
        raise ArrayError(f"{name}: bool bytes must be 0 or 1")


def bools_ok(data: bytes) -> bool:
    """Whether every byte of bool ``data`` is 0 or 1."""
    return not data.translate(None, _BOOL_BYTES)


def all_finite_f4(data: bytes, start: int = 0, end: int | None = None) -> bool:
    """Whether the little-endian float32s of ``data[start:end]`` are all finite (a version-2
    frame's float section is checked in place, without slicing it out).

    Only inf, NaN and |x| >= 2**127 have 0x7f or 0xff as their high byte, so when no high byte
    is one of those every value is finite; otherwise numpy decides.
    """
    if end is None:
        end = len(data)
    if end - start <= _SCAN_MAX_BYTES:
        high = data[start + 3:end:4]
        if 0x7F not in high and 0xFF not in high:
            return True
    return bool(np.isfinite(np.frombuffer(data, _F4, (end - start) // 4, start)).all())


_VALUES_OK = {"<f4": all_finite_f4, "|b1": bools_ok}
"""``ArrayField``'s value check by dtype code, the same tests as ``_check_values``; integer
dtypes have none (every byte pattern is a value; ranges are the message's business)."""


def describe(value: Any) -> str:
    """A bad value for an error detail, e.g. ``str '7'``; cut short, as a hostile value may be
    megabytes long."""
    kind = type(value).__name__
    if isinstance(value, str | bytes):
        return f"{kind} {value[:40]!r}"
    if isinstance(value, list) and all(isinstance(n, int | float) for n in value[:8]):
        return f"{kind} {value[:8]!r}"
    if isinstance(value, int | float | type(None)):
        return f"{kind} {value!r}"
    return kind

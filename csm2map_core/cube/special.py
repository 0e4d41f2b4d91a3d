"""ISIS special pixels: the stored codes of each pixel type and their classification.

ISIS reserves a few stored values of every pixel type for "special" pixels (no data,
saturation). Reading turns stored values into ``(values, special)``: ``values`` is
float32 with NaN at special pixels and ``Base + Multiplier * stored`` elsewhere,
``special`` a uint8 class array (``VALID`` = 0, then ``NULL``, ``LRS``, ``LIS``, ``HIS``,
``HRS``). Writing does the reverse, rounding and saturating like ISIS's cube writer.

The codes and valid ranges are those of ISIS ``SpecialPixel.h`` (docs/conventions.md,
"Special pixels"); the read and write rules follow ISIS ``CubeIoHandler``:

- UnsignedByte: 0 is Null (Lrs and Lis share it), 255 is Hrs (His shares it).
- SignedWord: -32768 Null, -32767 Lrs, -32766 Lis, -32765 His, -32764 Hrs; any other
  stored value below -32752 reads as Lrs.
- UnsignedWord: 0 Null, 1 Lrs, 2 Lis, 65534 His, 65535 Hrs; other values above
  65522 read as Hrs.
- Real: bit patterns 0xFF7FFFFB..0xFF7FFFFF (Null, Lrs, Lis, His, Hrs), compared as
  bits; anything else below the valid minimum (and NaN) reads as Lrs, +inf as Hrs.
- ISIS never applies Base/Multiplier to special values, and it ignores them when it
  reads Real pixels (it scales only the integer types); we do the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "VALID",
    "NULL",
    "LRS",
    "LIS",
    "HIS",
    "HRS",
    "CLASS_NAMES",
    "PixelType",
    "PIXEL_TYPES",
    "pixel_type_info",
    "code_table",
    "classify",
    "decode",
    "encode",
    "stored_as",
    "saturation_values",
]

VALID = 0
NULL = 1
LRS = 2
LIS = 3
HIS = 4
HRS = 5

#: Names as ISIS prints them, by class.
CLASS_NAMES = {VALID: "Valid", NULL: "Null", LRS: "Lrs", LIS: "Lis", HIS: "His", HRS: "Hrs"}

# Real special pixels as IEEE bit patterns (SpecialPixel.h); compare bits, not floats.
_REAL_VALID_MIN_BITS = 0xFF7FFFFA
_REAL_BITS = {NULL: 0xFF7FFFFB, LRS: 0xFF7FFFFC, LIS: 0xFF7FFFFD, HIS: 0xFF7FFFFE,
              HRS: 0xFF7FFFFF}
_REAL_VALID_MIN = float(np.array(_REAL_VALID_MIN_BITS, dtype=np.uint32).view(np.float32))
_FLT_MAX = float(np.finfo(np.float32).max)


@dataclass(frozen=True)
class PixelType:
    """One ISIS pixel type: numpy kind, valid stored range and special codes."""

    name: str
    dtype: str  # numpy type code without byte order ("u1", "i2", "u2", "f4")
    valid_min: float
    valid_max: float
    codes: dict[int, int]  # class -> stored value (for Real: the uint32 bit pattern)

    @property
    def size(self) -> int:
        """Bytes per stored pixel."""
        return np.dtype(self.dtype).itemsize

    def numpy_dtype(self, byte_order: str = "Lsb") -> np.dtype:
        """The numpy dtype of stored pixels for an ISIS ByteOrder ('Lsb' or 'Msb')."""
        return np.dtype(("<" if byte_order == "Lsb" else ">") + self.dtype)


PIXEL_TYPES: dict[str, PixelType] = {
    "UnsignedByte": PixelType("UnsignedByte", "u1", 1, 254,
                              {NULL: 0, LRS: 0, LIS: 0, HIS: 255, HRS: 255}),
    "SignedWord": PixelType("SignedWord", "i2", -32752, 32767,
                            {NULL: -32768, LRS: -32767, LIS: -32766, HIS: -32765,
                             HRS: -32764}),
    "UnsignedWord": PixelType("UnsignedWord", "u2", 3, 65522,
                              {NULL: 0, LRS: 1, LIS: 2, HIS: 65534, HRS: 65535}),
    "Real": PixelType("Real", "f4", _REAL_VALID_MIN, _FLT_MAX, dict(_REAL_BITS)),
}


def pixel_type_info(name: str) -> PixelType:
    """The :class:`PixelType` for an ISIS ``Type`` keyword value; KeyError if unknown."""
    return PIXEL_TYPES[name]


def code_table(pixel_type: str) -> tuple[np.ndarray, np.ndarray]:
    """``(codes, classes)`` of the named special values of ``pixel_type``, first match
    wins (UnsignedByte's 0 is Null, its 255 Hrs). Real codes are uint32 bit patterns."""
    info = PIXEL_TYPES[pixel_type]
    pairs: dict[int, int] = {}
    for c in (NULL, HRS, LRS, LIS, HIS):  # Null and Hrs first: they win shared codes
        pairs.setdefault(info.codes[c], c)
    return np.array(list(pairs), np.int64), np.array(list(pairs.values()), np.uint8)


def classify(raw: np.ndarray, pixel_type: str) -> np.ndarray:
    """Special-pixel class (uint8, 0 = valid) of every stored value in ``raw``.

    ``raw`` holds stored values of ``pixel_type`` in any byte order. The rule: a value
    in [valid_min, valid_max] is valid; any other is Hrs above the range and Lrs
    otherwise (NaN included), unless it is one of the named codes of
    :func:`code_table` (compared as bits for Real). One pass finds the candidates;
    only those (usually few) are told apart.
    """
    info = PIXEL_TYPES[pixel_type]
    native = raw.astype(raw.dtype.newbyteorder("="), copy=False)
    cls = np.zeros(raw.shape, dtype=np.uint8)
    with np.errstate(invalid="ignore"):
        candidate = ~(native >= info.valid_min) | (native > info.valid_max)
    idx = np.flatnonzero(candidate)
    if idx.size:
        vals = native.reshape(-1)[idx]
        sub = np.where(vals > info.valid_max, HRS, LRS).astype(np.uint8)
        keys = vals.view(np.uint32) if pixel_type == "Real" else vals
        codes, classes = code_table(pixel_type)
        for code, c in zip(codes[::-1], classes[::-1], strict=True):
            sub[keys == code] = c
        cls.reshape(-1)[idx] = sub
    return cls


def decode(raw: np.ndarray, pixel_type: str, base: float = 0.0,
           multiplier: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Stored values -> ``(values, special)``.

    ``values`` is float32: ``base + multiplier * stored`` for the integer types, the
    stored value itself for Real (as ISIS), NaN at special pixels. ``special`` is the
    uint8 class array of :func:`classify`.
    """
    special = classify(raw, pixel_type)
    if pixel_type == "Real":
        values = raw.astype(np.float32)  # always a copy in native order
    else:
        values = (raw.astype(np.float64) * multiplier + base).astype(np.float32)
    values[special != VALID] = np.nan
    return values, special


def _round_half_away(x: np.ndarray) -> np.ndarray:
    # C round(): halves go away from zero (numpy's rint goes to even).
    return np.where(x >= 0, np.floor(x + 0.5), np.ceil(x - 0.5))


def encode(values: np.ndarray, pixel_type: str, special: np.ndarray | None = None,
           base: float = 0.0, multiplier: float = 1.0) -> np.ndarray:
    """Pixel values (and optional classes) -> stored values of ``pixel_type``.

    Classes in ``special`` win; NaN without a class becomes Null. Valid values are
    turned into stored units ``(v - base) / multiplier``; integer types round to
    nearest and saturate like ISIS (below the valid range -> Lrs, above -> Hrs; for
    UnsignedByte that is < 0.5 -> 0 and > 254.5 -> 255). Real stores ``float32(v)``
    and ignores ``base``/``multiplier``, mirroring :func:`decode` (ISIS Real cubes
    carry 0 and 1). Returns a native-order array of the stored numpy type.
    """
    info = PIXEL_TYPES[pixel_type]
    v = np.asarray(values)
    if v.dtype not in (np.float32, np.float64):
        v = v.astype(np.float64)
    cls = np.zeros(v.shape, dtype=np.uint8) if special is None else np.asarray(special)
    if cls.shape != v.shape:
        raise ValueError(f"special has shape {cls.shape}, values {v.shape}")
    cls = np.where((cls == VALID) & np.isnan(v), NULL, cls).astype(np.uint8)
    valid = cls == VALID
    if pixel_type == "Real":
        with np.errstate(invalid="ignore", over="ignore"):
            out = v.astype(np.float32)
            ok = valid & (v >= info.valid_min) & (v <= info.valid_max)
        if not ok.all():  # only the special pixels get their bit patterns
            idx = np.flatnonzero(~ok)
            sub_v = v.reshape(-1)[idx]
            sub = cls.reshape(-1)[idx]
            sub = np.where(sub != VALID, sub, np.where(sub_v < info.valid_min, LRS, HRS))
            codes = np.array([0] + [_REAL_BITS[c] for c in (NULL, LRS, LIS, HIS, HRS)],
                             dtype=np.uint32)
            out.reshape(-1).view(np.uint32)[idx] = codes[sub]
        return out
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        x = np.where(valid, (v - base) / multiplier, 0.0)
    low = valid & ~(x >= info.valid_min - 0.5)
    high = valid & (x > info.valid_max + 0.5)
    r = _round_half_away(np.where(valid & ~low & ~high, x, info.valid_min))
    # a value that rounds past the valid range saturates (254.5 -> 255 -> Hrs, as ISIS)
    low |= valid & (r < info.valid_min)
    high |= valid & (r > info.valid_max)
    out = np.clip(r, info.valid_min, info.valid_max).astype(info.dtype)
    cls = np.where(low, LRS, np.where(high, HRS, cls)).astype(np.uint8)
    idx = np.flatnonzero(cls)
    if idx.size:
        codes = np.array([0] + [info.codes[c] for c in (NULL, LRS, LIS, HIS, HRS)],
                         dtype=info.dtype)
        out.reshape(-1)[idx] = codes[cls.reshape(-1)[idx]]
    return out


def stored_as(values: np.ndarray, pixel_type: str, special: np.ndarray | None = None,
              base: float = 0.0, multiplier: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """``(values, special)`` as a cube of ``pixel_type`` would store and read back these
    values: :func:`encode` (ISIS's rounding and saturation) then :func:`decode`."""
    return decode(encode(values, pixel_type, special, base, multiplier), pixel_type, base,
                  multiplier)


def saturation_values(pixel_type: str, base: float = 0.0,
                      multiplier: float = 1.0) -> tuple[float, float] | None:
    """The (low, high) DN that ISIS's Lrs/Lis and His/Hrs stand for as data.

    The stored type's extremes scaled by Base/Multiplier: (0, 255) for UnsignedByte,
    (-32768, 32767) SignedWord, (0, 65535) UnsignedWord; ``None`` for Real (no finite
    extreme means anything there).
    """
    info = PIXEL_TYPES.get(pixel_type)
    if info is None or info.dtype.startswith("f"):
        return None
    ii = np.iinfo(info.dtype)
    ends = sorted((base + multiplier * float(ii.min), base + multiplier * float(ii.max)))
    return ends[0], ends[1]

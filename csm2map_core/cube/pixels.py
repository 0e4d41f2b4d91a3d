"""Stored pixels of a cube window -> ``(values, special)`` in one pass over the tiles.

:func:`special.decode` states the rules in numpy; on a tiled cube it costs two copies
of the tile rows (the gather, then the window) and about ten passes over the result.
:func:`decode_window` reads every stored value once, straight from the memory map's
tiles, and writes its float32 value and class, by the same rules and with
the same code table (tests hold the two equal for every pixel type). Byte-swapped
cubes (numba reads native order only) and ``NUMBA_DISABLE_JIT`` keep the numpy path
(:func:`fused_decode_available`).
"""

from __future__ import annotations

import math

import numpy as np

from ..jit import jit_disabled, ngjit
from . import special as sp

__all__ = ["decode_window", "fused_decode_available"]

_VALID = sp.VALID
_LRS = sp.LRS
_HRS = sp.HRS


@ngjit
def _decode_tiles(tiles, keys, l0, s0, lo, hi, codes, classes, scaled, base, mult,
                  out_v, out_c):
    """Window pixel (i, j) is full-grid pixel (l0 + i, s0 + j) of ``tiles`` (rows of
    tiles, columns of tiles, tile lines, tile samples); ``keys`` is the same storage
    as the integers the codes are (Real: its uint32 bits)."""
    tl, ts = tiles.shape[2], tiles.shape[3]
    nl, ns = out_v.shape
    for i in range(nl):
        tr, ir = divmod(l0 + i, tl)
        j = 0
        while j < ns:
            tc, js = divmod(s0 + j, ts)
            n = min(ts - js, ns - j)
            for k in range(n):
                x = tiles[tr, tc, ir, js + k]
                if x >= lo and x <= hi:
                    out_v[i, j + k] = base + mult * np.float64(x) if scaled else x
                    out_c[i, j + k] = _VALID
                    continue
                c = _HRS if x > hi else _LRS
                key = keys[tr, tc, ir, js + k]
                for m in range(codes.size):
                    if key == codes[m]:
                        c = classes[m]
                        break
                out_v[i, j + k] = math.nan
                out_c[i, j + k] = c
            j += n


def fused_decode_available(dtype: np.dtype) -> bool:
    """True when :func:`decode_window` can read stored values of ``dtype``."""
    return dtype.isnative and not jit_disabled()


def decode_window(tiles: np.ndarray, lines: tuple[int, int], samples: tuple[int, int],
                  pixel_type: str, base: float = 0.0, multiplier: float = 1.0
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(values, special)`` of full-grid lines [l0, l1) x samples [s0, s1) of ``tiles``.

    ``tiles`` is 4-D (tile rows, tile columns, tile lines, tile samples) of stored
    values, lines and samples counted from the origin of tile [0, 0]; a band-sequential
    band is one tile (``band[None, None]``). Pass a whole band's memory map, not the
    tiles of the window: only the window's pages are read, and a contiguous array of
    one type per pixel type is one compiled kernel for every window. Native byte order
    only (see :func:`fused_decode_available`).
    """
    (l0, l1), (s0, s1) = lines, samples
    info = sp.pixel_type_info(pixel_type)
    codes, classes = sp.code_table(pixel_type)
    real = pixel_type == "Real"
    keys = tiles.view(np.uint32) if real else tiles
    out_v = np.empty((l1 - l0, s1 - s0), np.float32)
    out_c = np.empty((l1 - l0, s1 - s0), np.uint8)
    _decode_tiles(np.asarray(tiles), np.asarray(keys), l0, s0, info.valid_min, info.valid_max,
                  codes, classes, not real, float(base), float(multiplier), out_v, out_c)
    return out_v, out_c

"""ISIS-identical resampling: nearest, bilinear and cubic convolution, fused with the
interpolation of a coarse coordinate grid.

Conventions
-----------
Coordinates are CSM image coordinates (line, sample) in pixels: (0, 0) is the outer
corner of the first pixel, the pixel of array index i has its centre at i + 0.5, and the
ISIS coordinate is CSM + 0.5. A point is inside the image when 0 <= line <= lines and
0 <= sample <= samples (ISIS [0.5, N + 0.5]); outside points and NaN coordinates give
Null.

The rules are those of ISIS's ``Interpolator`` read through a ``Portal`` (docs/conventions.md,
"Interpolation"):
on the ISIS coordinate x the window starts at floor(x - hot), hot = -0.5 (nearest), 0
(bilinear), 1 (cubic), and the fraction is x - floor(x). Cubic convolution is Keys with
a = -1. If any of its 16 inputs is special it falls back to bilinear on the central 4;
if any of those is special, bilinear returns the nearest of the 4 (which may itself be
special: the output then carries that special class). Reads outside the image are Null,
so border pixels come out bilinear or nearest.

Pixel classes (``special`` arrays, uint8) are those of :mod:`csm2map_core.cube.special`:
0 valid, 1 Null, 2 Lrs, 3 Lis, 4 His, 5 Hrs. Values are float32 with NaN wherever the
class is not 0.

Coarse grids
------------
:func:`resample_coarse` takes CSM coordinates at the centres of output pixels (row, col)
= (j * step, i * step) in node arrays of shape (ny, nx), ny >= ceil((h - 1) / step) + 1
and >= 2 (nx likewise); between nodes the coordinates are bilinear in the output pixel
index, evaluated without ever building full-size coordinate arrays. Cell (j, i) spans the
output rows and columns given by :func:`cell_extent`: rows [j * step, (j + 1) * step)
clipped to the output, except that the last cell row (j = ny - 2) runs to the last output
row (one extra row when the output ends exactly on the last node row); columns likewise.
A cell may instead take exact per-pixel coordinates from flat "dense" arrays: see
:func:`dense_layout` for the layout.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable

import numpy as np

from .cube.special import NULL, VALID
from .errors import GridError, OptionError
from .jit import await_compiled_elsewhere, ngjit_inline, ngjit_kernel

__all__ = [
    "METHODS",
    "OUTSIDE_CELL",
    "method_code",
    "method_tag",
    "interpolate",
    "resample_coarse",
    "cell_extent",
    "dense_layout",
    "source_window",
]

log = logging.getLogger(__name__)

# module-level constants, as numba freezes globals at compile time
_VALID = VALID
_NULL = NULL
#: A kernel's mark for a pixel its fast path left to :func:`_sample_point` (no class).
_TODO = 255
#: ``cell_dense`` of a coarse cell no pixel of which lies inside the image: all Null.
OUTSIDE_CELL = -2

NEAREST, BILINEAR, CUBIC = 0, 1, 2

#: Accepted method names (case-insensitive) -> kernel code. cam2map's INTERP values and
#: the seed's ``-i`` values are both accepted.
METHODS: dict[str, int] = {
    "nearest": NEAREST,
    "nearestneighbor": NEAREST,
    "bilinear": BILINEAR,
    "cubic": CUBIC,
    "cubicconvolution": CUBIC,
    "bicubic": CUBIC,
}


def method_code(method: str | int) -> int:
    """The kernel code of an interpolation method name (see :data:`METHODS`)."""
    if isinstance(method, (int, np.integer)) and int(method) in (NEAREST, BILINEAR, CUBIC):
        return int(method)
    key = str(method).strip().lower().replace("_", "").replace("-", "")
    if key not in METHODS:
        raise OptionError(
            f"interpolation method {method!r} is unknown; use nearest, bilinear or "
            "cubicconvolution"
        )
    return METHODS[key]


def method_tag(method: str | int) -> tuple[int, ...]:
    """The ``method`` argument the kernels get: a tuple one longer than the method's
    code. Numba knows a tuple's length when it compiles, so each kernel compiles one
    specialisation per method holding that method's code alone (numba prunes branches
    on ``len(method)`` before it inlines). An int code compiled all three into every
    kernel: the cubic coarse-grid and points kernels took 3.2-3.4 s of CPU to compile,
    2.4-3.0 s now (4 runs each, measured), on a cold job's critical path."""
    return (0,) * (method_code(method) + 1)


#: ``len(method_tag(...))`` of each method: what the kernels test
_NEAREST_TAG, _BILINEAR_TAG, _CUBIC_TAG = NEAREST + 1, BILINEAR + 1, CUBIC + 1
#: A DEM's radii are read bilinearly, as ISIS's DEM shape model reads them
_DEM_METHOD = method_tag(BILINEAR)


# ---------------------------------------------------------------------------------------
# Kernels. Indices named i/j are 0-based full-image (line/sample) indices; the window
# array starts at full index (ol, os_). A read outside the full image is Null (as an ISIS
# Portal returns); a read inside the image but outside the window is a caller error and
# is reported through the ``miss`` flag.


# The slow path's helpers are kernels of their own, called: numba's inlining of them at
# each of _sample_point's call sites took most of its compile time (1.8 s).
@ngjit_kernel
def _read(img, cls, i, j, lines, samples, ol, os_):
    if i < 0 or j < 0 or i >= lines or j >= samples:
        return np.nan, _NULL, False
    li = i - ol
    lj = j - os_
    if li < 0 or lj < 0 or li >= img.shape[0] or lj >= img.shape[1]:
        return np.nan, _NULL, True
    c = cls[li, lj]
    if c != _VALID:
        return np.nan, c, False
    return np.float64(img[li, lj]), _VALID, False


@ngjit_inline
def _bilinear_taps(img, li, lj, a, b):
    # the four pixels from window index (li, lj) >= 0, fractions a (samples) and b
    # (lines); unsigned indices as in _cubic_taps
    one = np.uint64(1)
    i0 = np.uint64(li)
    j0 = np.uint64(lj)
    i1 = i0 + one
    j1 = j0 + one
    return ((1.0 - a) * (1.0 - b) * img[i0, j0] + a * (1.0 - b) * img[i0, j1]
            + (1.0 - a) * b * img[i1, j0] + a * b * img[i1, j1])


@ngjit_inline
def _cubic_taps(img, li, lj, a, b):
    # the 16 pixels from window index (li, lj) >= 0: Keys a = -1 weights, grouped as ISIS
    # evaluates them. Unsigned indices: numba then adds no negative-index wraparound
    # to each of the 16 reads.
    aa = a * a
    bb = b * b
    wx0 = -a * (1.0 - a) * (1.0 - a)
    wx1 = 1.0 - 2.0 * aa + aa * a
    wx2 = a * (1.0 + a - aa)
    wx3 = aa * (1.0 - a)
    wy0 = -b * (1.0 - b) * (1.0 - b)
    wy1 = 1.0 - 2.0 * bb + bb * b
    wy2 = b * (1.0 + b - bb)
    wy3 = bb * (b - 1.0)
    one = np.uint64(1)
    i0 = np.uint64(li)
    i1, i2, i3 = i0 + one, i0 + one + one, i0 + one + one + one
    j0 = np.uint64(lj)
    j1, j2, j3 = j0 + one, j0 + one + one, j0 + one + one + one
    r0 = wx0 * img[i0, j0] + wx1 * img[i0, j1] + wx2 * img[i0, j2] - wx3 * img[i0, j3]
    r1 = wx0 * img[i1, j0] + wx1 * img[i1, j1] + wx2 * img[i1, j2] - wx3 * img[i1, j3]
    r2 = wx0 * img[i2, j0] + wx1 * img[i2, j1] + wx2 * img[i2, j2] - wx3 * img[i2, j3]
    r3 = wx0 * img[i3, j0] + wx1 * img[i3, j1] + wx2 * img[i3, j2] - wx3 * img[i3, j3]
    return wy0 * r0 + wy1 * r1 + wy2 * r2 + wy3 * r3


@ngjit_kernel
def _all_valid(cls, li, lj):
    # the 4 x 4 classes from window index (li, lj)
    for r in range(4):
        for c in range(4):
            if cls[li + r, lj + c] != _VALID:
                return False
    return True


@ngjit_kernel
def _sample_point(img, cls, line, sample, lines, samples, ol, os_, method):
    """One output pixel from CSM (line, sample), by all of ISIS's rules: (value, class,
    miss); ``method`` a :func:`method_tag`, on whose length numba prunes the other
    methods' branches. One function, called for the pixels the fast path leaves (edges,
    special pixels), so that its reads are inlined once for both kernels."""
    if not (line >= 0.0 and line <= lines and sample >= 0.0 and sample <= samples):
        return np.nan, _NULL, False
    y = line + 0.5
    x = sample + 0.5
    bilinear = len(method) == _BILINEAR_TAG
    if len(method) == _CUBIC_TAG:
        fy = math.floor(y)
        fx = math.floor(x)
        # ISIS window start floor(x - 1) (1-based) -> index floor(x) - 2
        i0 = int(fy) - 2
        j0 = int(fx) - 2
        li = i0 - ol
        lj = j0 - os_
        if li >= 0 and lj >= 0 and li + 4 <= img.shape[0] and lj + 4 <= img.shape[1]:
            v = _cubic_taps(img, li, lj, x - fx, y - fy)
            if v == v:
                return v, _VALID, False
            if _all_valid(cls, li, lj):
                # NaN in pixels classed valid: data, not a special pixel
                return v, _NULL, False
        else:
            # the reads in ISIS's order: the first miss or special pixel decides
            for k in range(16):
                _, cc, m = _read(img, cls, i0 + k // 4, j0 + k % 4, lines, samples, ol, os_)
                if m:
                    return np.nan, _NULL, True
                if cc != _VALID:
                    break
            else:
                # not reached: a read beyond the array is a miss or outside the image (Null)
                return np.nan, _NULL, True
        bilinear = True  # a special pixel among the 16: bilinear on the central 4
    if bilinear:
        fy = math.floor(y)
        fx = math.floor(x)
        b = y - fy
        a = x - fx
        i0 = int(fy) - 1
        j0 = int(fx) - 1
        li = i0 - ol
        lj = j0 - os_
        if li >= 0 and lj >= 0 and li + 2 <= img.shape[0] and lj + 2 <= img.shape[1]:
            v = _bilinear_taps(img, li, lj, a, b)
            if v == v:
                return v, _VALID, False
        miss = False
        special = False
        for k in range(4):
            _, c, m = _read(img, cls, i0 + k // 2, j0 + k % 2, lines, samples, ol, os_)
            miss = miss or m
            special = special or c != _VALID
        if miss:
            return np.nan, _NULL, True
        if special:
            # ISIS: the nearest of the four, picked by rounding the fractions
            return _read(img, cls, i0 + int(b + 0.5), j0 + int(a + 0.5), lines, samples, ol,
                         os_)
        # four valid reads lie in the window
        v = _bilinear_taps(img, li, lj, a, b)
        if v != v:
            # NaN in pixels classed valid: data, not a special pixel
            return v, _NULL, False
        return v, _VALID, False
    # ISIS: window start floor(x + 0.5) (1-based) -> index floor(x + 0.5) - 1
    return _read(img, cls, int(math.floor(y + 0.5)) - 1, int(math.floor(x + 0.5)) - 1, lines,
                 samples, ol, os_)


# The common case of _sample_point, per method, inlined into the kernels: a point inside
# the image whose whole neighbourhood is in the window and holds data (special pixels
# are NaN, so a number means none was read). NaN otherwise: the kernel then calls
# _sample_point. Three functions, not one with a method argument: numba prunes a
# kernel's branches on its tag before it inlines, so each specialisation inlines the
# one it runs (a shared one compiled all three into each). Their window arithmetic is
# written out in each: a shared helper returning (li, lj, a, b) or a sentinel made
# the cubic and bilinear kernels 1.8x and 2.3x slower (benchmarks/bench_resample.py,
# 2 pairs, measured).
@ngjit_inline
def _fast_nearest(img, line, sample, lines, samples, ol, os_):
    if not (line >= 0.0 and line <= lines and sample >= 0.0 and sample <= samples):
        return np.nan
    li = int(math.floor(line + 0.5 + 0.5)) - 1 - ol
    lj = int(math.floor(sample + 0.5 + 0.5)) - 1 - os_
    if li >= 0 and lj >= 0 and li < img.shape[0] and lj < img.shape[1]:
        return np.float64(img[li, lj])
    return np.nan


@ngjit_inline
def _fast_bilinear(img, line, sample, lines, samples, ol, os_):
    if not (line >= 0.0 and line <= lines and sample >= 0.0 and sample <= samples):
        return np.nan
    y = line + 0.5
    x = sample + 0.5
    fy = math.floor(y)
    fx = math.floor(x)
    # the 2 x 2 window from floor(x) - 1
    li = int(fy) - 1 - ol
    lj = int(fx) - 1 - os_
    if li < 0 or lj < 0 or li + 2 > img.shape[0] or lj + 2 > img.shape[1]:
        return np.nan
    return _bilinear_taps(img, li, lj, x - fx, y - fy)


@ngjit_inline
def _fast_cubic(img, line, sample, lines, samples, ol, os_):
    if not (line >= 0.0 and line <= lines and sample >= 0.0 and sample <= samples):
        return np.nan
    y = line + 0.5
    x = sample + 0.5
    fy = math.floor(y)
    fx = math.floor(x)
    # the 4 x 4 window from floor(x) - 2
    li = int(fy) - 2 - ol
    lj = int(fx) - 2 - os_
    if li < 0 or lj < 0 or li + 4 > img.shape[0] or lj + 4 > img.shape[1]:
        return np.nan
    return _cubic_taps(img, li, lj, x - fx, y - fy)


@ngjit_inline
def _nearest_run(img, c0, c1, col_frac, l0, l1, s0, s1, ol, os_, ov, oc, todo_line,
                 todo_sample):
    """Nearest neighbour at pixels [c0, c1) of a row in a bilinear cell all of whose
    points lie inside the image and the window (:func:`_inside_run`): what
    :func:`_fast_nearest` and :func:`_fast_class` give, with the same arithmetic, less
    their per-pixel checks (a fifth of the nearest kernel's time, measured). Returns how
    many pixels it left to :func:`_sample_point` (class :data:`_TODO`: a special
    pixel)."""
    todo = 0
    for c in range(c0, c1):
        s = col_frac[c]
        q = 1.0 - s
        ln = q * l0 + s * l1
        sm = q * s0 + s * s1
        v = np.float64(img[int(math.floor(ln + 0.5 + 0.5)) - 1 - ol,
                           int(math.floor(sm + 0.5 + 0.5)) - 1 - os_])
        ov[c] = v
        if v == v:
            oc[c] = _VALID
        else:
            oc[c] = _TODO
            todo_line[c] = ln
            todo_sample[c] = sm
            todo += 1
    return todo


@ngjit_inline
def _inside_run(a, b, n, o, size):
    """Whether every coordinate between ``a`` and ``b`` lies in the image [0, n] with its
    nearest pixel in a window of ``size`` pixels from index ``o``: both ends do, with a
    pixel to spare (far more than the rounding of the bilinear form between them).
    False when either is NaN (each end is tested: ``min`` would drop a NaN)."""
    return _inside_end(a, n, o, size) and _inside_end(b, n, o, size)


@ngjit_inline
def _inside_end(x, n, o, size):
    return (x - 1.0 >= 0.0 and x + 1.0 <= n and int(math.floor(x)) - 1 - o >= 0
            and int(math.floor(x + 2.0)) - 1 - o < size)


@ngjit_inline
def _fast_class(v, line, sample, lines, samples):
    """The class of a fast-path result (:func:`_fast_cubic`, ...): valid, Null outside the image (as
    :func:`_sample_point` says too), or :data:`_TODO` (:func:`_sample_point` decides)."""
    if v == v:
        return _VALID
    if line >= 0.0 and line <= lines and sample >= 0.0 and sample <= samples:
        return _TODO
    return _NULL


@ngjit_kernel
def _points_kernel(img, cls, line, sample, lines, samples, ol, os_, method, out_v, out_c):
    misses = 0
    for p in range(line.shape[0]):
        if len(method) == _CUBIC_TAG:
            v = _fast_cubic(img, line[p], sample[p], lines, samples, ol, os_)
        elif len(method) == _BILINEAR_TAG:
            v = _fast_bilinear(img, line[p], sample[p], lines, samples, ol, os_)
        else:
            v = _fast_nearest(img, line[p], sample[p], lines, samples, ol, os_)
        c = _fast_class(v, line[p], sample[p], lines, samples)
        if c != _TODO:
            out_v[p] = v
            out_c[p] = c
            continue
        v, c, m = _sample_point(img, cls, line[p], sample[p], lines, samples, ol, os_, method)
        out_v[p] = v
        out_c[p] = c
        if m:
            misses += 1
    return misses


@ngjit_inline
def _height_row(layers, row_terms, offsets, col_frac, step, nx, w, row_t):
    """``row_t[c]``: for the row's pixels in bilinear cells, their DEM radius less r0
    (warp.coarse_grid.HeightLayers; ``row_terms``: the node terms at this row)."""
    dem, dem_cls, r0 = layers[1], layers[2], layers[3]
    lines, samples = dem.shape
    for jc in range(nx - 1):
        if offsets[jc] != -1:  # exact coordinates, or outside the image
            continue
        c0 = jc * step
        c1 = w if jc == nx - 2 else min(c0 + step, w)
        for c in range(c0, c1):
            s = col_frac[c]
            q = 1.0 - s
            dl = q * row_terms[4, jc] + s * row_terms[4, jc + 1]
            ds = q * row_terms[5, jc] + s * row_terms[5, jc + 1]
            r = _fast_bilinear(dem, dl, ds, lines, samples, 0, 0)
            if r != r:  # a special DEM pixel or its edge: by all of ISIS's rules
                r, rc, _ = _sample_point(dem, dem_cls, dl, ds, lines, samples, 0, 0, _DEM_METHOD)
                if rc != _VALID:
                    r = np.nan
            row_t[c] = np.float64(np.float32(r)) - r0  # float32, as the DEM shape gives it


@ngjit_kernel
def _coarse_kernel(img, cls, node_line, node_sample, step, h, w, cell_dense, dense_line,
                   dense_sample, lines, samples, ol, os_, method, layers, out_v, out_c):
    ny, nx = node_line.shape
    # per-column fraction within its cell, computed once
    col_frac = np.empty(w, np.float64)
    for c in range(w):
        jc = min(c // step, nx - 2)
        col_frac[c] = (c - jc * step) / step
    row_line = np.empty(nx, np.float64)
    row_sample = np.empty(nx, np.float64)
    # the coordinates of the pixels left to the second pass, as the first pass had them
    todo_line = np.empty(w, np.float64)
    todo_sample = np.empty(w, np.float64)
    # ``layers``: () or a DEM's height terms; len() is known when numba compiles, so
    # the plain grid's code has none of this
    if len(layers):
        row_terms = np.empty((layers[0].shape[0], nx), np.float64)
        row_t = np.empty(w, np.float64)
    misses = 0
    for r in range(h):
        jr = min(r // step, ny - 2)
        t = (r - jr * step) / step
        u = 1.0 - t
        # node columns interpolated to this row: the row stage of the bilinear form
        for k in range(nx):
            row_line[k] = u * node_line[jr, k] + t * node_line[jr + 1, k]
            row_sample[k] = u * node_sample[jr, k] + t * node_sample[jr + 1, k]
        if len(layers):
            terms = layers[0]
            for m in range(terms.shape[0]):
                for k in range(nx):
                    row_terms[m, k] = u * terms[m, jr, k] + t * terms[m, jr + 1, k]
            _height_row(layers, row_terms, cell_dense[jr], col_frac, step, nx, w, row_t)
        dr = r - jr * step
        ov = out_v[r]
        oc = out_c[r]
        offsets = cell_dense[jr]
        todo = 0
        # Cell by cell, the common case only: the rest of the row waits for the second
        # pass, so that this loop keeps its registers (no call, no special classes).
        for jc in range(nx - 1):
            c0 = jc * step
            c1 = w if jc == nx - 2 else min(c0 + step, w)
            off = offsets[jc]
            if off == OUTSIDE_CELL:
                for c in range(c0, c1):
                    ov[c] = np.nan
                    oc[c] = _NULL
                continue
            if (len(method) == _NEAREST_TAG and off == -1 and not len(layers)
                    and _inside_run(row_line[jc], row_line[jc + 1], lines, ol, img.shape[0])
                    and _inside_run(row_sample[jc], row_sample[jc + 1], samples, os_,
                                    img.shape[1])):
                todo += _nearest_run(img, c0, c1, col_frac, row_line[jc], row_line[jc + 1],
                                     row_sample[jc], row_sample[jc + 1], ol, os_, ov, oc,
                                     todo_line, todo_sample)
                continue
            for c in range(c0, c1):
                if off >= 0:
                    idx = off + dr * (c1 - c0) + (c - c0)
                    ln = dense_line[idx]
                    sm = dense_sample[idx]
                else:
                    s = col_frac[c]
                    q = 1.0 - s
                    ln = q * row_line[jc] + s * row_line[jc + 1]
                    sm = q * row_sample[jc] + s * row_sample[jc + 1]
                    if len(layers):
                        # the height terms at the pixel's DEM radius
                        ht = row_t[c]
                        ln += ht * (q * row_terms[0, jc] + s * row_terms[0, jc + 1]
                                    + ht * (q * row_terms[1, jc] + s * row_terms[1, jc + 1]))
                        sm += ht * (q * row_terms[2, jc] + s * row_terms[2, jc + 1]
                                    + ht * (q * row_terms[3, jc] + s * row_terms[3, jc + 1]))
                if len(method) == _CUBIC_TAG:
                    v = _fast_cubic(img, ln, sm, lines, samples, ol, os_)
                elif len(method) == _BILINEAR_TAG:
                    v = _fast_bilinear(img, ln, sm, lines, samples, ol, os_)
                else:
                    v = _fast_nearest(img, ln, sm, lines, samples, ol, os_)
                cc = _fast_class(v, ln, sm, lines, samples)
                ov[c] = v
                oc[c] = cc
                if cc == _TODO:
                    todo_line[c] = ln
                    todo_sample[c] = sm
                    todo += 1
        if todo == 0:
            continue
        for c in range(w):
            if oc[c] == _TODO:
                v, cc, m = _sample_point(img, cls, todo_line[c], todo_sample[c], lines,
                                         samples, ol, os_, method)
                ov[c] = v
                oc[c] = cc
                if m:
                    misses += 1
    return misses


# ---------------------------------------------------------------------------------------
# Public API


def _check_image(image, special, image_offset, image_shape):
    image = np.ascontiguousarray(image, dtype=np.float32)
    special = np.ascontiguousarray(special, dtype=np.uint8)
    if image.ndim != 2 or special.shape != image.shape:
        raise GridError(
            f"resample: image {image.shape} and special {special.shape} must be the same "
            "2-D shape (lines, samples)"
        )
    ol, os_ = (int(v) for v in image_offset)
    if image_shape is None:
        image_shape = (ol + image.shape[0], os_ + image.shape[1])
    lines, samples = (int(v) for v in image_shape)
    if ol < 0 or os_ < 0 or ol + image.shape[0] > lines or os_ + image.shape[1] > samples:
        raise GridError(
            f"resample: window at {(ol, os_)} of shape {image.shape} lies outside the image "
            f"{(lines, samples)}; pass image_offset/image_shape of the full image"
        )
    return image, special, ol, os_, lines, samples


def _raise_misses(misses, ol, os_, shape):
    if misses:
        raise GridError(
            f"resample: {misses} output pixels need input pixels outside the window "
            f"{shape} at offset {(ol, os_)}; read a larger window (see source_window)"
        )


def interpolate(
    image: np.ndarray,
    special: np.ndarray,
    line: np.ndarray,
    sample: np.ndarray,
    method: str | int = "cubic",
    *,
    image_offset: tuple[int, int] = (0, 0),
    image_shape: tuple[int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Interpolate ``image`` at arbitrary CSM coordinates, the ISIS way.

    Parameters
    ----------
    image, special
        (lines, samples) float32 DNs (NaN at special pixels) and uint8 pixel classes.
        They may be a window of a larger image: ``image_offset`` is the full-image index
        (line, sample) of its first pixel and ``image_shape`` the full image's shape
        (default: the window ends where the image does).
    line, sample
        CSM coordinates in full-image pixels, any (equal or broadcastable) shape.
    method
        ``nearest``, ``bilinear`` or ``cubic`` (cubic convolution; see :data:`METHODS`).

    Returns
    -------
    (values, classes)
        float32 values with NaN where the class is not 0, and uint8 classes, in the
        broadcast shape of ``line`` and ``sample``.
    """
    tag = method_tag(method)
    image, special, ol, os_, lines, samples = _check_image(image, special, image_offset,
                                                           image_shape)
    line, sample = np.broadcast_arrays(np.asarray(line, np.float64),
                                       np.asarray(sample, np.float64))
    shape = line.shape
    flat_l = np.ascontiguousarray(line).ravel()
    flat_s = np.ascontiguousarray(sample).ravel()
    out_v = np.empty(flat_l.size, np.float32)
    out_c = np.empty(flat_l.size, np.uint8)
    await_compiled_elsewhere()
    misses = _points_kernel(image, special, flat_l, flat_s, lines, samples, ol, os_, tag,
                            out_v, out_c)
    _raise_misses(int(misses), ol, os_, image.shape)
    return out_v.reshape(shape), out_c.reshape(shape)


def cell_extent(index: int, step: int, n_out: int, n_nodes: int) -> tuple[int, int]:
    """Output pixel range [start, stop) of coarse cell ``index`` along one axis.

    ``n_out`` is the output size and ``n_nodes`` the number of nodes on that axis. Cells
    are ``step`` wide and clipped to the output; the last cell (``index = n_nodes - 2``)
    runs to the end of the output, which adds one pixel when the output ends exactly on
    the last node.
    """
    start = index * step
    stop = n_out if index == n_nodes - 2 else min(start + step, n_out)
    return min(start, n_out), max(min(start, n_out), stop)


def _cell_sizes(step: int, out_shape: tuple[int, int], nodes: tuple[int, int]) -> np.ndarray:
    """Pixel count of every coarse cell, int64 (ny - 1, nx - 1)."""
    (h, w), (ny, nx) = out_shape, nodes
    rows = np.array([b - a for a, b in (cell_extent(j, step, h, ny) for j in range(ny - 1))],
                    np.int64)
    cols = np.array([b - a for a, b in (cell_extent(i, step, w, nx) for i in range(nx - 1))],
                    np.int64)
    return rows[:, None] * cols[None, :]


def dense_layout(need: np.ndarray, step: int, out_shape: tuple[int, int]) -> tuple[np.ndarray, int]:
    """Offsets of exact per-pixel coordinates for the cells flagged in ``need``.

    ``need`` is a bool array (ny - 1, nx - 1), one entry per coarse cell. Returns
    ``(cell_dense, total)``: ``cell_dense`` is int64 of the same shape, -1 for cells that
    use the bilinear grid and otherwise the offset into flat dense arrays of length
    ``total``. Flagged cells are stored one after the other in row-major cell order;
    each stores the CSM coordinates of its own output pixels only (rows and columns of
    :func:`cell_extent`, so clipped edge cells are smaller), row-major within the cell:
    pixel (r, c) of cell (j, i) is at ``cell_dense[j, i] + (r - r0) * (c1 - c0) + (c - c0)``.
    A caller may mark cells that lie wholly outside the image :data:`OUTSIDE_CELL`
    (:func:`resample_coarse` makes them Null without interpolating).
    """
    need = np.asarray(need, bool)
    if need.ndim != 2:
        raise GridError(f"dense_layout: need has shape {need.shape}; expected (ny-1, nx-1)")
    ny, nx = need.shape[0] + 1, need.shape[1] + 1
    sizes = np.where(need, _cell_sizes(step, out_shape, (ny, nx)), 0).ravel()
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]) if sizes.size else sizes
    cell_dense = np.where(need.ravel(), offsets, -1).astype(np.int64).reshape(need.shape)
    return cell_dense, int(sizes.sum())


def resample_coarse(
    image: np.ndarray,
    special: np.ndarray,
    node_line: np.ndarray,
    node_sample: np.ndarray,
    step: int,
    out_shape: tuple[int, int],
    method: str | int = "cubic",
    cell_dense: np.ndarray | None = None,
    dense_line: np.ndarray | None = None,
    dense_sample: np.ndarray | None = None,
    image_offset: tuple[int, int] = (0, 0),
    *,
    image_shape: tuple[int, int] | None = None,
    layers: tuple = (),
) -> tuple[np.ndarray, np.ndarray]:
    """Resample ``image`` onto an output grid given by a coarse coordinate grid.

    Parameters
    ----------
    image, special
        (lines, samples) float32 DNs (NaN at special pixels) and uint8 pixel classes,
        possibly a window of the full image: ``image_offset`` = full-image index (line,
        sample) of its first pixel, ``image_shape`` = full image shape (default: the
        window ends where the image does). :func:`source_window` gives the window needed.
    node_line, node_sample
        (ny, nx) float64 CSM coordinates (full image) at the centres of output pixels
        (j * step, i * step); ny >= ceil((h - 1) / step) + 1 and ny >= 2, nx likewise.
        NaN marks a failed node: its cells come out Null unless they have dense
        coordinates.
    step
        Node spacing in output pixels.
    out_shape
        (h, w) of the output.
    method
        ``nearest``, ``bilinear`` or ``cubic`` (see :data:`METHODS`).
    cell_dense, dense_line, dense_sample
        Optional per-cell exact coordinates (layout: :func:`dense_layout`).
    layers
        A DEM's height terms for the bilinear cells (``HeightLayers.kernel_arguments``
        of :mod:`csm2map_core.warp.coarse_grid`), or () when the nodes are the answer.

    Returns
    -------
    (values, classes)
        float32 (h, w) with NaN where the uint8 (h, w) class is not 0.
    """
    tag = method_tag(method)
    image, special, ol, os_, lines, samples = _check_image(image, special, image_offset,
                                                           image_shape)
    step = int(step)
    h, w = (int(v) for v in out_shape)
    node_line = np.ascontiguousarray(node_line, np.float64)
    node_sample = np.ascontiguousarray(node_sample, np.float64)
    if step < 1 or h < 0 or w < 0:
        raise GridError(f"resample_coarse: step={step} and out_shape={out_shape} must be positive")
    if node_line.ndim != 2 or node_sample.shape != node_line.shape:
        raise GridError(
            f"resample_coarse: node arrays {node_line.shape} and {node_sample.shape} must be "
            "the same 2-D shape"
        )
    ny, nx = node_line.shape
    need_y = max(2, -(-(h - 1) // step) + 1)
    need_x = max(2, -(-(w - 1) // step) + 1)
    if ny < need_y or nx < need_x:
        raise GridError(
            f"resample_coarse: {ny} x {nx} nodes with step {step} do not cover the output "
            f"{h} x {w}; need at least {need_y} x {need_x}"
        )
    if cell_dense is None:
        cell_dense = np.full((ny - 1, nx - 1), -1, np.int64)
        dense_line = np.empty(0, np.float64)
        dense_sample = np.empty(0, np.float64)
    else:
        cell_dense = np.ascontiguousarray(cell_dense, np.int64)
        if cell_dense.shape != (ny - 1, nx - 1) or dense_line is None or dense_sample is None:
            raise GridError(
                f"resample_coarse: cell_dense has shape {cell_dense.shape}, expected "
                f"{(ny - 1, nx - 1)}, with dense_line and dense_sample"
            )
        dense_line = np.ascontiguousarray(dense_line, np.float64).ravel()
        dense_sample = np.ascontiguousarray(dense_sample, np.float64).ravel()
        _check_dense(cell_dense, dense_line, dense_sample, step, (h, w))
    out_v = np.empty((h, w), np.float32)
    out_c = np.empty((h, w), np.uint8)
    if h == 0 or w == 0:
        return out_v, out_c
    if layers and (layers[0].shape[1:] != node_line.shape or layers[0].ndim != 3):
        raise GridError(f"resample_coarse: height terms {layers[0].shape} do not match the "
                        f"nodes {node_line.shape}")
    await_compiled_elsewhere()
    misses = _coarse_kernel(image, special, node_line, node_sample, step, h, w, cell_dense,
                            dense_line, dense_sample, lines, samples, ol, os_, tag,
                            tuple(layers), out_v, out_c)
    _raise_misses(int(misses), ol, os_, image.shape)
    return out_v, out_c


def _check_dense(cell_dense, dense_line, dense_sample, step, out_shape):
    """Every flagged cell's pixels must fit inside the dense arrays."""
    size = _cell_sizes(step, out_shape, (cell_dense.shape[0] + 1, cell_dense.shape[1] + 1))
    flagged = cell_dense >= 0
    end = np.where(flagged, cell_dense + size, 0)
    n = min(dense_line.size, dense_sample.size)
    if flagged.any() and end.max() > n:
        raise GridError(
            f"resample_coarse: dense arrays hold {n} coordinates but cell_dense needs "
            f"{int(end.max())}; build the offsets with dense_layout"
        )


def source_window(
    image_shape: tuple[int, int],
    coordinates: Iterable[tuple[np.ndarray, np.ndarray]],
) -> tuple[int, int, int, int]:
    """The window of input pixels that resampling at ``coordinates`` may read.

    ``coordinates`` are (line, sample) CSM array pairs (node arrays, dense arrays or any
    others); since coarse-grid coordinates are convex combinations of their nodes, the
    nodes' range bounds every pixel in between. Returns ``(line0, line1, sample0,
    sample1)``, half-open and clipped to the image, large enough for cubic convolution.
    An empty window (line0 == line1) means no coordinate falls inside the image.
    """
    lines, samples = (int(v) for v in image_shape)
    lo = [math.inf, math.inf]
    hi = [-math.inf, -math.inf]
    for line, sample in coordinates:
        for axis, arr, n in ((0, line, lines), (1, sample, samples)):
            a = np.asarray(arr, np.float64)
            a = a[np.isfinite(a)]
            if a.size:
                lo[axis] = min(lo[axis], float(np.clip(a.min(), 0.0, n)))
                hi[axis] = max(hi[axis], float(np.clip(a.max(), 0.0, n)))
    if not (lo[0] <= hi[0] and lo[1] <= hi[1]):
        return 0, 0, 0, 0
    # cubic reads indices floor(x + 0.5) - 2 ... floor(x + 0.5) + 1 (x the CSM coordinate)
    l0 = max(0, int(math.floor(lo[0] + 0.5)) - 2)
    l1 = min(lines, int(math.floor(hi[0] + 0.5)) + 2)
    s0 = max(0, int(math.floor(lo[1] + 0.5)) - 2)
    s1 = min(samples, int(math.floor(hi[1] + 0.5)) + 2)
    return l0, l1, s0, s1

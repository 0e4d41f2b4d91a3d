"""Tests of csm2map_core.resample against ISIS's interpolation rules.

The reference below is written from the rules of ISIS's Interpolator and Portal
(docs/conventions.md, "Interpolation") on 1-based ISIS pixel-centre coordinates, point
by point in plain Python, with the cubic weights taken from the Keys kernel formula (a =
-1) rather than from the expanded polynomials the kernel uses, so the two are
independent.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from csm2map_core.cube.special import NULL
from csm2map_core.errors import GridError, OptionError
from csm2map_core.jit import jit_disabled
from csm2map_core.resample import (
    cell_extent,
    dense_layout,
    interpolate,
    method_code,
    method_tag,
    resample_coarse,
    source_window,
)

# --- reference ---------------------------------------------------------------------------

def _keys(d: float, a: float = -1.0) -> float:
    d = abs(d)
    if d <= 1:
        return (a + 2) * d**3 - (a + 3) * d**2 + 1
    if d < 2:
        return a * d**3 - 5 * a * d**2 + 8 * a * d - 4 * a
    return 0.0


def _ref_point(img, cls, line, sample, method):
    lines, samples = img.shape
    if not (0 <= line <= lines and 0 <= sample <= samples):
        return math.nan, NULL
    y, x = line + 0.5, sample + 0.5   # ISIS coordinates

    def read(p, q):                   # ISIS 1-based pixel (line p, sample q); outside = Null
        if 1 <= p <= lines and 1 <= q <= samples:
            c = int(cls[p - 1, q - 1])
            return (float(img[p - 1, q - 1]) if c == 0 else math.nan), c
        return math.nan, NULL

    def nearest():
        return read(math.floor(y + 0.5), math.floor(x + 0.5))

    def bilinear():
        p, q = math.floor(y), math.floor(x)
        buf = [read(p, q), read(p, q + 1), read(p + 1, q), read(p + 1, q + 1)]
        a, b = x - int(x), y - int(y)
        if any(c != 0 for _, c in buf):
            return buf[int(a + 0.5) + 2 * int(b + 0.5)]
        v = ((1 - a) * (1 - b) * buf[0][0] + a * (1 - b) * buf[1][0]
             + (1 - a) * b * buf[2][0] + a * b * buf[3][0])
        return v, 0

    def cubic():
        p, q = math.floor(y - 1), math.floor(x - 1)
        buf = [read(p + r, q + c) for r in range(4) for c in range(4)]
        if any(c != 0 for _, c in buf):
            return bilinear()
        v = 0.0
        for r in range(4):
            for c in range(4):
                v += _keys(y - (p + r)) * _keys(x - (q + c)) * buf[4 * r + c][0]
        return v, 0

    return {"nearest": nearest, "bilinear": bilinear, "cubic": cubic}[method]()


def _reference(img, cls, line, sample, method):
    pairs = zip(line.ravel(), sample.ravel(), strict=True)
    out = [_ref_point(img, cls, ln, sm, method) for ln, sm in pairs]
    v = np.array([o[0] for o in out], np.float64).reshape(line.shape)
    c = np.array([o[1] for o in out], np.uint8).reshape(line.shape)
    return v, c


def _random_image(rng, shape=(17, 23), special_fraction=0.08):
    img = (rng.random(shape) * 200 - 50).astype(np.float32)
    cls = np.zeros(shape, np.uint8)
    flag = rng.random(shape) < special_fraction
    cls[flag] = rng.integers(1, 6, int(flag.sum()))
    img[flag] = np.nan
    return img, cls


def _coordinates(rng, shape, n=2500):
    lines, samples = shape
    line = rng.uniform(-1.5, lines + 1.5, n)
    sample = rng.uniform(-1.5, samples + 1.5, n)
    # exact edges, integers (pixel edges) and half-integers (centres)
    k = n // 5
    line[:k] = rng.integers(0, 2 * lines + 1, k) / 2.0
    sample[k:2 * k] = rng.integers(0, 2 * samples + 1, k) / 2.0
    line[2 * k:2 * k + 8] = [0, lines, 0, lines, -1e-12, lines + 1e-9, np.nan, 3.0]
    sample[2 * k:2 * k + 8] = [0, samples, samples, 0, 2.0, 2.0, 4.0, np.nan]
    return line, sample


def _assert_same(v, c, rv, rc):
    np.testing.assert_array_equal(c, rc)
    assert v.dtype == np.float32
    assert np.array_equal(np.isnan(v), c != 0)
    np.testing.assert_allclose(v[c == 0], rv[c == 0], rtol=2e-6, atol=2e-5)


# --- point interpolation ----------------------------------------------------------------

@pytest.mark.parametrize("method", ["nearest", "bilinear", "cubic"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_reference_random(method, seed):
    rng = np.random.default_rng(seed)
    img, cls = _random_image(rng, special_fraction=[0.0, 0.05, 0.3][seed])
    line, sample = _coordinates(rng, img.shape)
    v, c = interpolate(img, cls, line, sample, method)
    rv, rc = _reference(img, cls, line, sample, method)
    _assert_same(v, c, rv, rc)


def test_reference_all_paths_hit():
    """The random cases above really exercise each fallback."""
    rng = np.random.default_rng(1)
    img, cls = _random_image(rng, special_fraction=0.05)
    line, sample = _coordinates(rng, img.shape)
    vc, cc = interpolate(img, cls, line, sample, "cubic")
    vb, cb = interpolate(img, cls, line, sample, "bilinear")
    vn, cn = interpolate(img, cls, line, sample, "nearest")
    ok = cc == 0
    assert (vc[ok] == vb[ok]).sum() > 50            # cubic fell back to bilinear
    assert (vc[ok] == vn[ok]).sum() > 50            # ... and to nearest
    assert (vc[ok] != vb[ok]).sum() > 500           # true cubic elsewhere
    assert set(np.unique(cc)) == {0, 1, 2, 3, 4, 5}  # special classes pass through


@pytest.mark.parametrize("method", ["nearest", "bilinear", "cubic"])
def test_identity_on_pixel_centres(method):
    rng = np.random.default_rng(5)
    img, cls = _random_image(rng, (12, 15), 0.1)
    line, sample = np.meshgrid(np.arange(12) + 0.5, np.arange(15) + 0.5, indexing="ij")
    v, c = interpolate(img, cls, line, sample, method)
    np.testing.assert_array_equal(c, cls)
    np.testing.assert_array_equal(v, img)   # bit-exact, NaN where special


def test_analytic_cases_pin_keys_minus_one():
    """Known answers: bilinear is exact on planes; Keys a = -1 keeps constants but not
    ramps (on f(k) = k it gives k0 + t (2 - 3t + 2t^2); a = -0.5 would give k0 + t)."""
    lines, samples = 12, 14
    ln, sm = np.meshgrid(np.arange(lines) + 0.5, np.arange(samples) + 0.5, indexing="ij")
    cls = np.zeros((lines, samples), np.uint8)
    rng = np.random.default_rng(3)
    pl = rng.uniform(2.5, lines - 2.5, 500)
    ps = rng.uniform(2.5, samples - 2.5, 500)
    plane = (3.0 + 0.5 * ln - 0.25 * sm).astype(np.float32)
    v, c = interpolate(plane, cls, pl, ps, "bilinear")
    assert (c == 0).all()
    np.testing.assert_allclose(v, 3.0 + 0.5 * pl - 0.25 * ps, atol=2e-5)
    const = np.full((lines, samples), 7.25, np.float32)
    v, _ = interpolate(const, cls, pl, ps, "cubic")
    np.testing.assert_allclose(v, 7.25, atol=1e-5)
    ramp = np.ascontiguousarray(np.broadcast_to(np.arange(samples, dtype=np.float32),
                                                (lines, samples)))
    v, _ = interpolate(ramp, cls, pl, ps, "cubic")
    x = ps + 0.5                  # ISIS sample; pixel floor(x) has index floor(x) - 1
    t = x - np.floor(x)
    np.testing.assert_allclose(v, np.floor(x) - 1 + t * (2 - 3 * t + 2 * t * t), atol=2e-5)
    # f = k^2 between k = 5 and 6: -1/8*16 + 5/8*25 + 5/8*36 - 1/8*49 = 30 (truth 30.25)
    v, _ = interpolate(ramp**2, cls, np.array([6.5]), np.array([6.0]), "cubic")
    assert v[0] == pytest.approx(30.0, abs=1e-5)


def test_border_fallbacks():
    img = np.arange(1, 31, dtype=np.float32).reshape(5, 6)
    cls = np.zeros(img.shape, np.uint8)
    # CSM (0.7, 0.9): cubic would read ISIS pixel 0 -> bilinear on pixels 1..2
    v, c = interpolate(img, cls, np.array([0.7]), np.array([0.9]), "cubic")
    a, b = 0.4, 0.2   # fractions of ISIS (1.2, 1.4)
    expect = ((1 - a) * (1 - b) * img[0, 0] + a * (1 - b) * img[0, 1]
              + (1 - a) * b * img[1, 0] + a * b * img[1, 1])
    assert c[0] == 0 and v[0] == pytest.approx(expect, abs=1e-5)
    # CSM (0.2, 0.3): bilinear needs ISIS pixel 0 -> nearest of the four = pixel (1, 1)
    v, c = interpolate(img, cls, np.array([0.2]), np.array([0.3]), "cubic")
    assert c[0] == 0 and v[0] == img[0, 0]
    # CSM (5.0, 6.0), the far corner: inside; nearest rounds to pixel 6/7 -> outside -> Null
    v, c = interpolate(img, cls, np.array([5.0, 4.9]), np.array([6.0, 5.9]), "nearest")
    assert list(c) == [NULL, 0] and v[1] == img[4, 5]
    # bilinear there: the nearest of the four is the (outside) pixel 6/7 as well
    v, c = interpolate(img, cls, np.array([5.0]), np.array([5.0]), "cubic")
    assert c[0] == NULL


def test_outside_and_nan_are_null():
    img = np.ones((4, 4), np.float32)
    cls = np.zeros((4, 4), np.uint8)
    line = np.array([-1e-9, 4 + 1e-9, 2, 2, np.nan, 2])
    sample = np.array([2, 2, -0.1, 4.1, 2, np.inf])
    for method in ("nearest", "bilinear", "cubic"):
        v, c = interpolate(img, cls, line, sample, method)
        assert (c == NULL).all() and np.isnan(v).all()


def test_nearest_returns_the_special_class():
    img = np.ones((4, 4), np.float32)
    cls = np.zeros((4, 4), np.uint8)
    cls[1, 2] = 5   # Hrs
    img[1, 2] = np.nan
    for method in ("nearest", "bilinear", "cubic"):
        v, c = interpolate(img, cls, np.array([1.6]), np.array([2.4]), method)
        assert c[0] == 5 and np.isnan(v[0])


def test_shapes_and_methods():
    img = np.ones((4, 4), np.float32)
    cls = np.zeros((4, 4), np.uint8)
    v, c = interpolate(img, cls, np.full((2, 3), 1.5), np.full((2, 3), 1.5), "CubicConvolution")
    assert v.shape == (2, 3) and c.shape == (2, 3) and (v == 1).all()
    assert method_code("NEAREST") == 0 and method_code("bicubic") == 2
    with pytest.raises(OptionError):
        method_code("lanczos")
    with pytest.raises(GridError):
        interpolate(img, cls[:3], np.zeros(1), np.zeros(1), "nearest")


def test_window_offset_matches_full_image():
    rng = np.random.default_rng(7)
    img, cls = _random_image(rng, (40, 50), 0.05)
    line = rng.uniform(10, 25, 3000)
    sample = rng.uniform(20, 38, 3000)
    full = interpolate(img, cls, line, sample, "cubic")
    l0, l1, s0, s1 = source_window(img.shape, [(line, sample)])
    assert l0 <= 8 and l1 >= 27 and s0 <= 18 and s1 >= 40
    win = interpolate(img[l0:l1, s0:s1], cls[l0:l1, s0:s1], line, sample, "cubic",
                      image_offset=(l0, s0), image_shape=img.shape)
    np.testing.assert_array_equal(win[1], full[1])
    np.testing.assert_array_equal(win[0], full[0])
    with pytest.raises(GridError, match="outside the window"):
        interpolate(img[l0 + 3:l1, s0:s1], cls[l0 + 3:l1, s0:s1], line, sample, "cubic",
                    image_offset=(l0 + 3, s0), image_shape=img.shape)


def test_source_window_edges():
    assert source_window((10, 10), [(np.array([np.nan, np.nan]), np.array([1.0, -3.0]))]) == \
        (0, 0, 0, 0)
    # per-axis clipping is conservative: points beyond an edge keep the edge pixels
    assert source_window((10, 10), [(np.array([-5.0]), np.array([-3.0]))]) == (0, 2, 0, 2)
    assert source_window((10, 10), [(np.array([-5.0, 50.0]), np.array([4.0, 4.0]))]) == \
        (0, 10, 2, 6)


# --- fused coarse grid ------------------------------------------------------------------

def _nodes(h, w, step, lines, samples, rng, extra=1):
    ny = -(-(h - 1) // step) + 1 + extra
    nx = -(-(w - 1) // step) + 1 + extra
    r, c = np.meshgrid(np.arange(ny) * step, np.arange(nx) * step, indexing="ij")
    node_line = 0.8 * r + 0.15 * c + 0.002 * c * r - 1.0 + rng.normal(0, 0.3, r.shape)
    node_sample = -0.1 * r + 0.9 * c + 0.5 + rng.normal(0, 0.3, r.shape)
    return node_line, node_sample


def _explicit(node_line, node_sample, step, h, w):
    """Per-pixel coordinates, bilinear in the output index: rows first, then columns."""
    ny, nx = node_line.shape
    out = []
    for nodes in (node_line, node_sample):
        r = np.arange(h)
        jr = np.minimum(r // step, ny - 2)
        t = ((r - jr * step) / step)[:, None]
        rows = (1.0 - t) * nodes[jr] + t * nodes[jr + 1]           # (h, nx)
        c = np.arange(w)
        jc = np.minimum(c // step, nx - 2)
        s = (c - jc * step) / step
        out.append((1.0 - s) * rows[:, jc] + s * rows[:, jc + 1])
    return out


@pytest.mark.parametrize("method", ["nearest", "bilinear", "cubic"])
@pytest.mark.parametrize("h,w,step,extra", [(37, 45, 8, 1), (33, 41, 8, 0), (20, 9, 5, 2)])
def test_coarse_equals_explicit(method, h, w, step, extra):
    rng = np.random.default_rng(h * w)
    img, cls = _random_image(rng, (40, 45), 0.05)
    nl, ns = _nodes(h, w, step, *img.shape, rng, extra)
    v, c = resample_coarse(img, cls, nl, ns, step, (h, w), method)
    el, es = _explicit(nl, ns, step, h, w)
    rv, rc = interpolate(img, cls, el, es, method)
    np.testing.assert_array_equal(c, rc)
    np.testing.assert_array_equal(v, rv)
    assert (c == 0).mean() > 0.5 and (c == NULL).any()


@pytest.mark.parametrize("special_fraction", [0.0, 0.05])
def test_coarse_nearest_inside_cells(special_fraction):
    """Cells whose every point lies inside the image and the window take nearest's loop
    without per-pixel checks; the others (the left column reaches past the image) the
    checked one. Both give what ISIS's rules give point by point, read from a window."""
    rng = np.random.default_rng(5)
    img, cls = _random_image(rng, (120, 130), special_fraction)
    h, w, step = 70, 90, 8
    nl, ns = _nodes(h, w, step, *img.shape, rng)
    nl, ns = nl + 10.0, ns + 3.0
    nl[4, 5] = np.nan  # a failed node: its cells are Null, by the checked loop
    l0, l1, s0, s1 = source_window(img.shape, [(nl, ns)])
    assert l0 > 0 and s0 == 0  # a window of the image, at an offset
    v, c = resample_coarse(img[l0:l1, s0:s1], cls[l0:l1, s0:s1], nl, ns, step, (h, w),
                           "nearest", image_offset=(l0, s0), image_shape=img.shape)
    el, es = _explicit(nl, ns, step, h, w)
    rv, rc = _reference(img, cls, el, es, "nearest")
    np.testing.assert_array_equal(c, rc)
    np.testing.assert_array_equal(v, rv)
    # most cells are inside (the fast loop ran), some reach outside (the checked one)
    corners = [a[:-1, :-1] for a in (nl, ns)], [a[1:, 1:] for a in (nl, ns)]
    inside = np.ones(nl[:-1, :-1].shape, bool)
    for cl, cs in corners:
        inside &= (cl > 1.0) & (cl < img.shape[0] - 1.0) & (cs > 1.0) & (cs < img.shape[1] - 1.0)
    assert 0.7 < inside.mean() < 1.0
    assert (c[4 * step - 3:4 * step + 4, 5 * step - 3:5 * step + 4] == NULL).all()
    assert ((c != 0) & (c != NULL)).any() == (special_fraction > 0)


def test_coarse_nan_nodes_and_dense_cells():
    rng = np.random.default_rng(11)
    img, cls = _random_image(rng, (40, 45), 0.03)
    h, w, step = 30, 35, 8       # 30 - 1 = 29 -> 5 node rows; 35 - 1 = 34 -> 6 node columns
    nl, ns = _nodes(h, w, step, *img.shape, rng, extra=0)
    assert nl.shape == (5, 6)
    nl[1, 2] = np.nan            # poisons cells (0..1, 1..2)
    need = np.zeros((4, 5), bool)
    need[0, 1] = True            # one poisoned cell gets exact coordinates
    need[3, 4] = True            # the clipped corner cell, rows 24..29 and cols 32..34
    need[2, 0] = True            # an ordinary cell
    cell_dense, total = dense_layout(need, step, (h, w))
    assert total == 64 + 6 * 3 + 64
    assert cell_extent(3, step, h, 5) == (24, 30) and cell_extent(4, step, w, 6) == (32, 35)
    # "exact" coordinates for the flagged cells: a different, curved mapping
    rr, cc = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
    exact_l = 0.7 * rr + 0.2 * cc + 0.01 * cc**1.5 + 0.3
    exact_s = 0.05 * rr + 1.1 * cc + 0.2
    dl = np.full(total, np.nan)
    ds = np.full(total, np.nan)
    for j, i in zip(*np.nonzero(need), strict=True):
        r0, r1 = cell_extent(j, step, h, 5)
        c0, c1 = cell_extent(i, step, w, 6)
        k = cell_dense[j, i]
        n = (r1 - r0) * (c1 - c0)
        dl[k:k + n] = exact_l[r0:r1, c0:c1].ravel()
        ds[k:k + n] = exact_s[r0:r1, c0:c1].ravel()
    v, c = resample_coarse(img, cls, nl, ns, step, (h, w), "cubic", cell_dense, dl, ds)
    el, es = _explicit(nl, ns, step, h, w)
    for j, i in zip(*np.nonzero(need), strict=True):
        r0, r1 = cell_extent(j, step, h, 5)
        c0, c1 = cell_extent(i, step, w, 6)
        el[r0:r1, c0:c1] = exact_l[r0:r1, c0:c1]
        es[r0:r1, c0:c1] = exact_s[r0:r1, c0:c1]
    rv, rc = interpolate(img, cls, el, es, "cubic")
    np.testing.assert_array_equal(c, rc)
    np.testing.assert_array_equal(v, rv)
    # the poisoned cells without dense coordinates are Null, the rescued one is not
    assert (c[0:8, 16:24] == NULL).all() and (c[8:16, 8:24] == NULL).all()
    assert (c[0:8, 8:16] == 0).mean() > 0.8


def test_coarse_window_and_checks():
    rng = np.random.default_rng(12)
    img, cls = _random_image(rng, (60, 60), 0.02)
    h, w, step = 40, 40, 16
    nl, ns = _nodes(h, w, step, *img.shape, rng)
    nl += 12
    ns += 9
    full = resample_coarse(img, cls, nl, ns, step, (h, w), "cubic")
    l0, l1, s0, s1 = source_window(img.shape, [(nl, ns)])
    win = resample_coarse(img[l0:l1, s0:s1], cls[l0:l1, s0:s1], nl, ns, step, (h, w),
                          "cubic", image_offset=(l0, s0), image_shape=img.shape)
    np.testing.assert_array_equal(win[0], full[0])
    np.testing.assert_array_equal(win[1], full[1])
    with pytest.raises(GridError, match="do not cover"):
        resample_coarse(img, cls, nl[:2], ns[:2], step, (h, w), "cubic")
    cd, total = dense_layout(np.ones((nl.shape[0] - 1, nl.shape[1] - 1), bool), step, (h, w))
    with pytest.raises(GridError, match="dense arrays"):
        resample_coarse(img, cls, nl, ns, step, (h, w), "cubic", cd, np.zeros(total - 1),
                        np.zeros(total - 1))


_COUNT_CALL_SITES = """
import json, numba, numpy as np
from csm2map_core import resample
img, cls, nodes = np.ones((8, 8), np.float32), np.zeros((8, 8), np.uint8), np.full((2, 2), 3.0)
for method in ("nearest", "bilinear", "cubic"):
    resample.resample_coarse(img, cls, nodes, nodes, 4, (4, 4), method)
    resample.interpolate(img, cls, np.full(3, 3.0), np.full(3, 3.0), method)
sites = {}
for kernel in (resample._coarse_kernel, resample._points_kernel, resample._sample_point):
    by_tag = sites.setdefault(kernel.py_func.__name__, {})
    for sig, compiled in kernel.overloads.items():
        tag = [t for t in sig if isinstance(t, numba.types.UniTuple)
               and isinstance(t.dtype, numba.types.Integer)][-1]
        by_tag[tag.count] = len(compiled.type_annotation.calltypes)
print(json.dumps(sites))
"""


@pytest.mark.skipif(jit_disabled(), reason="numba's specialisations exist only with numba's JIT")
def test_each_method_compiles_its_own_code_alone(tmp_path):
    """The kernels get the method as a tag (method_tag), so each compiles one
    specialisation per method, and numba prunes the other methods' code from it: the
    nearest specialisations type a fraction of the call sites the cubic ones do
    (compiled afresh in a child, as only a compilation keeps its typing)."""
    assert [method_tag(m) for m in ("nearest", "bilinear", "cubic")] == [(0,), (0, 0),
                                                                           (0, 0, 0)]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    res = subprocess.run([sys.executable, "-c", _COUNT_CALL_SITES], env=env, text=True,
                         capture_output=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    sites = {name: {int(k): v for k, v in by.items()}
             for name, by in json.loads(res.stdout.splitlines()[-1]).items()}
    for name, by_tag in sites.items():
        assert set(by_tag) == {1, 2, 3}, name  # one specialisation per method
    # _sample_point: nearest reads one pixel; cubic holds bilinear as its fallback
    point = sites["_sample_point"]
    assert point[1] * 4 < point[2] < point[3], point
    for name in ("_coarse_kernel", "_points_kernel"):
        assert sites[name][2] < sites[name][3], (name, sites[name])


# --- the same logic without numba -------------------------------------------------------

@pytest.mark.skipif(jit_disabled(), reason="already running without JIT")
def test_without_jit_subprocess():
    """Run every other test of this file with NUMBA_DISABLE_JIT=1 (plain Python kernels)."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    repo = Path(__file__).resolve().parents[1]
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", __file__,
           "-k", "not without_jit"]
    res = subprocess.run(cmd, cwd=repo, env=env, capture_output=True, text=True, timeout=1200)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert " passed" in res.stdout and "failed" not in res.stdout


def test_kernels_from_two_threads_start_no_numba_thread_pool():
    """The viewer projects in a worker while tracking projects one pixel, and a job runs
    blocks side by side: kernels called from several threads at once must work under
    every threading layer. They are serial, so numba never starts its pool: under the
    workqueue layer (no OpenMP/TBB) concurrent parallel calls would abort the process."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import threading, numpy as np
        from csm2map_core.resample import interpolate
        from csm2map_core.job.pipeline import Projector
        img = np.random.default_rng(0).random((64, 64)).astype(np.float32)
        cls = np.zeros(img.shape, np.uint8)
        line = np.random.default_rng(1).uniform(0, 64, 200000)
        want = interpolate(img, cls, line, line[::-1].copy(), "cubic")[0]
        same = []
        def work():
            for _ in range(20):
                got = interpolate(img, cls, line, line[::-1].copy(), "cubic")[0]
                same.append(np.array_equal(got.view(np.uint32), want.view(np.uint32)))
        threads = [threading.Thread(target=work) for _ in range(2)]
        [t.start() for t in threads]
        [t.join() for t in threads]
        demo = Projector.from_cube("assets/demo_frame.cub", isis_style=True)
        assert demo.project().valid.sum() > 300_000  # strips on two threads
        import numba
        try:
            print(numba.threading_layer())
        except ValueError:  # "threading layer is not initialized": no pool ever started
            print("no pool", all(same), len(same))
    """)
    env = {**__import__("os").environ, "NUMBA_THREADING_LAYER": "workqueue"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, timeout=1200, cwd=Path(__file__).resolve().parents[1])
    assert out.returncode == 0, out.stderr[-1000:]
    assert out.stdout.strip() == "no pool True 40"

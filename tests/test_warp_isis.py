"""The ISIS warp emulation (csm2map_core.warp.isis_rubbersheet).

The vectorised quad tree is checked against a literal, scalar, queue-driven rendering
of ProcessRubberSheet's reverse driver (written here from its documented behaviour) on
synthetic transforms with known answers, then on a real frame camera, then on the real
Galileo pair against the ISIS 3.1 product.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from csm2map_core.jit import jit_disabled
from csm2map_core.warp import isis_rubbersheet as wi

#: The real cameras' own kernels take minutes as plain Python; the warp kernels are
#: covered by the synthetic tests there.
needs_jit = pytest.mark.skipif(jit_disabled(), reason="real camera models need numba JIT")

# --------------------------------------------------------------------------- reference


def _det3(m):
    return (m[0][0] * m[1][1] * m[2][2] - m[0][0] * m[1][2] * m[2][1]
            - m[0][1] * m[1][0] * m[2][2] + m[0][1] * m[1][2] * m[2][0]
            + m[0][2] * m[1][0] * m[2][1] - m[0][2] * m[1][1] * m[2][0])


def _det4(m):
    det = 0.0
    for col, sign in zip(range(4), (1, -1, 1, -1), strict=True):
        minor = [[m[r][c] for c in range(4) if c != col] for r in (1, 2, 3)]
        term = m[0][col] * _det3(minor)
        det = term if col == 0 else (det + term if sign > 0 else det - term)
    return det


def reference_quad_tree(f, out_lines, out_samples, tile, end=8, force=None):
    """One quad at a time, one point at a time: the reverse driver as ISIS runs it.

    ``f(s, l)`` -> (s', l') or None. Returns full-output (line, sample) maps, NaN = Null.
    """
    nt_l = -(-out_lines // tile)
    nt_s = -(-out_samples // tile)
    line_map = np.full((nt_l * tile, nt_s * tile), np.nan)
    samp_map = np.full_like(line_map, np.nan)

    def slow(q):
        sl, ss, el, es = q
        for ol in range(sl, el + 1):
            for os_ in range(ss, es + 1):
                r = f(float(os_), float(ol))
                if r is not None:
                    samp_map[ol - 1, os_ - 1], line_map[ol - 1, os_ - 1] = r

    def split(q, queue):
        sl, ss, el, es = q
        n = (el - sl + 1) // 2
        queue += [(sl, ss, sl + n - 1, ss + n - 1), (sl, ss + n, sl + n - 1, es),
                  (sl + n, ss, el, ss + n - 1), (sl + n, ss + n, el, es)]

    def any_transforms(points):
        return any(f(float(s), float(ln)) is not None for s, ln in points)

    for t_l in range(nt_l):
        for t_s in range(nt_s):
            queue = [(t_l * tile + 1, t_s * tile + 1, t_l * tile + tile, t_s * tile + tile)]
            while queue:
                q = queue.pop(0)
                sl, ss, el, es = q
                corners = [(sl, ss), (sl, es), (el, ss), (el, es)]
                res = [f(float(s), float(ln)) for ln, s in corners]
                bad = sum(r is None for r in res)
                small = (el - sl) < end
                if bad == 4:
                    if small:
                        slow(q)
                        continue
                    if force is not None and ss <= force[0] <= es and sl <= force[1] <= el:
                        split(q, queue)
                        continue
                    cs, cl = (ss + es) // 2, (sl + el) // 2
                    pts = ([(s, sl) for s in range(ss + 1, es, 4)]
                           + [(s, el) for s in range(ss + 1, es, 4)]
                           + [(ss, ln) for ln in range(sl + 1, el, 4)]
                           + [(es, ln) for ln in range(sl + 1, el, 4)]
                           + [(cs, ln) for ln in range(sl + 1, el, 4)]
                           + [(s, cl) for s in range(ss + 1, es, 4)])
                    if any_transforms(pts):
                        split(q, queue)
                    continue
                if bad > 0:
                    slow(q) if small else split(q, queue)
                    continue
                a = [[float(ln), float(s), float(ln) * float(s), 1.0] for ln, s in corners]
                det_a = _det4(a)
                if det_a == 0.0:
                    slow(q) if small else split(q, queue)
                    continue
                coefs = []
                for k in (1, 0):  # line from element 1, sample from element 0
                    c = []
                    for j in range(4):
                        b = [row[:] for row in a]
                        for i in range(4):
                            b[i][j] = res[i][k]
                        c.append(_det4(b) / det_a)
                    coefs.append(c)
                lc, sc = coefs
                ml, ms = (sl + el) / 2.0, (ss + es) / 2.0
                mid = f(ms, ml)
                if mid is None:
                    slow(q) if small else split(q, queue)
                    continue
                cml = lc[0] * ml + lc[1] * ms + lc[2] * ml * ms + lc[3]
                cms = sc[0] * ml + sc[1] * ms + sc[2] * ml * ms + sc[3]
                if abs(cms - mid[0]) > 0.5 or abs(cml - mid[1]) > 0.5:
                    slow(q) if small else split(q, queue)
                    continue
                ul_l = lc[0] * float(sl) + lc[1] * float(ss) + lc[2] * float(sl) * float(ss) + lc[3]
                ul_s = sc[0] * float(sl) + sc[1] * float(ss) + sc[2] * float(sl) * float(ss) + sc[3]
                dl_l = lc[0] + lc[2] * float(ss)
                ds_l = sc[0] + sc[2] * float(ss)
                for ol in range(sl, el + 1):
                    dl_s = lc[1] + lc[2] * float(ol)
                    ds_s = sc[1] + sc[2] * float(ol)
                    cl_, cs_ = ul_l, ul_s
                    for os_ in range(ss, es + 1):
                        line_map[ol - 1, os_ - 1] = cl_
                        samp_map[ol - 1, os_ - 1] = cs_
                        cl_ += dl_s
                        cs_ += ds_s
                    ul_l += dl_l
                    ul_s += ds_l
    return line_map, samp_map


# --------------------------------------------------------------------------- synthetic


def vectorise(scalar):
    """The array form of a scalar transform ``f(s, l) -> (s', l') | None`` (NaN = None)."""

    def vector(s, ln):
        r = [scalar(a, b) for a, b in zip(np.ravel(s).tolist(), np.ravel(ln).tolist(),
                                          strict=True)]
        out_s = np.array([np.nan if v is None else v[0] for v in r]).reshape(np.shape(s))
        out_l = np.array([np.nan if v is None else v[1] for v in r]).reshape(np.shape(s))
        return out_s, out_l

    return vector


def lens(k=3e-4, centre=(150.0, 90.0), radius=1e9, image=(400, 500)):
    """A smooth non-bilinear warp with a circular domain and an image to fall inside."""
    cx, cy = centre
    lines, samples = image

    def scalar(s, ln):
        dx, dy = s - cx, ln - cy
        if dx * dx + dy * dy > radius * radius:
            return None
        isamp = 20.0 + 1.3 * s + 0.2 * ln + k * dx * dx - 0.5 * k * dx * dy
        iline = 15.0 - 0.1 * s + 1.1 * ln + 0.7 * k * dy * dy + k * dx * dy
        if not (0.5 <= isamp <= samples + 0.5 and 0.5 <= iline <= lines + 0.5):
            return None
        return isamp, iline

    return scalar, vectorise(scalar)


def _same(a, b):
    return bool(np.array_equal(a, b, equal_nan=True))


def test_bilinear_transform_is_filled_from_the_corners_alone():
    # A transform that IS bilinear passes every midpoint test: 5 points per 16 x 16 tile.
    def f(s, ln):
        return 3.0 + 0.5 * s + 1e-3 * s * ln, 7.0 + 0.25 * ln - 2e-3 * s * ln

    iline, isamp, evaluated = wi.quad_tree(f, (0, 32), (0, 48), tile=16)
    assert evaluated == 5 * 2 * 3
    ll, ss = np.meshgrid(np.arange(1.0, 33), np.arange(1.0, 49), indexing="ij")
    es, el = f(ss, ll)
    np.testing.assert_allclose(isamp, es, rtol=0, atol=1e-11)
    np.testing.assert_allclose(iline, el, rtol=0, atol=1e-11)


def test_midpoint_threshold_decides_the_split():
    # Quadratic in s: the bilinear form through a quad's corners misses the midpoint by
    # k (n - 1)^2 / 4. Tile 16 -> 15^2 / 4 = 56.25 k. Below 0.5 px: one fit per tile.
    def make(k):
        return lambda s, ln: (s + k * s * s, ln)

    _, _, n_ok = wi.quad_tree(make(0.5 / 56.25 * 0.99), (0, 16), (0, 16), tile=16, end=4)
    assert n_ok == 5
    iline, isamp, n_split = wi.quad_tree(make(0.5 / 56.25 * 1.01), (0, 16), (0, 16),
                                         tile=16, end=4)
    assert n_split == 5 + 4 * 5  # the tile, then its four 8 x 8 quadrants
    # 8 x 8 quads miss by 49 k / 4 < 0.5: the quadrants are fitted, not exact
    s = np.arange(1.0, 17)
    k = 0.5 / 56.25 * 1.01
    exact = s + k * s * s
    assert 0 < np.abs(isamp[3] - exact).max() <= 49 * k / 4 + 1e-9


@pytest.mark.parametrize(("tile", "end"), [(16, 8), (8, 8), (4, 4), (12, 4), (6, 8), (3, 8)])
def test_matches_the_scalar_reference(tile, end):
    # A circular domain (off-body outside it), an image boundary, curvature: every
    # branch of the tree. The vectorised result must be bit-identical.
    scalar, vector = lens(radius=70.0, image=(220, 260))
    ref_l, ref_s = reference_quad_tree(scalar, 150, 190, tile, end)
    iline, isamp, _ = wi.quad_tree(vector, (0, 150), (0, 190), tile=tile, end=end)
    assert _same(iline, ref_l[:150, :190]) and _same(isamp, ref_s[:150, :190])
    valid = np.isfinite(iline)
    assert 0.2 < valid.mean() < 0.9  # the test exercises both data and Null


def test_all_failed_tile_edge_walk_and_force_point():
    # A small island of data strictly inside a tile whose four corners fail: the edge
    # walk at 4 px misses an island between its probes, the force point rescues it.
    def island(s, ln):
        return (s, ln) if (s - 22.0) ** 2 + (ln - 22.0) ** 2 <= 1.2 ** 2 else None

    vector = vectorise(island)
    lost, _, _ = wi.quad_tree(vector, (0, 32), (0, 32), tile=32)
    assert np.isnan(lost).all()  # ISIS drops it: no probe of the walk lands on it
    kept, _, _ = wi.quad_tree(vector, (0, 32), (0, 32), tile=32, force=(22.0, 22.0))
    ref_l, _ = reference_quad_tree(island, 32, 32, 32, force=(22.0, 22.0))
    assert _same(kept, ref_l)
    assert np.isfinite(kept).sum() == 5  # the 5 pixel centres within 1.2 px of (22, 22)


def test_window_is_cut_from_whole_tiles():
    # Any window gives what the whole product has there: tiles stay anchored at (1, 1)
    # and run past the output's edges.
    scalar, vector = lens(radius=60.0, image=(220, 260))
    full_l, full_s, _ = wi.quad_tree(vector, (0, 100), (0, 130), tile=16)
    ref_l, _ = reference_quad_tree(scalar, 100, 130, 16)
    assert _same(full_l, ref_l[:100, :130])
    for rows, cols in [((5, 37), (17, 18)), ((90, 100), (0, 130)), ((33, 34), (120, 130))]:
        wl, ws, _ = wi.quad_tree(vector, rows, cols, tile=16)
        assert _same(wl, full_l[slice(*rows), slice(*cols)])
        assert _same(ws, full_s[slice(*rows), slice(*cols)])


def test_tiny_start_tile_is_exact_per_pixel():
    scalar, vector = lens(radius=50.0, image=(220, 260))
    iline, isamp, n = wi.quad_tree(vector, (0, 40), (0, 30), tile=2)
    assert n == 40 * 30
    ll, ss = np.meshgrid(np.arange(1.0, 41), np.arange(1.0, 31), indexing="ij")
    es, el = vector(ss, ll)
    assert _same(iline, el) and _same(isamp, es)


def test_bad_tile_is_an_error():
    from csm2map_core.errors import OptionError

    with pytest.raises(OptionError):
        wi.quad_tree(lambda s, ln: (s, ln), (0, 4), (0, 4), tile=0)


# --------------------------------------------------------------------------- a real camera


def _sinusoidal_grid(sensor, shape, target, width=None):
    """A sinusoidal grid around the image footprint, ``width`` px across (default: the
    camera's own resolution), with a margin."""
    from csm2map_core.grid.map_grid import MapGrid
    from csm2map_core.projection.registry import projection_from_mapping
    from csm2map_core.shape.ground import ground_to_map, image_points_to_ground
    from csm2map_core.shape.models import xyz_to_latlon

    lines, samples = sensor.image_size
    ll, ss = np.meshgrid(np.linspace(0, lines, 41), np.linspace(0, samples, 41))
    ground = image_points_to_ground(sensor, shape, ll.ravel(), ss.ravel())
    ground = ground[np.isfinite(ground[:, 0])]
    lat, lon, _ = xyz_to_latlon(ground)
    a, _, c = sensor.triaxial_radii
    proj = projection_from_mapping({
        "ProjectionName": "Sinusoidal", "TargetName": target, "EquatorialRadius": a,
        "PolarRadius": c, "LatitudeType": "Planetocentric", "LongitudeDirection":
        "PositiveEast", "LongitudeDomain": 360, "CenterLongitude": float(np.median(lon)),
        "MinimumLatitude": float(lat.min()), "MaximumLatitude": float(lat.max()),
        "MinimumLongitude": float(lon.min()), "MaximumLongitude": float(lon.max())})
    x, y = ground_to_map(proj, ground)
    res = (x.max() - x.min()) / (width or samples)
    return MapGrid(proj, float(x.min()) - 7 * res, float(y.max()) + 5 * res, res,
                   int((x.max() - x.min()) / res) + 14, int((y.max() - y.min()) / res) + 10)


def _camera(data_dir, name):
    from conftest import need

    from csm2map_core.camera import sensor_from_isd
    from csm2map_core.shape.models import shape_from_option

    sensor = sensor_from_isd(need(data_dir / "isds" / name))
    return sensor, shape_from_option("ellipsoid", None, sensor.triaxial_radii)


@pytest.fixture(scope="module")
def io_frame(data_dir):
    sensor, shape = _camera(data_dir, "messmdis_isd.json")
    return sensor, shape, _sinusoidal_grid(sensor, shape, "MERCURY", width=300)


@needs_jit
def test_real_frame_camera_against_exact(io_frame):
    from csm2map_core.shape.ground import map_to_image

    sensor, shape, grid = io_frame
    exact = wi.isis_warp(sensor, shape, grid, tile=2)
    xs, ys = grid.pixel_centres()
    xx, yy = np.meshgrid(xs, ys)
    el, es = map_to_image(sensor, shape, grid.projection, xx, yy)
    el, es = el.reshape(grid.shape), es.reshape(grid.shape)
    inside = (el >= 0) & (es >= 0) & (el <= sensor.image_size[0]) & (es <= sensor.image_size[1])
    # the same points (through ISIS coordinates and back: 1e-13 px of rounding)
    assert _same(np.isfinite(exact.line), inside)
    np.testing.assert_allclose(exact.line[inside], el[inside], rtol=0, atol=1e-12)
    np.testing.assert_allclose(exact.sample[inside], es[inside], rtol=0, atol=1e-12)
    quad = wi.isis_warp(sensor, shape, grid, tile=wi.ISIS31_TILE)
    both = np.isfinite(quad.line) & np.isfinite(exact.line)
    assert quad.evaluated < 0.2 * exact.evaluated
    err = np.hypot(quad.line - exact.line, quad.sample - exact.sample)[both]
    assert 1e-3 < err.max() < 1.0
    # the mask: the quad tree is exact wherever a quad touches the footprint's edge
    assert (np.isfinite(quad.line) != np.isfinite(exact.line)).sum() <= 10
    # modern cam2map (4 x 4) is nearly exact
    modern = wi.isis_warp(sensor, shape, grid)
    assert modern.tile == wi.MODERN_FRAME_TILE
    both = np.isfinite(modern.line) & np.isfinite(exact.line)
    assert np.abs(modern.line - exact.line)[both].max() < 0.05
    # a window of the product is the product there
    win = grid.subgrid(37, 101, 50, 70)
    part = wi.isis_warp(sensor, shape, grid, win, tile=wi.ISIS31_TILE)
    assert _same(part.line, quad.line[37:87, 101:171])


@needs_jit
def test_force_point_is_the_projected_image_centre(io_frame):
    from csm2map_core.shape.ground import map_to_image

    sensor, shape, grid = io_frame
    fs, fl = wi.force_point(sensor, shape, grid)
    x = grid.ulx + (fs - 0.5) * grid.resolution
    y = grid.uly - (fl - 0.5) * grid.resolution
    line, sample = map_to_image(sensor, shape, grid.projection, [x], [y])
    lines, samples = sensor.image_size
    assert math.isclose(line[0], lines / 2 - 0.5, abs_tol=1e-4)
    assert math.isclose(sample[0], samples / 2 - 0.5, abs_tol=1e-4)


# --------------------------------------------------------------------------- the real pair


def test_galileo_pair_matches_isis_31(data_dir):
    """--warp isis --warp-tile 128 against ISIS 3.1.22's own 5165r.map.cub."""
    from conftest import need

    from csm2map_core.camera import sensor_from_isd
    from csm2map_core.cube import special as sp
    from csm2map_core.cube.reader import open_cube
    from csm2map_core.grid.map_grid import grid_from_mapping
    from csm2map_core.isd.builder import isd_from_cube
    from csm2map_core.resample import interpolate
    from csm2map_core.shape.models import shape_from_option

    cube_path = need(data_dir / "galileo" / "5165r.cub")
    product = open_cube(need(data_dir / "galileo" / "5165r.map.cub"))
    isd = isd_from_cube(cube_path, kernels=[data_dir / "galileo" / "ssiAddendum005.ti",
                                            data_dir / "galileo" / "pck00008_europa.tpc"])
    sensor = sensor_from_isd(isd)
    shape = shape_from_option("ellipsoid", None, sensor.triaxial_radii)
    _, lines, samples = product.shape
    grid = grid_from_mapping(product.mapping(), samples, lines)
    warp = wi.isis_warp(sensor, shape, grid, tile=wi.ISIS31_TILE)
    image, special = open_cube(cube_path).read(1)
    values, classes = interpolate(image, special, warp.line, warp.sample, "cubic",
                                  image_shape=sensor.image_size)
    ours = sp.encode(values, "UnsignedByte", classes)
    isis = product.read_raw(1)
    ours_valid, isis_valid = ours != 0, isis != 0
    assert (ours_valid != isis_valid).sum() <= 10
    both = ours_valid & isis_valid
    diff = np.abs(ours[both].astype(int) - isis[both].astype(int))
    assert (diff == 0).mean() >= 0.995
    assert diff.max() <= 1


# --------------------------------------------------------------------------- forward patches


def reference_forward(f, image, out, patch=5, step=4):
    """processPatchTransform one patch at a time, recursing as ISIS does; last write wins.

    ``f(s, l)`` -> output (s, l) or None. Returns output (line, sample) maps of the input
    coordinates written there (NaN = never written).
    """
    lines, samples = image
    onl, ons = out
    out_l = np.full(out, np.nan)
    out_s = np.full(out, np.nan)

    def split(ss, es, sl, el):
        if es - ss < 0.1 and el - sl < 0.1:
            return
        ms, ml = (es + ss) / 2.0, (el + sl) / 2.0
        patch_(ss, ms, sl, ml)
        patch_(ms, es, sl, ml)
        patch_(ss, ms, ml, el)
        patch_(ms, es, ml, el)

    def patch_(ss, es, sl, el):
        if es > samples:
            es = float(samples)
            if ss == es:
                ss = es - 1
        if el > lines:
            el = float(lines)
            if sl == el:
                sl = el - 1
        pts = [(s, ln, f(s, ln)) for s, ln in ((ss, sl), (es, sl), (ss, el), (es, el))]
        pts = [(s, ln, r) for s, ln, r in pts if r is not None]
        if not pts:
            return
        if len(pts) < 4:
            split(ss, es, sl, el)
            return
        osm = [p[2][0] for p in pts]
        olm = [p[2][1] for p in pts]
        smin, smax = int(osm[0]), int(osm[0] + 0.5)
        lmin, lmax = int(olm[0]), int(olm[0] + 0.5)
        for a, b in zip(osm[1:], olm[1:], strict=True):
            smin = int(a) if a < smin else smin
            smax = int(a + 0.5) if a > smax else smax
            lmin = int(b) if b < lmin else lmin
            lmax = int(b + 0.5) if b > lmax else lmax
        if smax < 1 or lmax < 1 or smin > ons or lmin > onl:
            return
        smin, lmin, smax, lmax = max(smin, 1), max(lmin, 1), min(smax, ons), min(lmax, onl)
        if smax - smin + 1.0 > ons * 0.5 or lmax - lmin + 1.0 > onl * 0.5:
            split(ss, es, sl, el)
            return
        coef = np.empty(6)
        if not wi._affine_fit(np.array(osm), np.array(olm), np.array([p[0] for p in pts]),
                              np.array([p[1] for p in pts]), coef, *_scratch()):
            split(ss, es, sl, el)
            return
        a, b, c, d, e, g = coef.tolist()
        for (s, ln, _), x, y in zip(pts, osm, olm, strict=True):
            if abs(a * x + b * y + c - s) > 0.5 or abs(d * x + e * y + g - ln) > 0.5:
                split(ss, es, sl, el)
                return
        for ol in range(lmin, lmax + 1):
            cs = a * smin + b * ol + c
            cl = d * smin + e * ol + g
            for os_ in range(smin, smax + 1):
                out_s[ol - 1, os_ - 1] = cs
                out_l[ol - 1, os_ - 1] = cl
                cs += a
                cl += d

    for ln in range(1, lines + 1, step):
        for s in range(1, samples + 1, step):
            patch_(float(s), float(s + patch - 1), float(ln), float(ln + patch - 1))
    return out_l, out_s


def _scratch():
    return np.empty((4, 3)), np.empty(3), np.empty(4)


def planet(image=(61, 70), out=(90, 100), limb=34.0, k=2e-3):
    """Input -> output: rotation, scale and curvature; off the body beyond a limb."""
    lines, samples = image
    onl, ons = out

    def scalar(s, ln):
        dx, dy = s - 30.0, ln - 28.0
        if dx * dx + dy * dy > limb * limb:
            return None
        os_ = 12.0 + 1.1 * s - 0.3 * ln + k * dx * dx
        ol = 9.0 + 0.35 * s + 1.05 * ln - k * dx * dy
        if not (0.5 <= os_ <= ons + 0.5 and 0.5 <= ol <= onl + 0.5):
            return None
        return os_, ol

    return scalar, vectorise(scalar)


def test_affine_fit_is_least_squares():
    rng = np.random.default_rng(5)
    for _ in range(20):
        os_, ol = rng.uniform(1, 3000, 4), rng.uniform(1, 9000, 4)
        isamp, iline = rng.uniform(1, 5000, 4), rng.uniform(1, 11000, 4)
        coef = np.empty(6)
        assert wi._affine_fit(os_, ol, isamp, iline, coef, *_scratch())
        a = np.stack([os_, ol, np.ones(4)], 1)
        np.testing.assert_allclose(coef[:3], np.linalg.lstsq(a, isamp, rcond=None)[0],
                                   rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(coef[3:], np.linalg.lstsq(a, iline, rcond=None)[0],
                                   rtol=1e-9, atol=1e-9)
    # an exactly rank-deficient system (JAMA tests R's diagonal for exact zeros)
    assert not wi._affine_fit(np.zeros(4), np.array([2.0, 4, 6, 8]),
                              np.ones(4), np.ones(4), np.empty(6), *_scratch())


@pytest.mark.parametrize(("patch", "k"), [(5, 2e-3), (5, 0.08), (9, 2e-3), (3, 0.0)])
def test_forward_patches_match_the_scalar_reference(patch, k):
    # limb (failed corners -> splits), output edges, strong curvature (residual splits),
    # overlapping boxes (the last patch wins): bit-identical to the one-by-one driver.
    scalar, vector = planet(k=k)
    ref_l, ref_s = reference_forward(scalar, (61, 70), (90, 100), patch, patch - 1)
    plan = wi.forward_plan(vector, (61, 70), (90, 100), patch=patch)
    iline, isamp = plan.coordinates((0, 90), (0, 100))
    assert _same(iline, ref_l) and _same(isamp, ref_s)
    assert 0.3 < np.isfinite(iline).mean() < 0.95
    if k > 0.01:
        assert plan.leaf_top.size > 0  # curvature forced splits
    # windows are cut from the same painting
    wl, ws = plan.coordinates((17, 51), (3, 4))
    assert _same(wl, ref_l[17:51, 3:4]) and _same(ws, ref_s[17:51, 3:4])


def test_forward_coordinates_invert_the_transform():
    scalar, vector = planet(k=1e-3)
    plan = wi.forward_plan(vector, (61, 70), (90, 100))
    iline, isamp = plan.coordinates((0, 90), (0, 100))
    ll, ss = np.meshgrid(np.arange(1.0, 91), np.arange(1.0, 101), indexing="ij")
    inside = np.isfinite(iline) & (isamp >= 1) & (isamp <= 70) & (iline >= 1) & (iline <= 61)
    back_s, back_l = vector(isamp[inside], iline[inside])
    ok = np.isfinite(back_s)
    err = np.hypot(back_s[ok] - ss[inside][ok], back_l[ok] - ll[inside][ok])
    assert err.max() < 0.05  # mild curvature: the 5 x 5 affine fits are close


@needs_jit
def test_real_line_scanner_forward_patches(data_dir):
    from csm2map_core.shape.ground import map_to_image

    sensor, shape = _camera(data_dir, "kaguyatc_isd.json")
    grid = _sinusoidal_grid(sensor, shape, "MOON")
    warper = wi.IsisWarper(sensor, shape, grid)
    assert (warper.driver, warper.tile) == ("forward", wi.PATCH_SIZE)
    # the output cuts the footprint: corners fall outside the output and patches split
    cut = grid.subgrid(80, 200, 300, 900)
    lines, samples = sensor.image_size
    for product in (grid, cut):
        warper = wi.IsisWarper(sensor, shape, product)
        win = product.subgrid(product.lines // 2 - 40, 0, 80, product.samples)
        got = warper.window(win)
        xs, ys = win.pixel_centres()
        xx, yy = np.meshgrid(xs, ys)
        el, es = (a.reshape(win.shape) for a in map_to_image(sensor, shape, grid.projection,
                                                               xx, yy))
        inside = (el >= 0) & (es >= 0) & (el <= lines) & (es <= samples)
        with np.errstate(invalid="ignore"):
            ours = ((got.line >= 0) & (got.sample >= 0) & (got.line <= lines)
                    & (got.sample <= samples))
        assert (ours != inside).sum() <= 0.001 * inside.sum()
        both = ours & inside
        err = np.hypot(got.line - el, got.sample - es)[both]
        assert err.max() < 0.01  # 5 x 5 input patches of a smooth camera
    assert warper._plan(cut).leaf_top.size > 0
    # --warp-tile N: the reverse quad tree for any camera (ISIS 3.1 had nothing else)
    assert wi.IsisWarper(sensor, shape, grid, tile=128).driver == "reverse"

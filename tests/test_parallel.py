"""The one parallel model: tiles of the output on threads (grid.parallel), serial kernels.

A window is cut into strips the same way whatever the number of threads, so its pixels
do not depend on it; ISIS's warp gives the same coordinates strip by strip as for the
whole window (its quad tree and patches are anchored to the product, or to the window
when the window is not a part of the product).
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from csm2map_core.grid.parallel import BLOCK, STRIP, blocks, strips, thread_map
from csm2map_core.jit import jit_disabled
from csm2map_core.job.params import Cam2MapParameters
from csm2map_core.job.pipeline import Projector

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "assets" / "demo_frame.cub"
needs_jit = pytest.mark.skipif(jit_disabled(), reason="real camera models need numba JIT")


def _bits(a: np.ndarray) -> np.ndarray:
    return a.view(np.uint32)


@pytest.fixture(scope="module")
def demo():
    return Projector.from_params(Cam2MapParameters(input=DEMO, output=None, isis_style=True))


@pytest.fixture(scope="module")
def pushbroom(tmp_path_factory):
    """The warm-up's line scanner: the demo frame's pixels swept by a pushbroom."""
    from csm2map_core.warmup import _line_scan_isd_file

    isd = _line_scan_isd_file(DEMO, tmp_path_factory.mktemp("ls") / "ls.json")
    return Projector.from_params(Cam2MapParameters(input=DEMO, output=None, isd=isd,
                                                   isis_style=True))


def test_blocks_and_strips_cover_the_grid_once(demo):
    g = demo.grid.subgrid(0, 0, 300, 200)
    seen = np.zeros(g.shape, int)
    for r, c, h, w in blocks(g, size=128):
        assert h <= 128 and w <= 128
        seen[r:r + h, c:c + w] += 1
    assert (seen == 1).all()
    parts = strips(g)
    assert [p.lines for p in parts] == [STRIP, STRIP, 300 - 2 * STRIP]
    assert all(p.samples == g.samples and p.resolution == g.resolution for p in parts)
    assert [p.uly for p in parts] == [g.uly - r * g.resolution for r in (0, STRIP, 2 * STRIP)]
    assert BLOCK % 512 == 0 and BLOCK % STRIP == 0


def test_thread_map_keeps_the_order_and_uses_the_threads():
    names = set()

    def work(k):
        names.add(threading.current_thread().name)
        return k * k

    assert thread_map(work, list(range(40)), 3) == [k * k for k in range(40)]
    assert thread_map(work, [5], 3) == [25]
    assert len(names) > 1


def _viewport(grid, scale: float = 1.7):
    """A window that is not a part of the product (another resolution, an offset)."""
    x0, x1, y0, y1 = grid.bounds
    return grid.window(x0 + 0.1 * (x1 - x0), x1 - 0.05 * (x1 - x0), y0, y1,
                       int(grid.samples / scale))


@needs_jit
@pytest.mark.parametrize("warp", ["exact", "isis"])
@pytest.mark.parametrize("which", ["product", "viewport"])
def test_window_pixels_do_not_depend_on_the_threads(demo, warp, which):
    projector = demo.with_params(warp=warp)
    window = projector.grid if which == "product" else _viewport(projector.grid)
    assert len(strips(window)) >= 3
    one = projector.with_params(jobs=1).project(window)
    two = projector.with_params(jobs=2).project(window)
    assert one.valid.sum() > 100_000
    np.testing.assert_array_equal(_bits(one.values), _bits(two.values))
    np.testing.assert_array_equal(one.special, two.special)
    pieces = [projector.project_piece(s, within=window) for s in strips(window)]
    np.testing.assert_array_equal(_bits(one.values),
                                  _bits(np.concatenate([p.values for p in pieces])))


@needs_jit
@pytest.mark.parametrize("driver", ["reverse", "forward"])
def test_isis_warp_in_strips_equals_the_whole_window(demo, pushbroom, driver):
    """ISIS's drivers are anchored to the product (or to a viewport warped as a product
    of its own): strips give the whole window's coordinates, bit for bit."""
    projector = (demo if driver == "reverse" else pushbroom).with_params(warp="isis")
    assert projector.isis_warper.driver == driver
    for window in (projector.grid, _viewport(projector.grid, 1.3)):
        whole = projector.project_piece(window)
        split = projector.with_params(jobs=2).project(window)
        assert whole.valid.sum() > 50_000
        np.testing.assert_array_equal(_bits(whole.values), _bits(split.values))
        np.testing.assert_array_equal(whole.special, split.special)


@needs_jit
def test_a_window_of_the_product_holds_the_products_pixels(demo):
    # windows that start between the coarse grid's nodes (the viewer's live views, the
    # tracking table's single pixel), and the job's blocks, against the whole product:
    # the same nodes, so the same pixels up to float32 rounding (a window's node map
    # coordinates come from its own corner: they can differ in the last bit)
    from csm2map_core.job.pipeline import project_block

    projector = demo
    grid = projector.grid
    whole = projector.project()

    def same(part, index):
        np.testing.assert_allclose(part.values, whole.values[index], rtol=2.5e-7, atol=0)
        np.testing.assert_array_equal(part.special, whole.special[index])

    for row0, col0, lines, samples in ((5, 7, 301, 257), (130, 3, 1, 1), (37, 411, 90, 2)):
        part = projector.project(grid.subgrid(row0, col0, lines, samples))
        same(part, (slice(row0, row0 + lines), slice(col0, col0 + samples)))
    for r, c, h, w in blocks(grid):
        same(project_block(projector, 1, (r, c, h, w)), (slice(r, r + h), slice(c, c + w)))
    # before, a window between the nodes interpolated from other nodes
    off = projector.project_piece(grid.subgrid(5, 7, 301, 257))
    assert np.nanmax(np.abs(off.values - whole.values[5:306, 7:264])) > 1e-4


@pytest.mark.parametrize("step", [0, 3, 48, 256])
def test_the_step_is_a_power_of_two_that_blocks_start_on(step):
    from csm2map_core.errors import OptionError

    with pytest.raises(OptionError, match=f"--step {step}: use a power of two from 1 to 128"):
        Cam2MapParameters(input=DEMO, output=None, step=step)

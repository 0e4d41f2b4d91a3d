"""A whole product in memory-sized pieces: the blocks ``run_csm2map`` writes, one by one.

For callers that need every pixel of the product but not a file (the viewer's exact
overviews): the same blocks (``BLOCK`` pixels square, row-major) give the same pixels as
the job, since a block's coarse grid starts at its own corner.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

# The job's own block list and block projection, so that the pixels are the file's.
from ..grid.parallel import BLOCK, blocks
from .pipeline import project_block

if TYPE_CHECKING:
    from .pipeline import Projected, Projector

__all__ = ["iter_blocks", "block_count"]


def block_count(projector: Projector, size: int = BLOCK) -> int:
    """How many blocks :func:`iter_blocks` yields (for a progress bar)."""
    return len(blocks(projector.grid, size))


def iter_blocks(projector: Projector, band: int = 1, size: int = BLOCK
                ) -> Iterator[tuple[int, int, Projected]]:
    """``(row0, col0, projected block)`` over ``projector.grid``, as ``run_csm2map``
    computes them (``projector.as_data`` gives the values its GeoTIFF holds)."""
    for block in blocks(projector.grid, size):
        yield block[0], block[1], project_block(projector, band, block)

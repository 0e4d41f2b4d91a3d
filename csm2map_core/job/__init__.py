"""Stage 10, the job: cam2map's parameters -> a product on disk.

In: cam2map's parameters (ISIS ``key=value`` names or GNU options, as
:class:`Cam2MapParameters`). Out: a :class:`Projector` that projects any window of
the output grid (cube -> ISD -> camera -> grid -> warp -> resample), and
:func:`run_csm2map`, which projects the whole grid block by block and writes it.

Also :func:`project`, the product as a lazy xarray DataArray (dask chunks = output
blocks), and :func:`run_batch`, many jobs on dask.distributed (one task per cube).

Modules: ``params`` (the parameters and their defaults), ``pipeline`` (the projector
and the block-by-block job), ``blocks`` (the job's blocks in memory, one by one),
``lazy_array`` (the lazy xarray product), ``batch`` (the batch engine),
``completion`` (when a batch may skip a product), ``footprintinit`` (``isistools
footprintinit``: a cube's footprint computed and written into it).
"""

from .._lazy import lazy_exports

_EXPORTS = {
    "params": ("Cam2MapParameters", "INTERP_ALIASES"),
    "pipeline": ("Projector", "Projected", "JobReport", "run_csm2map", "dry_run"),
    "lazy_array": ("project", "project_dataset", "ProjectorSpec"),
    "batch": ("BatchItem", "BatchReport", "run_batch", "batch_client"),
    "completion": ("is_complete",),
    "blocks": ("iter_blocks", "block_count"),
    "footprintinit": ("footprintinit", "FootprintReport", "write_footprint"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)

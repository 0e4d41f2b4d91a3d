"""When a batch may skip a product: it is complete, and it is this job's.

The writers commit each file by a rename, so a final name never holds half a file; but
a product is a raster *and* its ``.pvl`` sidecar, renamed one after the other, and a
file of the same name may come from another job (other parameters, an older input).
So, after a product is committed, the batch writes a marker beside it,
``.NAME.done.json``, holding a digest of the job (csm2map's version, every parameter,
the input file's size and time) and the size and time of each file of the product. A
product is complete when the marker is there, names the same job, and every file still
has the size and time the marker holds: a killed worker, a product of other parameters,
a file copied over or cut short all fail that test, and the product is made again.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import replace
from pathlib import Path

from .._version import __version__
from ..writers import sidecar_path, temporaries
from .params import Cam2MapParameters

__all__ = ["product_files", "marker_path", "job_digest", "is_complete", "mark_complete",
           "remove_leftovers"]

log = logging.getLogger(__name__)


def product_files(params: Cam2MapParameters) -> list[Path]:
    """The files ``run_csm2map`` commits for ``params``: the output, and the sidecar of a
    GeoTIFF or COG."""
    if params.output is None:
        return []
    if params.output_format == "isis":
        return [params.output]
    return [params.output, sidecar_path(params.output)]


def marker_path(output: Path) -> Path:
    """The completion marker of ``output`` (hidden, beside it)."""
    return output.with_name(f".{output.name}.done.json")


def _state(path: Path) -> list[int] | None:
    try:
        stat = path.stat()
    except OSError:
        return None
    return [stat.st_size, stat.st_mtime_ns]


def job_digest(params: Cam2MapParameters) -> str:
    """What makes the product what it is: version, parameters, the input file's state.

    The thread count and ``--validate`` do not change pixels and are left out.
    """
    job = replace(params, jobs=None, validate=False)
    text = json.dumps([__version__, repr(job), _state(params.input)])
    return hashlib.sha256(text.encode()).hexdigest()


def is_complete(params: Cam2MapParameters) -> bool:
    """True when the product of ``params`` is on disk, whole, and made by this same job."""
    marker = marker_path(params.output_path)
    try:
        record = json.loads(marker.read_text())
    except (OSError, ValueError):
        return False
    files = {str(p): _state(p) for p in product_files(params)}
    return (isinstance(record, dict) and record.get("job") == job_digest(params)
            and record.get("files") == files and None not in files.values())


def mark_complete(params: Cam2MapParameters) -> Path:
    """Write the marker of a product just committed (temporary name, then rename)."""
    marker = marker_path(params.output_path)
    record = {"job": job_digest(params),
              "files": {str(p): _state(p) for p in product_files(params)}}
    tmp = marker.with_name(f"{marker.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    os.replace(tmp, marker)
    return marker


def remove_leftovers(params: Cam2MapParameters) -> list[Path]:
    """Before (re)making a product: remove the temporaries a killed writer left and the
    old marker (the product is not complete until this run says so)."""
    removed = [marker_path(params.output_path)]  # its own temporaries are the output's
    for path in product_files(params):
        removed += temporaries(path)
    gone = []
    for path in removed:
        try:
            path.unlink()
            gone.append(path)
        except FileNotFoundError:
            continue
    if gone:
        log.info("removed leftovers of an earlier run: %s", ", ".join(map(str, gone)))
    return gone

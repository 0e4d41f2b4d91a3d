"""Which camera a cube is projected through, and where it came from.

As ISIS's CameraFactory does, a cube that carries a CSMState blob (ISIS csminit, jigsaw
on CSM cubes, ASP's ``--update-isis-cubes-with-csm-state``) is seen through that state,
never through SPICE. Given files win over the cube: ``--state FILE`` first, then
``--isd FILE``; otherwise the blob, otherwise an ISD built from the cube's SPICE (its
tables, or kernels). :class:`CameraSource` also carries what a product records of it
(docs/csm_state.md, "Provenance").
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import OptionError, StateError
from .base import SensorModel
from .state import CsmState, parse_state, read_state, sensor_from_state

__all__ = ["CameraSource", "camera_for_cube", "cube_state"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CameraSource:
    """A cube's camera: the sensor model and what it was built from.

    ``kind``: ``state`` (a CSMState blob in the cube), ``state file``, ``isd file``,
    ``tables`` (spiceinit's SPICE tables) or ``kernels``. ``path`` is the file (the cube
    itself for a blob, tables or kernels); ``state`` the CSM state when there is one;
    ``isd`` the ISD when one was built or given (band 1's); ``kernels`` the kernels named.
    ``band_sensors``: the camera of every band, band 1 first, where the cube's bands have
    more than one geometry (ISIS's band-dependent cameras, docs/bands.md), else empty:
    ``sensor`` then serves every band.
    """

    sensor: SensorModel
    kind: str
    path: Path
    model_name: str
    state: CsmState | None = None
    isd: dict[str, Any] | None = field(default=None, repr=False)
    kernels: tuple[str, ...] = ()
    band_sensors: tuple[SensorModel, ...] = field(default=(), repr=False)

    @property
    def digest(self) -> str:
        """SHA-256 of the state's text, or of the ISD's sorted JSON."""
        if self.state is not None:
            return self.state.digest
        text = json.dumps(self.isd, sort_keys=True, default=str)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def adjusted_parameters(self) -> dict[str, float]:
        """The state's non-zero adjustable parameters (empty without a state)."""
        return {} if self.state is None else self.state.adjusted_parameters()

    def summary(self) -> str:
        """One line: ``CSM state, model X, adjusted parameters: ...`` and the like."""
        if self.state is None:
            what = {"tables": "SPICE tables", "kernels": "NAIF kernels",
                    "isd file": f"ISD {self.path}"}[self.kind]
            return f"{what}, model {self.model_name}"
        where = "CSM state" if self.kind == "state" else f"CSM state file {self.path}"
        adjusted = self.adjusted_parameters()
        params = ", ".join(f"{k} = {v:.6g}" for k, v in adjusted.items()) or "none"
        return f"{where}, model {self.model_name}, adjusted parameters: {params}"


def cube_state(cube: Any) -> CsmState | None:
    """The CSM state a cube's CSMState blob holds, or None (one-line errors for a
    truncated or damaged blob)."""
    found = cube.csm_state()
    if found is None:
        return None
    raw, keywords = found
    state = parse_state(raw, f"{cube.path} (CSMState blob)")
    named = keywords.get("ModelName")
    if named and str(named) != state.model_name:
        raise StateError(f"{cube.path}: the CSMState blob's ModelName {named!r} differs from "
                         f"its state's m_modelName {state.model_name!r}; run csminit again")
    return state


def camera_for_cube(cube: Any, *, isd: str | os.PathLike[str] | None = None,
                    state: str | os.PathLike[str] | None = None,
                    kernels: Sequence[str | os.PathLike[str]] | None = None,
                    backend: str = "native") -> CameraSource:
    """The camera of an open cube (see the module docstring for the order); ``backend``
    is the ISD builder's (``native`` or ``ale``) for a cube seen through its SPICE."""
    from ..isd.builder import band_isds, isd_from_cube, isd_route, load_isd
    from . import sensor_from_isd

    if isd is not None and state is not None:
        raise OptionError("give --isd or --state, not both")
    if state is not None or (isd is None and cube.csm_state() is not None):
        st = read_state(state) if state is not None else cube_state(cube)
        assert st is not None
        _check_size(st, cube)
        kind = "state file" if state is not None else "state"
        return CameraSource(sensor_from_state(st), kind,
                            Path(state) if state is not None else cube.path,
                            st.model_name, state=st)
    if isd is not None:
        data = load_isd(isd)
        return CameraSource(sensor_from_isd(data), "isd file", Path(isd),
                            str(data.get("name_model")), isd=data)
    explicit = [Path(os.fspath(k)) for k in kernels or []]
    if backend == "native":
        isds = band_isds(cube.path, kernels=explicit or None)
    else:
        isds = [isd_from_cube(cube.path, kernels=explicit or None, backend=backend)]
    models: dict[int, SensorModel] = {}  # one model per distinct ISD (bands share theirs)
    sensors = tuple(models.setdefault(id(data), sensor_from_isd(data)) for data in isds)
    if len(models) > 1:
        log.info("%s: %d bands, %d geometries: each band is projected with its own",
                 cube.path, len(sensors), len(models))
    route = isd_route(cube, explicit)
    return CameraSource(sensors[0], "tables" if route == "tables" else "kernels",
                        cube.path, str(isds[0].get("name_model")), isd=isds[0],
                        kernels=tuple(str(k) for k in explicit),
                        band_sensors=sensors if len(models) > 1 else ())


def _check_size(state: CsmState, cube: Any) -> None:
    _, lines, samples = cube.shape
    try:
        want = state.image_size
    except (TypeError, ValueError):
        raise StateError(f"{state.source}: m_nLines / m_nSamples are not numbers") from None
    if want != (lines, samples):
        raise StateError(f"{state.source}: the state is of a {want[1]} x {want[0]} image "
                         f"(samples x lines), {cube.path} is {samples} x {lines}; give the "
                         "state of this cube")

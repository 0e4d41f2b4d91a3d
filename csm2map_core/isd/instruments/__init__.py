"""ISD builders, one small module per instrument family, and their registry.

:func:`find_builder` picks the builder for a cube from its Instrument group's
SpacecraftName and InstrumentId (case and ``_``/space insensitive); frame cameras
that no module names fall back to the generic frame builder when their cube carries
what it needs (:func:`csm2map_core.isd.instruments.frame_isd.accepts`). Instruments in
:data:`UNSUPPORTED` raise :class:`UnsupportedInstrumentError` with the reason; anything
else raises it listing what is supported. :func:`lookup` is the one look-up of both
tables (``cube-info`` asks it too). Every module satisfies :class:`Driver`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from ...errors import UnsupportedInstrumentError
from . import apollo_metric as _apollo
from . import cassini_iss as _cassini
from . import chandrayaan1_m3 as _m3
from . import chandrayaan2 as _ch2
from . import clementine as _clementine
from . import ctx as _ctx
from . import dawn_fc as _dawn
from . import frame_isd as _frame
from . import galileo_ssi as _galileo
from . import hayabusa as _hayabusa
from . import hayabusa2_onc as _onc
from . import hirise as _hirise
from . import junocam as _juno
from . import kaguya as _kaguya
from . import lro_nac as _lro
from . import lro_wac as _lro_wac
from . import lunar_orbiter as _lo
from . import mariner10 as _mariner10
from . import mdis as _mdis
from . import mex_hrsc as _hrsc
from . import mex_hrsc_src as _src
from . import mgs_moc as _moc
from . import mro_marci as _marci
from . import near_msi as _msi
from . import nh_lorri as _lorri
from . import nh_mvic_frame as _mvic_frame
from . import nh_mvic_tdi as _mvic_tdi
from . import osirisrex as _osirisrex
from . import tgo_cassis as _cassis
from . import themis_ir as _themis_ir
from . import themis_vis as _themis_vis
from . import viking_vis as _viking
from . import voyager as _voyager
from .base import BuildContext

__all__ = ["Builder", "BuildContext", "Driver", "find_builder", "lookup",
           "supported_instruments", "REGISTRY", "UNSUPPORTED"]


class Driver(Protocol):
    """What an instrument module provides (each module of this package is one)."""

    @property
    def DESCRIPTION(self) -> str:
        """The family's name in messages and ``cube-info``."""

    @property
    def KEYS(self) -> Sequence[tuple[str, str]]:
        """The (SpacecraftName, InstrumentId) pairs of its labels."""

    def build(self, ctx: BuildContext) -> dict[str, Any]:
        """The camera part of the ISD (the builder adds the states)."""
        ...


@dataclass(frozen=True)
class Builder:
    """One instrument family: its name for messages, its ISD function, and whether ISIS's
    camera changes its geometry with the band (``IsBandIndependent`` false: one ISD per
    cube band, ``BuildContext.band``)."""

    description: str
    build: Callable[[BuildContext], dict[str, Any]]
    band_dependent: bool = False


def _norm(text: Any) -> str:
    return " ".join(str(text or "").replace("_", " ").upper().split())


#: Families on the table route of real cubes (ISIS's and ale's test cubes).
TABLE_FAMILIES: tuple[Driver, ...] = (_ctx, _lro, _galileo, _mdis, _osirisrex, _cassis)
#: Line-scan families (both routes; kernel cases of the instrument test set).
LINE_SCAN_FAMILIES: tuple[Driver, ...] = (_ch2, _kaguya, _m3, _hirise, _moc, _hrsc,
                                          _mvic_tdi, _themis_ir)
#: Frame-camera families (both routes; kernel cases of the instrument test set).
FRAME_FAMILIES: tuple[Driver, ...] = (_clementine, _voyager, _msi, _onc, _hayabusa, _dawn,
                                      _lo, _apollo, _src, _lorri, _juno, _mariner10,
                                      _viking, _cassini, _mvic_frame)
#: Push-frame families (usgscsm's push-frame model, camera/pushframe.py).
PUSH_FRAME_FAMILIES: tuple[Driver, ...] = (_lro_wac, _themis_vis, _marci)

REGISTRY: dict[tuple[str, str], Builder] = {
    (_norm(spacecraft), _norm(instrument)): Builder(
        module.DESCRIPTION, module.build, getattr(module, "BAND_DEPENDENT", False))
    for module in TABLE_FAMILIES + LINE_SCAN_FAMILIES + FRAME_FAMILIES + PUSH_FRAME_FAMILIES
    for spacecraft, instrument in module.KEYS
}

GENERIC_FRAME = Builder(_frame.DESCRIPTION, _frame.build)

#: Instruments csm2map knows and has no driver for, and why (none is also in REGISTRY;
#: none today: every push-frame camera ISIS models has a driver).
UNSUPPORTED: dict[tuple[str, str], str] = {}


def lookup(spacecraft: Any, instrument_id: Any) -> Builder | str | None:
    """The driver registered for a SpacecraftName / InstrumentId pair, else the reason
    csm2map cannot model an instrument it knows (a str), else None (unknown)."""
    key = (_norm(spacecraft), _norm(instrument_id))
    return REGISTRY.get(key) or UNSUPPORTED.get(key)


def supported_instruments() -> list[str]:
    """Human-readable list of what :func:`find_builder` accepts."""
    names = sorted({b.description for b in REGISTRY.values()})
    return names + [f"generic {GENERIC_FRAME.description}"]


def find_builder(spacecraft: Any, instrument_id: Any, ctx: BuildContext | None = None,
                 name: str = "") -> Builder:
    """The builder for a SpacecraftName / InstrumentId pair (see module doc); ``name``
    names the cube in messages."""
    found = lookup(spacecraft, instrument_id)
    if isinstance(found, Builder):
        return found
    if found is not None:
        raise UnsupportedInstrumentError(f"{name}: {found}")
    if ctx is not None and _frame.accepts(ctx):
        return GENERIC_FRAME
    raise UnsupportedInstrumentError(
        f"{name}: no ISD builder for SpacecraftName = {spacecraft!r}, InstrumentId = "
        f"{instrument_id!r}; supported: {'; '.join(supported_instruments())}; "
        "or let ale build it (--isd-backend ale, where ale is installed) or pass an ISD "
        "made elsewhere with --isd"
    )

"""The csm2map settings a page changes live, and what they are compared as: two parts.

:class:`SettingsPanel` holds cam2map's and csm2map's settings that re-project
(interpolation, coarse grid, warp, shape model, clip). A change is checked by the
engine (``Projector.with_params``, the checks ``isistools csm2map`` makes); a refused
one leaves the settings in force, puts the widgets (and so the link) back to them, and
says why in ``error`` until a setting is accepted. DEMs are offered by name: only the
files the command line allowed (``viewer.paths``).

:class:`ComparisonSettings` holds the tolerance and how csm2map's values meet the
reference (as the reference's pixel type would store them, or as float32).
"""

from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING, Any

import panel as pn
import param

from csm2map_core.errors import Csm2MapError

from .jobs import later
from .product import FLOAT32, CompareAs
from .scales import FULL, LABEL

if TYPE_CHECKING:
    from csm2map_core.job.params import Cam2MapParameters

    from .data import ViewerData

__all__ = ["SettingsPanel", "ComparisonSettings", "STEPS", "WARP_TILES"]

log = logging.getLogger(__name__)

#: Coarse-grid steps offered (pixels between exactly projected grid nodes).
STEPS = (1, 2, 4, 8, 16, 32, 64, 128)
#: ISIS warp start tiles offered ("ISIS default": what modern cam2map picks).
WARP_TILES = ("ISIS default", 4, 8, 16, 32, 64, 128)
_BUILT_IN_SHAPES = ("auto", "ellipsoid")


class SettingsPanel(pn.viewable.Viewer):
    """The settings that re-project; ``projector`` is the projector they give, the one
    in force (None when the cube cannot be projected)."""

    interp = param.Selector(default="bicubic", objects=["nearest", "bilinear", "bicubic"],
                            doc="Interpolation of the csm2map projection")
    step = param.Selector(default=16, objects=list(STEPS),
                          doc="Coarse-grid step (px): the sensor model is evaluated every "
                              "step pixels and interpolated between")
    dense = param.Boolean(default=False, doc="Evaluate the sensor model at every pixel")
    warp = param.Selector(default="exact", objects=["exact", "isis"],
                          doc="exact: every pixel to 0.01 px; isis: ISIS's ProcessRubberSheet "
                              "approximations (its products, pixel for pixel)")
    warp_tile = param.Selector(default="ISIS default", objects=list(WARP_TILES),
                               doc="With warp isis: the reverse driver's start tile (128 "
                                   "reproduces ISIS 3.1)")
    clip_to_footprint = param.Boolean(default=False,
                                      doc="Null the pixels outside the footprint polygon")
    shape_model = param.Selector(default="auto", objects=list(_BUILT_IN_SHAPES),
                                 doc="auto (the label's ShapeModel), ellipsoid, or a DEM the "
                                     "viewer was started with (--dem, --dem-dir)")
    projector = param.Parameter(default=None, precedence=-1,
                                doc="The projector of the settings in force")
    error = param.String(default="", precedence=-1, doc="Why the last change was refused")

    def __init__(self, data: ViewerData, **params: Any) -> None:
        self.data = data
        base = data.projector
        names = data.dems.names()
        self.param.shape_model.objects = [*_BUILT_IN_SHAPES, *names]
        start: dict[str, Any] = {}
        if base is not None:
            s = base.params
            if int(s.step) not in self.param.step.objects:
                self.param.step.objects = sorted([*self.param.step.objects, int(s.step)])
            start = self._values(s)
            if start["shape_model"] not in self.param.shape_model.objects:
                self.param.shape_model.objects = [*self.param.shape_model.objects,
                                                  start["shape_model"]]
        super().__init__(**{**start, **params})
        self.projector = base
        self._apply()  # settings given to the constructor (a link) win over the input's

    def _values(self, s: Cam2MapParameters) -> dict[str, Any]:
        """The widget values of parameters ``s``."""
        shape = str(s.shape_model)
        if shape.lower() not in _BUILT_IN_SHAPES:
            shape = self.data.dems.name_of(shape) or shape
        tile = s.warp_tile if s.warp_tile in WARP_TILES else "ISIS default"
        return {"interp": s.interp, "step": int(s.step), "dense": s.dense, "warp": s.warp,
                "warp_tile": tile, "clip_to_footprint": s.clip_to_footprint,
                "shape_model": shape.lower() if shape.lower() in _BUILT_IN_SHAPES else shape}

    def _wanted(self) -> dict[str, Any]:
        """The engine's parameters for the widget values (a DEM name -> its path)."""
        shape = self.shape_model
        if shape not in _BUILT_IN_SHAPES:
            shape = str(self.data.dems.resolve(shape))
        tile = None if self.warp != "isis" or self.warp_tile == "ISIS default" \
            else int(self.warp_tile)
        return {"interp": self.interp, "step": int(self.step), "dense": self.dense,
                "warp": self.warp, "warp_tile": tile,
                "clip_to_footprint": self.clip_to_footprint, "shape_model": shape}

    @param.depends("interp", "step", "dense", "warp", "warp_tile", "clip_to_footprint",
                   "shape_model", watch=True)
    def _apply(self) -> None:
        current = self.projector
        if current is None:
            return
        if self._values(current.params) == self._shown():
            return  # the settings in force (also: a roll-back that just happened)
        try:
            new = self.data.projector.with_params(**self._wanted())
        except Csm2MapError as exc:
            log.warning("settings refused: %s", exc)
            self.error = (f"Setting refused: {type(exc).__name__}: {exc} — the previous "
                          "settings stay in force.")
            later(self.param.update, **self._values(current.params))
            return
        self.error = ""
        self.projector = new

    def _shown(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("interp", "step", "dense", "warp", "warp_tile",
                                              "clip_to_footprint", "shape_model")}

    @property
    def params_in_force(self) -> Cam2MapParameters | None:
        """The csm2map parameters of the settings in force."""
        return None if self.projector is None else self.projector.params

    def __panel__(self) -> pn.viewable.Viewable:
        w, p = pn.widgets, self.param
        off = self.data.projector is None
        no_fp = not self.data.has_footprint
        clip_doc = ("no footprint: the cube has no Polygon blob and none can be computed "
                    "from its camera" if no_fp else p.clip_to_footprint.doc)
        widgets = [
            w.Select.from_param(p.interp, name="Interpolation", disabled=off,
                                css_classes=["csm2map-interp"], **FULL),
            w.Select.from_param(p.step, name="Coarse-grid step (px)", disabled=off,
                                css_classes=["csm2map-step"], **FULL),
            w.Checkbox.from_param(p.dense, name="Dense (every pixel exact)",
                                  css_classes=["csm2map-dense"], disabled=off),
            w.RadioButtonGroup.from_param(p.warp, name="Warp", disabled=off,
                                          css_classes=["csm2map-warp"], **FULL),
            w.Select.from_param(p.warp_tile, name="ISIS warp start tile (px)",
                                disabled=off, css_classes=["csm2map-warp-tile"],
                                visible=pn.bind(lambda v: v == "isis", p.warp), **FULL),
            w.Checkbox.from_param(p.clip_to_footprint, name="Clip to footprint",
                                  css_classes=["csm2map-clip"], disabled=off or no_fp),
            w.Select.from_param(p.shape_model, name="Shape model", disabled=off,
                                css_classes=["csm2map-shape"], **FULL),
        ]
        if no_fp and not off:
            widgets.insert(6, pn.pane.HTML(f"<small>{clip_doc}</small>", margin=(0, 6),
                                           styles={"color": "#777"}))
        if len(self.param.shape_model.objects) <= len(_BUILT_IN_SHAPES):
            widgets.append(pn.pane.HTML(
                "<small>DEMs: start the viewer with --dem DEM.cub or --dem-dir DIR to offer "
                "them here.</small>", margin=(0, 6), styles={"color": "#777"}))
        return pn.Column(*widgets, sizing_mode="stretch_width", margin=0)


class ComparisonSettings(pn.viewable.Viewer):
    """The tolerance of "agree" and what csm2map's values are compared as."""

    tolerance = param.Number(default=1.0, bounds=(0, None),
                             doc="|difference| (DN) up to which the mask says 'agree'")
    compare_as = param.Selector(default="float32", objects=["float32"],
                                doc="Compare csm2map's values as the reference's pixel type "
                                    "would store them (like for like), or as float32")
    error = param.String(default="", precedence=-1, doc="Why a typed value was refused")

    def __init__(self, data: ViewerData, **params: Any) -> None:
        ref = data.reference
        self._stored = CompareAs.stored_like(ref) if ref is not None and ref.integer else None
        if self._stored is not None:
            self.param.compare_as.objects = [self.stored_label, "float32"]
            default = self.stored_label if data.compare_default().stored else "float32"
            params = {"compare_as": default, **params}
        self.has_reference = ref is not None
        super().__init__(**params)

    @property
    def stored_label(self) -> str:
        """The choice "as the reference stores DNs" (its pixel type named)."""
        return f"as {self._stored.pixel_type}" if self._stored is not None else "float32"

    @property
    def mode(self) -> CompareAs:
        """The comparison chosen."""
        return self._stored if self._stored is not None and \
            self.compare_as == self.stored_label else FLOAT32

    def set_tolerance(self, value: Any) -> bool:
        """Take a tolerance typed by the user: a number of DN >= 0, else an error that
        says so (the tolerance stays). Returns True when taken."""
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = float("nan")
        if not (math.isfinite(v) and v >= 0):
            self.error = (f"Tolerance {value} DN ignored: it must be a number ≥ 0 DN "
                          f"(kept {self.tolerance:g} DN).")
            return False
        self.error = ""
        self.tolerance = v
        return True

    def _tolerance_widget(self) -> pn.widgets.FloatInput:
        """Without bounds: what is typed is checked (``set_tolerance``) and a refused
        value goes back to the one in use."""
        widget = pn.widgets.FloatInput(**{LABEL: "Tolerance (DN)"}, value=self.tolerance,
                                       step=0.5, css_classes=["csm2map-tolerance"],
                                       disabled=not self.has_reference, **FULL)

        def typed(event) -> None:
            if event.new == self.tolerance:
                return
            if event.new is None or not self.set_tolerance(event.new):
                widget.value = self.tolerance

        widget.param.watch(typed, "value")
        self.param.watch(lambda e: setattr(widget, "value", e.new), "tolerance")
        return widget

    def __panel__(self) -> pn.viewable.Viewable:
        self.tolerance_widget = self._tolerance_widget()
        compare = pn.widgets.RadioButtonGroup.from_param(
            self.param.compare_as, name="Compare csm2map", css_classes=["csm2map-compare-as"],
            disabled=self._stored is None, **FULL)
        return pn.Column(self.tolerance_widget, pn.pane.HTML(
            "<small>Compare csm2map's values</small>", margin=(0, 6)), compare,
            sizing_mode="stretch_width", margin=0)

"""What is drawn over the map panes, and the mask's colours: a part of the page.

The footprint (read from the cube's Polygon blob, or computed from the camera: the page
says which), the lat/lon grid, the coarse-grid or ISIS warp-tile lines on the difference
pane (where they are at least a few screen pixels apart), the saturated pixels' colour
in the difference pane, and the mask palette (the standard one or a colour-blind-safe
one).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import panel as pn
import param

from . import figures as F
from .geometry import geometry_rings
from .panes import graticule, lattice_lines, patch_lines
from .scales import FULL
from .views import saturated

if TYPE_CHECKING:
    from .data import ViewerData
    from .mapview import MapView
    from .raw_pane import RawPane

__all__ = ["Overlays", "MIN_LINE_GAP_PX"]

#: Lattice lines closer than this on screen are not drawn.
MIN_LINE_GAP_PX = 4


class Overlays(pn.viewable.Viewer):
    """The overlays and the mask palette of ``map_view`` (and the raw pane)."""

    show_footprint = param.Boolean(default=True, doc="Draw the footprint polygon")
    show_graticule = param.Boolean(default=True, doc="Draw lines of latitude and longitude")
    show_lattice = param.Boolean(default=False,
                                 doc="On the difference pane: the coarse grid's cells "
                                     "(--warp exact) or ISIS's warp tiles / patches "
                                     "(--warp isis), where the difference's block pattern "
                                     "comes from")
    mark_saturated = param.Boolean(default=True,
                                   doc="Colour saturated pixels in the difference pane")
    palette = param.Selector(default="standard", objects=list(F.PALETTES),
                             doc="Mask colours: standard, or colour-blind safe (Okabe-Ito)")
    lattice_note = param.String(default="", precedence=-1)

    def __init__(self, data: ViewerData, map_view: MapView, raw: RawPane, **params: Any):
        if not data.has_footprint:
            params = {"show_footprint": False, **params}
        super().__init__(**params)
        self.data, self.map_view, self.raw = data, map_view, raw
        self._graticule = None
        self._footprint = {"xs": [], "ys": []}
        if data.grid is not None:
            xs, ys, labels = graticule(data.grid)
            self._graticule = ({"xs": xs, "ys": ys},
                               {"x": [a for a, _, _ in labels],
                                "y": [b for _, b, _ in labels],
                                "text": [t for _, _, t in labels]})
            if data.has_footprint:
                rings = geometry_rings(data.footprint)
                self._footprint = {"xs": [r[:, 0] for r in rings],
                                   "ys": [r[:, 1] for r in rings]}
        self.legend = None
        diff = map_view.figures.get("difference")
        if diff is not None:
            ref = map_view.ref_name
            self.legend = F.legend_label(
                f"saturated on a side (compared at its saturation DN, e.g. {ref} Hrs as 255)")
            diff.add_layout(self.legend)
        self._draw()
        self._palette()
        map_view.param.watch(lambda _e: (self._lattice(), self._saturated()), "result")

    @property
    def footprint_origin(self) -> str:
        """Where the footprint comes from, for the page."""
        if not self.data.has_footprint:
            return "no footprint polygon"
        if self.data.footprint_source == "computed":
            return "computed from the camera, not read from the cube"
        return "read from the cube's Polygon blob"

    @param.depends("show_footprint", "show_graticule", watch=True)
    def _draw(self) -> None:
        maps = self.map_view.maps
        if self._graticule is not None:
            maps.graticule.data = self._graticule[0] if self.show_graticule else \
                {"xs": [], "ys": []}
            maps.graticule_labels.data = (self._graticule[1] if self.show_graticule
                                          else {"x": [], "y": [], "text": []})
        maps.footprint.data = self._footprint if self.show_footprint else {"xs": [], "ys": []}
        if self.raw.fig is not None:
            pieces = self.data.image_footprint if self.show_footprint and \
                self.data.image_footprint else []
            self.raw.set_footprint(pieces)

    @param.depends("mark_saturated", watch=True)
    def _saturated(self) -> None:
        fig = self.map_view.figures.get("difference")
        if fig is None:
            return
        # Drawn only over a view that has saturated pixels: an image fewer to colour and
        # paint per view otherwise (the page's time to show a pan or zoom).
        r = self.map_view.result
        some = r is None or r.cls is None or bool(saturated(r.cls).any())
        for renderer in fig.renderers:
            if renderer.name == "saturated":
                renderer.visible = self.mark_saturated and some
        self.legend.visible = self.mark_saturated

    @param.depends("palette", watch=True)
    def _palette(self) -> None:
        colors = F.PALETTES[self.palette]
        mv = self.map_view
        mv.class_mapper.palette = F.class_palette(colors)
        mv.saturation_mapper.palette = F.saturation_palette(colors[5])
        bar = mv.class_bar
        if bar is not None:
            bar.color_mapper.palette = list(colors[1:])
        if self.legend is not None:
            self.legend.text_color = colors[5] if self.palette != "standard" else "#006000"

    @property
    def colors(self) -> tuple[str, ...]:
        """The mask colours in use."""
        return F.PALETTES[self.palette]

    @param.depends("show_lattice", watch=True)
    def _lattice(self) -> None:
        mv = self.map_view
        r = mv.result
        lines: tuple[list[np.ndarray], list[np.ndarray]] = ([], [])
        note = ""
        projector = mv.projector
        if self.show_lattice and r is not None and projector is not None:
            s = projector.params
            g = self.data.grid
            px = mv.metres_per_screen_px() or g.resolution
            if s.warp == "exact":
                spacing, what = (1 if s.dense else int(s.step)), "coarse-grid cells"
            else:
                warper = projector.isis_warper
                spacing, what = warper.tile, f"ISIS {warper.driver}-driver tiles"
            if s.warp == "isis" and projector.isis_warper.driver == "forward":
                lattice = projector.isis_warper.patch_lattice()
                lines = patch_lines(g, *lattice, r.bounds)
                what = "ISIS forward patches"
            elif spacing * g.resolution / px >= MIN_LINE_GAP_PX:
                lines = lattice_lines(g, r.bounds, spacing)
            if not lines[0]:
                note = f"{what} too dense to draw here: zoom in"
            else:
                note = f"drawn: {what}" + (f" ({spacing} px)" if "patches" not in what else "")
        if lines[0] or mv.maps.lattice.data["xs"]:  # off stays off without a message per view
            mv.maps.lattice.data = {"xs": lines[0], "ys": lines[1]}
        self.lattice_note = note

    def __panel__(self) -> pn.viewable.Viewable:
        w, p = pn.widgets, self.param
        no_fp = not self.data.has_footprint
        computed = self.data.footprint_source == "computed"
        fp_name = "Footprint overlay" + ("" if no_fp else " (computed, not read)" if computed
                                         else " (from the cube)")
        return pn.Column(
            w.Checkbox.from_param(p.mark_saturated, name="Mark saturated pixels"),
            w.Checkbox.from_param(p.show_footprint, name=fp_name, disabled=no_fp,
                                  css_classes=["csm2map-footprint"]),
            w.Checkbox.from_param(p.show_graticule, name="Lat/lon grid"),
            w.Checkbox.from_param(p.show_lattice, name="Coarse grid / ISIS warp tiles",
                                  css_classes=["csm2map-lattice"]),
            pn.pane.HTML(p.lattice_note, margin=(0, 6), styles={"font-size": "11px",
                                                                 "color": "#777"}),
            w.Select.from_param(p.palette, name="Mask colours", css_classes=["csm2map-palette"],
                                **FULL),
            sizing_mode="stretch_width", margin=0)

"""The page's downloads: a part that turns what the page shows into files
(``viewer.export`` writes them): the view as a PNG (the panes as on screen, with
titles, colour bars and km axes, at screen size or twice that), and the comparison as
GeoTIFFs (the difference, float32; the mask and saturation bits, uint8) of the view's
pixels or of the whole product."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING, Any

import numpy as np
import panel as pn
import param

from . import export as X
from .scales import FULL

if TYPE_CHECKING:
    from .ab import ABCompare
    from .data import ViewerData
    from .mapview import MapView
    from .overlays import Overlays
    from .raw_pane import RawPane
    from .scales import DifferenceScale, GreyStretch

__all__ = ["Downloads"]


class Downloads(pn.viewable.Viewer):
    """The downloads of one session's page."""

    scope = param.Selector(default="view", objects=["view", "whole product"],
                           doc="GeoTIFFs of the view's pixels or of the whole product")
    scale = param.Selector(default="screen", objects=["screen", "2x"],
                           doc="The PNG at the panes' screen size, or twice that")
    error = param.String(default="", precedence=-1, doc="Why the last download is empty")

    def __init__(self, data: ViewerData, map_view: MapView, grey: GreyStretch,
                 diff: DifferenceScale, overlays: Overlays, ab: ABCompare | None,
                 raw: RawPane, tolerance: Any, dark: bool = False, **params: Any) -> None:
        super().__init__(**params)
        self.data, self.map_view, self.grey, self.diff = data, map_view, grey, diff
        self.overlays, self.ab, self.raw, self.tolerance = overlays, ab, raw, tolerance
        self.dark = dark

    # ------------------------------------------------------------------ GeoTIFFs

    def reason(self) -> str:
        """Why the GeoTIFFs cannot be made now ("" when they can)."""
        data, mv = self.data, self.map_view
        if data.reference is None:
            return "the difference needs a reference product (--isis)"
        if data.projector is None:
            return "csm2map cannot project this cube"
        if self.scope == "whole product":
            if not data.holds_products:
                return ("the product is too large to hold in memory; use csm2map-compare "
                        "--mask-out, or export the view")
            if mv.product is None:
                job = mv.lease
                done = 0 if job is None else 100 * job.progress
                return f"the whole product is still being built ({done:.0f} %); try again shortly"
            return ""
        r = mv.result
        if r is None:
            return "nothing is shown yet"
        if mv.product is None and r.live is None:
            return "a preview holds no product pixels: zoom in or wait for the exact overview"
        return ""

    def _arrays(self):
        """(grid, difference, flags, reference classes, csm2map classes) to export."""
        data, mv = self.data, self.map_view
        ref, product = data.reference, mv.product
        if self.scope == "whole product":
            index = (slice(0, data.grid.lines), slice(0, data.grid.samples))
        else:
            index = mv.result.viewport.block_index
        rows, cols = index
        grid = data.grid.subgrid(rows.start, cols.start, rows.stop - rows.start,
                                 cols.stop - cols.start)
        ref_sp = None if ref.special is None else ref.special[index]
        if product is not None:
            return grid, product.diff[index], product.flags[index], ref_sp, product.special[index]
        _, _, special, diff, flags = mv.result.live
        return grid, diff, flags, ref_sp, special

    def _refused(self, what: str) -> io.BytesIO | None:
        reason = self.reason()
        if reason:
            self.error = f"No {what}: {reason}."
            return io.BytesIO()
        self.error = ""
        return None

    def difference_file(self) -> io.BytesIO:
        """The difference GeoTIFF (float32) of the view or the whole product."""
        empty = self._refused("GeoTIFF")
        if empty is not None:
            return empty
        grid, diff, *_ = self._arrays()
        return io.BytesIO(X.difference_geotiff(diff, grid))

    def classes_file(self) -> io.BytesIO:
        """The mask and saturation GeoTIFF (uint8) of the view or the whole product."""
        empty = self._refused("GeoTIFF")
        if empty is not None:
            return empty
        grid, diff, flags, ref_sp, csm_sp = self._arrays()
        return io.BytesIO(X.classes_geotiff(flags, diff, float(self.tolerance()), ref_sp, csm_sp,
                                            grid, self.overlays.colors))

    # ------------------------------------------------------------------ PNG

    def panes(self) -> list[X.PaneImage]:
        """The panes shown, as the page draws them."""
        mv, r = self.map_view, self.map_view.result
        if r is None or mv.view is None:
            return []
        (x0, x1), (y0, y1), w, h = mv.view
        view = (min(x0, x1), max(x0, x1), min(y0, y1), max(y0, y1))
        frame = (int(w), int(h))
        colors = self.overlays.colors
        maps = mv.maps
        lines = []
        for src, color in ((maps.graticule, "#e0c000"), (maps.footprint, "#00e5ff")):
            lines += [(np.asarray(xs), np.asarray(ys), color)
                      for xs, ys in zip(src.data.get("xs", []), src.data.get("ys", []),
                                        strict=True)]
        if len(maps.measure.data.get("x", [])) > 1:
            lines.append((np.asarray(maps.measure.data["x"]), np.asarray(maps.measure.data["y"]),
                          "#ff00ff"))
        lattice = [(np.asarray(xs), np.asarray(ys), "#6a3d9a")
                   for xs, ys in zip(maps.lattice.data.get("xs", []),
                                     maps.lattice.data.get("ys", []), strict=True)]
        grey = self.grey.stretch
        bar = X.ColorBarSpec("DN", list(grey.palette), grey.lo, grey.hi)
        titles = {name: fig.title.text for name, fig in mv.figures.items()}
        layers: dict[str, list[np.ndarray]] = {}
        bars: dict[str, X.ColorBarSpec] = {}
        if r.csm is not None:
            layers["csm2map"], bars["csm2map"] = [X.grey_rgb(r.csm, grey)], bar
        if r.ref is not None and "reference" in mv.figures:
            layers["reference"], bars["reference"] = [X.grey_rgb(r.ref, grey)], bar
        if r.diff is not None:
            diff_layers = [X.diff_rgb(r.diff, self.diff.shown, list(self.diff.mapper.palette))]
            if self.overlays.mark_saturated:
                sat = X.mask_rgb(r.cls, colors, saturated=colors[5])
                sat[..., 3] = np.where((np.nan_to_num(r.cls).astype(int) & 8) != 0, 153, 0)
                diff_layers.append(sat)
            layers["difference"] = diff_layers
            bars["difference"] = X.ColorBarSpec("DN", list(self.diff.mapper.palette),
                                                -self.diff.shown, self.diff.shown)
            layers["mask"] = [X.mask_rgb(r.cls, colors)]
            names = ("agree", "differs", "csm only", "ISIS only", "saturated")
            bars["mask"] = X.ColorBarSpec("class", labels=dict(zip(names, colors[1:],
                                                                   strict=True)))
        if self.ab is not None and r.csm is not None and r.ref is not None:
            layers["A/B"], bars["A/B"] = [X.grey_rgb(self._ab(r, view), grey)], bar
        focus = mv.focus
        out = []
        for name in mv.panes():
            if name not in layers or (focus not in ("none", name)):
                continue
            extra = lattice if name == "difference" else []
            out.append(X.PaneImage(titles[name], layers[name], r.bounds, view, frame,
                                   bars[name], lines + extra))
        if self.raw.fig is not None and self.raw.shown is not None and focus in ("none", "raw"):
            vp, values = self.raw.shown
            fr, rs = self.raw.fig, self.raw.stretch.stretch
            left, top_line, right, bottom_line = vp.bounds
            ys = sorted((fr.y_range.start, fr.y_range.end))
            # lines grow downwards: drawn in y = -line, labelled back in lines
            out.append(X.PaneImage(fr.title.text, [X.grey_rgb(values, rs)],
                                   (left, -bottom_line, right, -top_line),
                                   (min(fr.x_range.start, fr.x_range.end),
                                    max(fr.x_range.start, fr.x_range.end), -ys[1], -ys[0]),
                                   self.raw.frame or frame,
                                   X.ColorBarSpec("DN", list(rs.palette), rs.lo, rs.hi),
                                   axis_unit=1.0, y_down=True))
        return out

    def _ab(self, r, view) -> np.ndarray:
        ab = self.ab
        if ab.mode == "swipe":
            left, _, right, _ = r.bounds
            cut_x = view[0] + ab.position * (view[1] - view[0])
            cut = int(np.clip(round((cut_x - left) / (right - left) * r.csm.shape[1]), 0,
                              r.csm.shape[1]))
            out = np.array(r.ref, np.float32, copy=True)
            out[:, :cut] = r.csm[:, :cut]
            return out
        show_csm = ab.mode == "csm2map" or (ab.mode == "blink" and ab.phase == 0)
        return r.csm if show_csm else r.ref

    def png_file(self) -> io.BytesIO:
        """The view as the page shows it."""
        panes = self.panes()
        if not panes:
            self.error = "No PNG: nothing is shown yet."
            return io.BytesIO()
        self.error = ""
        r = self.map_view.result
        header = (f"{self.data.title} · view #{r.request} · {r.describe('image')} · "
                  f"tolerance {r.tolerance:g} DN · {r.compare_as.describe()}")
        columns = 1 if self.map_view.focus != "none" else 3
        return io.BytesIO(X.render_png(panes, header, scale=2 if self.scale == "2x" else 1,
                                       columns=columns, dark=self.dark))

    def __panel__(self) -> pn.viewable.Viewable:
        w, p = pn.widgets, self.param
        no_ref = self.data.reference is None or self.data.projector is None
        return pn.Column(
            w.RadioButtonGroup.from_param(p.scale, name="PNG size", **FULL),
            w.FileDownload(callback=self.png_file, filename="csm2map_view.png",
                           label="View (PNG)", embed=False, css_classes=["csm2map-png"],
                           disabled=self.data.projector is None and self.data.reference is None,
                           **FULL),
            w.RadioButtonGroup.from_param(p.scope, name="GeoTIFFs of", **FULL),
            w.FileDownload(callback=self.difference_file, filename="csm2map_difference.tif",
                           label="Difference (float32 GeoTIFF)", embed=False,
                           disabled=no_ref, css_classes=["csm2map-geotiff"], **FULL),
            w.FileDownload(callback=self.classes_file, filename="csm2map_classes.tif",
                           label="Mask + saturation (uint8 GeoTIFF)", embed=False,
                           disabled=no_ref, css_classes=["csm2map-classes"], **FULL),
            *([pn.pane.HTML(f"<small>{self.reason()}</small>", margin=(0, 6))]
              if no_ref else []),
            sizing_mode="stretch_width", margin=0)

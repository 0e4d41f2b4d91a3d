"""The page's colour scales, each a small Panel part that owns its parameters, widgets
and Bokeh colour mapper: a grey stretch (the map panes', and the raw pane's own) and
the difference's symmetric scale.

A scale is computed (from the whole product or the view, by the owner's ``source``)
until the user types limits; typed limits make it manual and stay until another mode
is chosen. Telling the two apart needs no flag: limits equal to those in force change
nothing, other limits are typed ones. ``typed`` holds the typed limits for links
(computed ones stay out of links: in a link they would become manual ones).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import panel as pn
import param

from . import figures as F
from .stretch import STRETCH_MODES, Stretch, compute_stretch, manual_stretch

__all__ = ["GreyStretch", "DifferenceScale", "LABEL", "FULL"]

# Panel >= 1.9 calls a widget's title `label` (`name` is deprecated there).
LABEL = "label" if "label" in pn.widgets.Select.param else "name"
FULL = {"sizing_mode": "stretch_width", "margin": (2, 6)}


def _round(v: float) -> float:
    return float(f"{v:.6g}")


class GreyStretch(pn.viewable.Viewer):
    """A grey stretch: ``mode`` (percentile, minmax, histeq or manual), for the map
    panes also ``scope`` (whole product or view); ``lo``/``hi`` the limits in DN.

    ``source(mode, scope)`` gives the computed stretch (None: none yet)."""

    mode = param.Selector(default="percentile", objects=[*STRETCH_MODES, "manual"],
                          doc="Grey stretch (special pixels left out)")
    scope = param.Selector(default="whole product", objects=["whole product", "view"],
                           doc="Stretch from the whole product or from the view")
    lo = param.Number(default=0.0, doc="black (DN)")
    hi = param.Number(default=1.0, doc="white (DN)")
    typed = param.String(default="", doc="The typed limits 'LO,HI' (links carry them)")

    def __init__(self, source: Callable[[str, str], Stretch | None], *, scoped: bool = True,
                 title: str = "Grey stretch", **params) -> None:
        super().__init__(**params)
        self.source = source
        self.scoped = scoped
        self.title = title
        self.mapper = F.grey_mapper()
        self.stretch: Stretch = compute_stretch(None)

    def refresh(self) -> None:
        """Recompute a computed stretch (the product or the view changed)."""
        if self.mode == "manual":
            return
        s = self.source(self.mode, self.scope if self.scoped else "whole product")
        if s is not None:
            self._show(s)

    def _show(self, s: Stretch) -> None:
        self.stretch = s
        self.mapper.update(low=s.lo, high=s.hi, palette=list(s.palette))
        self.param.update(lo=_round(s.lo), hi=_round(s.hi),
                          typed=f"{s.lo:.6g},{s.hi:.6g}" if s.mode == "manual" else "")

    @param.depends("mode", "scope", watch=True)
    def _mode_changed(self) -> None:
        if self.mode == "manual":
            # typed limits (a link's) win over those shown
            lo, hi = parse_pair(self.typed) if self.typed else (self.lo, self.hi)
            self._show(manual_stretch(lo, hi))
        else:
            self.refresh()

    @param.depends("lo", "hi", watch=True)
    def _limits_changed(self) -> None:
        s = self.stretch
        if (self.lo, self.hi) == (_round(s.lo), _round(s.hi)):
            return  # the limits in force (written by _show)
        self.mode = "manual"
        self._show(manual_stretch(self.lo, self.hi))

    @param.depends("typed", watch=True)
    def _typed_changed(self) -> None:
        if not self.typed:
            return
        lo, hi = parse_pair(self.typed)
        if self.mode != "manual" or (lo, hi) != (_round(self.stretch.lo),
                                                 _round(self.stretch.hi)):
            self.param.update(mode="manual", lo=lo, hi=hi)

    def __panel__(self) -> pn.viewable.Viewable:
        w, p = pn.widgets, self.param
        parts = [w.Select.from_param(p.mode, name=self.title, **FULL)]
        if self.scoped:
            parts.append(w.RadioButtonGroup.from_param(p.scope, name="Stretch from", **FULL))
        parts.append(pn.Row(w.FloatInput.from_param(p.lo, name="black (DN)",
                                                    sizing_mode="stretch_width"),
                            w.FloatInput.from_param(p.hi, name="white (DN)",
                                                    sizing_mode="stretch_width"),
                            sizing_mode="stretch_width"))
        return pn.Column(*parts, sizing_mode="stretch_width", margin=0)


def parse_pair(text: str) -> tuple[float, float]:
    """'LO,HI' -> (LO, HI); ValueError for anything else."""
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{text!r}: give LO,HI (two numbers)") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"{text!r}: give finite LO < HI")
    return lo, hi


class DifferenceScale(pn.viewable.Viewer):
    """The difference pane's colour scale: ±``span`` DN, from the whole product (fixed
    while you pan), the view, or typed (``mode`` manual). ``source(mode)`` gives the
    computed span (None: none yet)."""

    mode = param.Selector(default="whole product", objects=["whole product", "view", "manual"],
                          doc="Difference colour scale: from the whole product (fixed), the "
                              "view, or typed")
    span = param.Number(default=1.0, bounds=(0, None), doc="± this many DN")
    typed = param.String(default="", doc="The typed span (links carry it)")

    def __init__(self, source: Callable[[str], float | None], **params) -> None:
        super().__init__(**params)
        self.source = source
        self.mapper = F.diff_mapper()
        self.shown = 1.0

    def refresh(self) -> None:
        """Recompute a computed scale (the product or the view changed)."""
        if self.mode == "manual":
            return
        span = self.source(self.mode)
        if span is not None:
            self._show(span, typed=False)

    def _show(self, span: float, typed: bool) -> None:
        span = max(float(span), 1e-6)
        self.shown = _round(span)
        self.mapper.update(low=-span, high=span)
        self.param.update(span=self.shown, typed=f"{span:.6g}" if typed else "")

    @param.depends("mode", watch=True)
    def _mode_changed(self) -> None:
        if self.mode == "manual":
            # a typed span (a link's) wins over the one shown
            self._show(float(self.typed) if self.typed else self.span, typed=True)
        else:
            self.refresh()

    @param.depends("span", watch=True)
    def _span_changed(self) -> None:
        if self.span == self.shown:
            return
        self.mode = "manual"
        self._show(self.span, typed=True)

    @param.depends("typed", watch=True)
    def _typed_changed(self) -> None:
        if not self.typed:
            return
        value = float(self.typed)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{self.typed!r}: give a span > 0 DN")
        if self.mode != "manual" or _round(value) != self.shown:
            self.param.update(mode="manual", span=_round(value))

    def __panel__(self) -> pn.viewable.Viewable:
        w, p = pn.widgets, self.param
        return pn.Column(w.Select.from_param(p.mode, name="Difference scale", **FULL),
                         w.FloatInput.from_param(p.span, name="± DN", step=0.5, **FULL),
                         sizing_mode="stretch_width", margin=0)

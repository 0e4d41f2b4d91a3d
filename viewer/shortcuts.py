"""Keyboard shortcuts: the keys the page sends (``figures.KEYS_JS``: outside text
inputs, without Ctrl, Alt or Meta) and what they do, documented on the page."""

from __future__ import annotations

import html
from collections.abc import Callable
from typing import Any

import panel as pn

from . import figures as F

__all__ = ["Shortcuts"]


class Shortcuts(pn.viewable.Viewer):
    """``actions``: key -> (what it does, for the page; the function doing it). Keys
    arrive through ``keys`` (a source the page writes; it must belong to the
    document)."""

    def __init__(self, keys: Any, actions: dict[str, tuple[str, Callable[[], None]]]) -> None:
        super().__init__()
        self.keys = keys
        self.actions = actions
        self.pressed: list[str] = []
        keys.on_change("data", self._pressed)
        self.script = F.js(F.KEYS_JS, keys=keys, allowed=list(actions))

    def install(self, doc: Any) -> None:
        """Listen to the page's keys (once the document is ready)."""
        if doc is not None:
            doc.js_on_event("document_ready", self.script)

    def _pressed(self, attr, old, new) -> None:
        if new.get("key"):
            self.press(str(new["key"][0]))

    def press(self, key: str) -> None:
        """Do what ``key`` does (unknown keys do nothing)."""
        action = self.actions.get(key)
        if action is not None:
            self.pressed.append(key)
            action[1]()

    def help_html(self) -> str:
        """The shortcuts as a table for the page."""
        rows = "".join(f"<tr><th><kbd>{html.escape(k)}</kbd></th><td>{html.escape(what)}</td>"
                       "</tr>" for k, (what, _) in self.actions.items())
        return (f'<table class="csm2map-keys">{rows}</table>'
                "<small>(keys work outside text fields)</small>")

    def __panel__(self) -> pn.viewable.Viewable:
        return pn.pane.HTML(self.help_html(), css_classes=["csm2map-shortcuts"],
                            styles={"font-size": "11px"}, margin=(0, 6),
                            stylesheets=["kbd {border: 1px solid #aaa; border-radius: 3px; "
                                         "padding: 0 3px; font-size: 10px;} "
                                         ".csm2map-keys th {text-align: left; "
                                         "padding-right: 6px; font-weight: normal;}"])

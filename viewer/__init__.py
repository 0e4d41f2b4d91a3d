"""csm2map's visual QA viewer (a Panel app): csm2map vs ISIS cam2map, live.

Import what you need from the submodules (``viewer.serve.serve_viewer``,
``viewer.app.Csm2MapViewer``, ``viewer.panel_app.build_app``); importing the package
itself loads no GUI library.
"""

__all__: list[str] = []

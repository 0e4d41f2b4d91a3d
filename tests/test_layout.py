"""The package's shape: one sub-package per stage, no import cycle, lower stages never
import higher ones, and the public contracts importable where other programs call them.

The import graph is read from the source (every ``import``, lazy ones inside functions
included, and the names each stage's door exports), not from ``sys.modules``, so that
an import a test never reaches still counts.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "csm2map_core"

#: The stages in the order data flows (and the only order imports may go: a module may
#: import its own stage or a lower one). ``resample`` sits below ``shape`` because DEM
#: shapes sample their DEM with ISIS's interpolators.
LAYERS = ["_lazy", "_version", "errors", "jit", "timing", "cube", "isd", "camera", "projection",
          "resample", "shape", "grid", "warp", "writers", "job", "compare", "demo", "warmup",
          "cli", "__main__"]
#: Sub-packages: each has a door (``__init__``) with a docstring and ``__all__``.
STAGE_PACKAGES = ["cube", "isd", "camera", "projection", "shape", "grid", "warp", "job",
                  "compare", "cli"]


def _module_name(path: Path) -> str:
    parts = ["csm2map_core", *path.relative_to(PACKAGE).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _door_exports(tree: ast.Module, package: str) -> set[str]:
    """The modules a lazy door names (the keys of its ``_EXPORTS`` / ``_PUBLIC`` dict)."""
    out = set()
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Dict):
            names = {getattr(t, "id", "") for t in node.targets}
            if names & {"_EXPORTS", "_PUBLIC"}:
                out |= {f"{package}.{k.value}" for k in node.value.keys}
    return out


def import_graph() -> dict[str, set[str]]:
    """module -> the package modules it imports (eagerly, lazily or through a door)."""
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        is_package = path.name == "__init__.py"
        edges = _door_exports(tree, name) if is_package else set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                edges |= {a.name for a in node.names if a.name in modules}
            elif isinstance(node, ast.ImportFrom):
                target = _resolve(node, name, is_package)
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    edges.add(sub if sub in modules else target)
        graph[name] = {e for e in edges if e in modules and e != name}
    return graph


def _layer(module: str) -> int:
    parts = module.split(".")
    if len(parts) == 1:  # the package root: its lazy names sit above everything
        return len(LAYERS)
    return LAYERS.index(parts[1])


def test_every_module_belongs_to_a_stage():
    unknown = sorted({m.split(".")[1] for m in _modules() if "." in m} - set(LAYERS))
    assert not unknown, f"modules outside the stage list: {unknown}"


def test_lower_stages_never_import_higher_ones():
    upward = sorted(f"{a} -> {b}" for a, targets in import_graph().items() for b in targets
                    if _layer(b) > _layer(a))
    assert not upward, "imports against the data flow:\n" + "\n".join(upward)


def test_no_import_cycle():
    graph = import_graph()
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def test_the_graph_sees_lazy_imports():
    # The check is only worth something if imports inside functions count.
    graph = import_graph()
    assert "csm2map_core.job.pipeline" in graph["csm2map_core.cli.csm2map_cmd"]
    assert "csm2map_core.cube.reader" in graph["csm2map_core.cube"]


@pytest.mark.parametrize("stage", STAGE_PACKAGES)
def test_each_stage_has_a_door(stage):
    init = PACKAGE / stage / "__init__.py"
    tree = ast.parse(init.read_text())
    doc = ast.get_docstring(tree)
    assert doc and "In:" in doc and "Out:" in doc
    assigned = {getattr(t, "id", "") for n in tree.body if isinstance(n, ast.Assign)
                for target in n.targets for t in getattr(target, "elts", [target])}
    assert "__all__" in assigned


def test_every_exported_name_resolves():
    script = (
        "import importlib\n"
        f"for stage in {STAGE_PACKAGES + ['']!r}:\n"
        "    m = importlib.import_module('csm2map_core' + ('.' + stage if stage else ''))\n"
        "    for name in m.__all__:\n"
        "        getattr(m, name)\n"
    )
    subprocess.run([sys.executable, "-c", script], check=True)


def test_public_contracts_stay_where_callers_find_them():
    import csm2map_core
    from csm2map_core.camera import sensor_from_isd
    from csm2map_core.cube import open_cube
    from csm2map_core.isd import isd_from_cube

    assert csm2map_core.open_cube is open_cube
    assert csm2map_core.isd_from_cube is isd_from_cube
    assert csm2map_core.sensor_from_isd is sensor_from_isd


def test_no_two_modules_share_a_name():
    # ``base`` is the base-class module of a family (camera, projection, instruments).
    stems: dict[str, list[str]] = {}
    for module, path in _modules().items():
        if path.name not in ("__init__.py", "base.py"):
            stems.setdefault(path.stem, []).append(module)
    shared = {stem: names for stem, names in stems.items() if len(names) > 1}
    assert not shared, f"one file name in two places: {shared}"


# --------------------------------------------------------------------------- viewer/

VIEWER = PACKAGE.parent / "viewer"
#: The viewer's modules in the order data flows; a module imports only those before it.
#: Up to "export" they are GUI-free (no Panel, Bokeh or HoloViz import, even a lazy
#: one): the inputs, the products, the views and what the panes show, computed; from
#: "figures" on, the Bokeh models and the page's parts, then the page and the app.
VIEWER_LAYERS = ["aggregate", "viewport", "stretch", "geometry", "paths", "compiling",
                 "reference", "product", "store", "data", "demo", "views", "tracking",
                 "panes", "hotspots", "export",
                 "figures", "jobs", "scales", "settings", "ab", "raw_pane", "mapview",
                 "overlays", "statistics", "hotspot_list", "measure", "tracker", "downloads",
                 "shortcuts", "layout", "app", "serve", "panel_app"]
GUI_FREE = VIEWER_LAYERS[:VIEWER_LAYERS.index("figures")]
GUI_LIBRARIES = ("panel", "bokeh", "holoviews", "datashader", "param")


def _viewer_imports() -> dict[str, set[str]]:
    """viewer module -> every module it imports (absolute names; lazy and
    TYPE_CHECKING imports included)."""
    out: dict[str, set[str]] = {}
    for path in sorted(VIEWER.glob("*.py")):
        name = f"viewer.{path.stem}" if path.stem != "__init__" else "viewer"
        tree = ast.parse(path.read_text(), str(path))
        targets: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(node, name, path.stem == "__init__")
                targets.add(base)
                targets |= {f"{base}.{a.name}" for a in node.names}
        out[name] = targets
    return out


def test_every_viewer_module_has_a_layer():
    stems = {p.stem for p in VIEWER.glob("*.py")} - {"__init__"}
    assert stems == set(VIEWER_LAYERS), (stems ^ set(VIEWER_LAYERS))


def test_viewer_imports_go_one_way_and_never_in_a_cycle():
    graph = _viewer_imports()
    bad = []
    for module, targets in graph.items():
        if module == "viewer":
            continue
        here = VIEWER_LAYERS.index(module.split(".")[1])
        for t in targets:
            parts = t.split(".")
            if parts[0] == "viewer" and len(parts) > 1 and parts[1] in VIEWER_LAYERS:
                if VIEWER_LAYERS.index(parts[1]) >= here and parts[1] != module.split(".")[1]:
                    bad.append(f"{module} -> viewer.{parts[1]}")
    assert not bad, "viewer imports against the data flow (or in a cycle):\n" + "\n".join(
        sorted(set(bad)))


def test_the_viewer_s_computing_modules_import_no_gui():
    graph = _viewer_imports()
    gui = sorted(f"{m} -> {t}" for m, targets in graph.items() if m != "viewer"
                 and m.split(".")[1] in GUI_FREE for t in targets
                 if t.split(".")[0] in GUI_LIBRARIES)
    assert not gui, "GUI imports in GUI-free viewer modules:\n" + "\n".join(gui)


def test_the_engine_imports_the_viewer_only_to_serve_it():
    """csm2map_core never imports viewer/, but for the csm2map-view command's run."""
    uses = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level \
                else []
            uses += [f"{path.relative_to(PACKAGE)} -> {n}" for n in names
                     if n.split(".")[0] == "viewer"]
    assert sorted(uses) == ["cli/view_cmd.py -> viewer.paths", "cli/view_cmd.py -> viewer.serve"]

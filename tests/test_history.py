"""The History blob: csminit and footprintinit append their entry as ISIS's applications
do (docs/history.md): earlier entries byte for byte, then a newline and one object named
for the program with ISIS's keywords and UserParameters."""

from __future__ import annotations

import re

import numpy as np
import pvl

from csm2map_core.cube import open_cube, write_cube
from csm2map_core.cube.history import history_entry, history_update
from csm2map_core.cube.rewrite import rewrite_cube
from csm2map_core.cube.tables import find_object

OLD = ("Object = spiceinit\n  IsisVersion = \"8.0.0\"\n  Group = UserParameters\n"
       "    FROM = a.cub\n  End_Group\nEnd_Object")
KEYS = ["IsisVersion", "ProgramVersion", "ProgramPath", "ExecutionDateTime", "HostName",
        "UserName", "Description"]


def appended_entry(before: str | None, after: str | None, program: str) -> dict:
    """Check ``after`` is ``before`` plus one entry of ``program``; return its parameters."""
    assert after is not None
    if before:
        assert after.startswith(before + "\n"), (before[-80:], after[:200])
    runs = pvl.loads(after)
    names = [k for k, _ in runs.items()]
    old = [k for k, _ in pvl.loads(before).items()] if before else []
    assert names == [*old, program]
    entry = runs[program]
    assert [k for k, _ in entry.items()][:len(KEYS)] == KEYS
    assert entry["IsisVersion"].startswith("csm2map ")
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d", str(entry["ExecutionDateTime"]))
    return dict(entry["UserParameters"])


def test_entry_appended_to_an_existing_history(tmp_path):
    src = write_cube(tmp_path / "a.cub", np.ones((1, 4, 5), np.float32),
                     blobs={"History": OLD})
    cube = open_cube(src)
    assert cube.history() == OLD
    remove, blob = history_update(cube, "csminit", "a test", {"FROM": "a.cub", "TO": None,
                                                               "ISD": "a.json"})
    assert remove == [("History", "IsisCube")] and blob.name == "IsisCube"
    out = rewrite_cube(cube, tmp_path / "b.cub", remove=remove, blobs=[blob])
    after = open_cube(out)
    assert appended_entry(OLD, after.history(), "csminit") == {"FROM": "a.cub",
                                                              "ISD": "a.json"}
    objs = [k for k, _ in after.label.items() if k == "History"]
    assert objs == ["History"]  # replaced, not a second one
    # and once more: both entries kept
    remove, blob = history_update(after, "footprintinit", "again", {"FROM": "b.cub"})
    again = open_cube(rewrite_cube(after, tmp_path / "c.cub", remove=remove, blobs=[blob]))
    assert appended_entry(after.history(), again.history(), "footprintinit")["FROM"] == "b.cub"


def test_a_cube_without_history_gets_an_isiscube_blob(tmp_path):
    cube = open_cube(write_cube(tmp_path / "a.cub", np.ones((1, 4, 5), np.float32)))
    assert cube.history() is None
    remove, blob = history_update(cube, "footprintinit", "x", {"SINC": 100})
    out = open_cube(rewrite_cube(cube, tmp_path / "b.cub", remove=remove, blobs=[blob]))
    obj = find_object(out.label, "History")
    assert obj["Name"] == "IsisCube"
    assert appended_entry(None, out.history(), "footprintinit") == {"SINC": "100"}
    assert not history_entry("csminit", "d", {}).rstrip().endswith("\nEnd")

"""Fuzz: meshes (lvox.io.mesh.load_mesh and lvox.io.load) give lvox errors only, in bounded time and
memory, on mutated OBJ, PLY (ascii, binary), STL (ascii, binary) and legacy VTK polydata files made
from datasets_synthetic's Cornell room. VTK reads them, so each case runs in a forked child."""

from __future__ import annotations

import pytest
from hypothesis import example, given

import families

pytestmark = pytest.mark.timeout(120)


@families.fuzz_settings(40)
@given(case=families.hypothesis_cases("mesh"))
# Found by the campaign: a face vertex index past the end in a face with normals ("f 100000//1 3//1 4//1")
# and a binary PLY whose "end_header" line goes on ("end_header99999999999") crash VTK's readers.
@example(case=families.Case("mesh", "obj", "room.obj", "text", [("number", 144, "100000")]))
@example(case=families.Case("mesh", "ply_binary", "room.ply", "bytes", [("insert", True, 62467, b"99999999999")]))
# and an ascii PLY vertex line "2-1e30875 550 275" (VTK: "Memory allocation bombed", then SIGSEGV).
@example(case=families.Case("mesh", "ply_ascii", "room.ply", "bytes", [("insert", False, 818682, b"-1e308")]))
# and (after the check that ascii PLY values are numbers) an ascii PLY whose data end inside a record that
# has a scalar after a list property: lvox's own check raised IndexError.
@example(case=families.Case("mesh", "ply_ascii", "room.ply", "text", [
    ("line_delete", 61227, 22087), ("line_dup", 3077, 39940), ("line_swap", 55972, 34148),
    ("line_dup", 53089, 21512), ("number", 39961, "1e308"), ("line_delete", 45968, 57536)]))
def test_mutated_meshes_in_a_child(case):
    pytest.importorskip("pyvista")
    families.check(case)

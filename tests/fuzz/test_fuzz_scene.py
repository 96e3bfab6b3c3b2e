"""Fuzz: scene files (lvox.scene.Scene.load, then what precedes a render: transfer functions to core,
integrator settings; for the small scene an 8x6, 1 spp direct render) and transfer-function files
(TransferFunction.load, to_core, evaluate) give lvox errors only, in bounded time and memory. Seeds:
a small scene that uses every part of the schema, the demo scene as ``lvox demo --save-scene`` writes
it, and every built-in preset."""

from __future__ import annotations

import pytest
from hypothesis import example, given

import families

pytestmark = pytest.mark.timeout(120)


@families.fuzz_settings(30)
@given(case=families.hypothesis_cases("scene"))
# Found by the campaign: the demo scene with 1001 generator volumes (292 KB) took more than the deadline
# to validate (each GeneratorSource listed the installed entry points again); a generator spacing of
# 10**400 passes validation and the render raises OverflowError (from the generator's float()).
@example(case=families.Case("scene", "demo", "demo.json", "json", [("duplicate_item", 52141, 1),
                                                                   ("duplicate_item", 7695, 1000)]))
@example(case=families.Case("scene", "small", "scene.json", "text", [("number", 50793, "1" + "0" * 400)]))
def test_mutated_scene_files(case):
    families.check(case)


@families.fuzz_settings(80)
@given(case=families.hypothesis_cases("transfer_function"))
# Found by the campaign: an opacity point at HU 1e-320 after one at 0 is "sorted" when validated (float64)
# and a duplicate HU in to_core (float32), which raises a plain ValueError.
@example(case=families.Case("transfer_function", "preset_skin_and_bone", "skin_and_bone.json", "text",
                            [("number", 24805, "1e-320")]))
def test_mutated_transfer_function_files(case):
    families.check(case)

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
# Found by the campaign: the demo scene with 1001 generator volumes (292 KB) takes more than the 5 s
# deadline to validate (each GeneratorSource lists the installed entry points again).
@example(case=families.Case("scene", "demo", "demo.json", "json", [("duplicate_item", 52141, 1),
                                                                   ("duplicate_item", 7695, 1000)]))
def test_mutated_scene_files(case):
    families.check(case)


@families.fuzz_settings(80)
@given(case=families.hypothesis_cases("transfer_function"))
def test_mutated_transfer_function_files(case):
    families.check(case)

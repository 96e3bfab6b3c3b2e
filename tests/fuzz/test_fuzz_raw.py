"""Fuzz: raw volumes (lvox.io.raw.load_raw with a sidecar, load_raw_folder, and lvox.io.load on both)
give lvox errors only, in bounded time and memory: mutated sidecar JSON (structured and as bytes) and
mutated data files, seeded from a crop of the real bunny CT and from synthetic files."""

from __future__ import annotations

import pytest
from hypothesis import given

import families

pytestmark = pytest.mark.timeout(120)


@pytest.mark.skipif(not families.bunny_available(), reason=f"bunny CT not found in {families.BUNNY_DIR}")
@families.fuzz_settings(40)
@given(case=families.hypothesis_cases("raw_real"))
def test_mutated_bunny_crop_and_slices(case):
    families.check(case)


@families.fuzz_settings(60)
@given(case=families.hypothesis_cases("raw_synthetic"))
def test_mutated_synthetic_raw(case):
    families.check(case)

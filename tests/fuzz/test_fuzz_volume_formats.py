"""Fuzz: volume files (lvox.io.formats.load_volume_file and lvox.io.load) give lvox errors only, in
bounded time and memory. Python-read formats (npy, npz, NRRD attached/gzip/detached, NIfTI .nii,
.nii.gz, .hdr/.img) run in-process; formats read by C++ libraries (MetaImage via SimpleITK, VTI and
legacy VTK via VTK) run in a forked child so a crash is reported instead of ending the run."""

from __future__ import annotations

import pytest
from hypothesis import given

import families

pytestmark = pytest.mark.timeout(120)


@families.fuzz_settings(100)
@given(case=families.hypothesis_cases("volume_python"))
def test_mutated_python_read_formats(case):
    families.check(case)


@families.fuzz_settings(40)
@given(case=families.hypothesis_cases("volume_native"))
def test_mutated_native_read_formats_in_a_child(case):
    pytest.importorskip("SimpleITK")
    families.check(case)

"""Fuzz: DICOM (lvox.io.dicom.load_dicom and list_series) gives lvox errors only, in bounded time and
memory, on mutated real head-CT slices (cropped), synthetic series and an enhanced multi-frame object;
compressed series (RLE, JPEG-LS, JPEG 2000: C decoders) run in a forked child so a crash is reported."""

from __future__ import annotations

import pytest
from hypothesis import example, given

import families

pytestmark = pytest.mark.timeout(120)


@pytest.mark.skipif(not families.real_dicom_available(), reason=f"real head CT not found in {families.VHF_DIR}")
@families.fuzz_settings(40)
@given(case=families.hypothesis_cases("dicom_real"))
def test_mutated_real_slices(case):
    families.check(case)


@families.fuzz_settings(60)
@given(case=families.hypothesis_cases("dicom_synthetic"))
# Found by the campaign: a header element whose damaged length (~1.3 GB) is deferred by the header scan and
# then read whole when lvox asks for a text field (ds.get in lvox.io.dicom._text).
@example(case=families.Case("dicom_synthetic", "series_explicit_le", "slice_0002.dcm", "bytes", [
    ("overwrite", True, 1019459, b"\\"), ("insert", True, 1045150, b"99999999999"), ("delete", True, 49485, 40),
    ("truncate", True, 360153), ("duplicate", True, 268577, 431, 502540)]))
def test_mutated_synthetic_series_and_enhanced(case):
    families.check(case)


@families.fuzz_settings(25)
@given(case=families.hypothesis_cases("dicom_compressed"))
# Found by the campaign: the same deferred-then-read element, made by one overwrite (~770 MB declared).
@example(case=families.Case("dicom_compressed", "series_jpeg_ls", "slice_0000.dcm", "bytes",
                            [("overwrite", True, 771618, b"1e308")]))
def test_mutated_compressed_series_in_a_child(case):
    families.check(case)

"""UFF 58 round trip, CSV round trip, and import of sample files from LMS Test.Lab and others."""

from pathlib import Path

import numpy as np
import pytest

from warpdamp.errors import WarpdampError
from warpdamp.post.frf import G0, FrfResult
from warpdamp.post.uff import (UffError, frf_from_uff, import_frf, read_frf_csv, read_uff58, uff_set_types,
                               write_frf_csv, write_frf_uff)
from paths import SHARED

SAMPLES = SHARED / "reference" / "uff"
if not SAMPLES.is_dir():  # the repository's shared/ checkout
    SAMPLES = Path(__file__).resolve().parents[1] / "shared" / "reference" / "uff"


def _frf(n_resp=3):
    f = np.arange(0.0, 1000.25, 0.25)
    w = 2 * np.pi * f
    H = np.stack([-(w**2) * (r + 1) / (1.0 * ((2 * np.pi * 241.7) ** 2 - w**2 + 2j * 0.016 * 2 * np.pi * 241.7 * w))
                  for r in range(n_resp)]) / G0
    coh = np.clip(0.9 + 0.1 * np.cos(f / 50.0)[None, :] * np.ones((n_resp, 1)), 0, 1)
    return FrfResult(f=f, H=H, coherence=coh, kind="accelerance", units="g/N", n_averages=16,
                     labels=tuple(f"{i + 1}Z" for i in range(n_resp)))


@pytest.mark.parametrize("binary", [True, False])
def test_uff58_round_trip(tmp_path, binary):
    frf = _frf()
    path = write_frf_uff(tmp_path / "frf.uff", frf, binary=binary)
    assert uff_set_types(path) == [58] * 6
    recs = read_uff58(path)
    assert [r.func_type for r in recs] == [4, 6] * 3
    assert recs[0].ordinate_spec == 12 and recs[0].ordinate_units == "m/s^2" and recs[0].denominator_units == "N"
    assert (recs[2].rsp_node, recs[2].rsp_dir, recs[2].ref_node, recs[2].ref_dir) == (2, 3, 100, 3)
    # written in SI: the file holds (m/s^2)/N
    rtol = 0 if binary else 1e-11
    np.testing.assert_allclose(recs[0].data, frf.H[0] * G0, rtol=rtol)
    back = frf_from_uff(recs)
    assert back.kind == "accelerance" and back.units == "g/N" and back.labels == frf.labels
    np.testing.assert_array_equal(back.f, frf.f)
    if binary:
        np.testing.assert_allclose(back.H, frf.H, rtol=1e-15, atol=0)
        np.testing.assert_array_equal(back.coherence, frf.coherence)
    else:
        np.testing.assert_allclose(back.H, frf.H, rtol=1e-11)
        np.testing.assert_allclose(back.coherence, frf.coherence, rtol=1e-11)
    rec = import_frf(path, kind="receptance")
    assert rec.units == "m/N"
    np.testing.assert_allclose(rec.H[:, 10], frf.H[:, 10] * G0 / -(2 * np.pi * frf.f[10]) ** 2, rtol=1e-11)


def test_csv_round_trip_and_layouts(tmp_path):
    frf = _frf(2)
    path = write_frf_csv(tmp_path / "frf.csv", frf)
    back = read_frf_csv(path)
    np.testing.assert_array_equal(back.H, frf.H)
    np.testing.assert_array_equal(back.coherence, frf.coherence)
    assert back.labels == ("1Z", "2Z") and back.n_averages == 16
    # magnitude/phase layout in (m/s^2)/N, as a measured FRF might be exported
    p2 = tmp_path / "mag.csv"
    H = frf.H[0] * G0
    with open(p2, "w") as fh:
        fh.write("# kind: accelerance\n# units: (m/s^2)/N\nf [Hz],tip mag,tip phase deg\n")
        for f, h in zip(frf.f, H):
            fh.write(f"{float(f)!r},{float(abs(h))!r},{float(np.degrees(np.angle(h)))!r}\n")
    m = import_frf(p2)
    assert m.units == "g/N" and m.labels == ("tip",)
    np.testing.assert_allclose(m.H[0], frf.H[0], rtol=1e-12, atol=1e-14)
    assert np.all(np.isnan(m.coherence))
    bad = tmp_path / "bad.csv"
    bad.write_text("f,a\n1.0,x\n")
    with pytest.raises(WarpdampError):
        read_frf_csv(bad)


@pytest.mark.parametrize("rows, match", [
    ("10,1,0\n", "1 frequency line"),
    ("10,1,0\n10,1,0\n30,1,0\n", "line 2 reads 10 Hz after 10 Hz"),
    ("10,1,0\n20,nan,0\n30,1,0\n", "response '1Z' is not finite at 20 Hz"),
])
def test_a_measured_frf_that_cannot_be_read_is_refused(tmp_path, rows, match):
    """Too few lines, frequencies that do not rise, a NaN response: a named error, not a traceback or a
    comparison that reads a NaN as a missing peak."""
    bad = tmp_path / "bad.csv"
    bad.write_text("f,1Z re,1Z im\n" + rows)
    with pytest.raises(UffError, match=match):
        import_frf(bad)


def test_sample_files_import():
    """Files from LMS Test.Lab and others (pyuff's data folder) are read."""
    # dataset 58, ASCII and binary (58b): time records of a microphone, identical content
    a = read_uff58(SAMPLES / "sample_uff58_ascii.uff")
    b = read_uff58(SAMPLES / "sample_uff58b_bin.uff")
    assert len(a) == len(b) == 1
    assert a[0].func_type == 1 and a[0].x.shape == (79292,) and a[0].ordinate_units == "Pa"
    np.testing.assert_allclose(a[0].x[1] - a[0].x[0], 1.52588e-05, rtol=1e-5)
    np.testing.assert_allclose(a[0].data, b[0].data, rtol=1e-4, atol=1e-6 * np.abs(b[0].data).max())
    # they are not FRFs: a clear error, not a crash
    with pytest.raises(UffError, match="function types found: \\[1\\]"):
        import_frf(SAMPLES / "sample_uff58_ascii.uff")
    # dataset 58 PSD records (function type 9, uneven abscissa)
    psd = read_uff58(SAMPLES / "sample_dataset58_psd.uff")
    assert psd and all(r.func_type == 9 for r in psd)
    assert psd[0].x.shape == psd[0].data.shape == (3201,) and np.all(np.diff(psd[0].x) > 0)
    # an LMS Test.Lab export of geometry and units (151, 164, 18, 15, 82): no dataset 58 in it
    types = uff_set_types(SAMPLES / "testlab_161_164_18_15_82.uff")
    assert types[:5] == [151, 164, 18, 15, 82]
    assert read_uff58(SAMPLES / "testlab_161_164_18_15_82.uff") == []
    with pytest.raises(UffError, match="none"):
        import_frf(SAMPLES / "testlab_161_164_18_15_82.uff")
    with pytest.raises(FileNotFoundError):
        read_uff58(SAMPLES / "missing.uff")

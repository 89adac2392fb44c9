"""The convergence study's pooling of several calls (``benchmarks/convergence.py --combine``): a licence that needs
more seeds than one GPU call records is the seeds of several calls, paired with the reference of their own call."""

import json
from pathlib import Path

import numpy as np
import pytest

from paths import benchmark_module


def _module():
    return benchmark_module("convergence")


def _study(path, start, ref, sub):
    d = {"args": {"duration": 3.0, "block": 1.0, "balls": 18, "reference": "subcycle1", "seeds": len(ref),
                  "seed_start": start},
         "bands": [[30.0, 60.0], [200.0, 320.0]],
         "runs": [{"run": f"subcycle1_seeds{len(ref)}", "modes_per_seed": ref.tolist()},
                  {"run": f"subcycle10_seeds{len(ref)}", "modes_per_seed": sub.tolist()}]}
    path.write_text(json.dumps(d))
    return str(path)


def test_pooled_seeds_give_the_paired_statistics_of_all_of_them(tmp_path, capsys):
    """Two studies of 5 and 3 seeds, whose subcycled rows are the reference's times known factors: the pooled mean
    and standard error are those of the 8 relative differences (by NumPy here), not of either study."""
    rng = np.random.default_rng(3)
    ref_a = rng.uniform(0.5, 2.0, (5, 2, 3))
    ref_b = rng.uniform(0.5, 2.0, (3, 2, 3))
    fac = 1.0 + rng.normal(0.004, 0.01, (8, 2, 3))
    a = _study(tmp_path / "a.json", 1, ref_a, ref_a * fac[:5])
    b = _study(tmp_path / "b.json", 6, ref_b, ref_b * fac[5:])
    assert _module().main(["--combine", a, b]) == 0
    out = capsys.readouterr().out
    assert "2 studies, 8 seeds (1..5, 6..8)" in out
    rel = fac - 1.0
    mean, se = rel.mean(axis=0), rel.std(axis=0, ddof=1) / np.sqrt(8)
    sub_lines = out.split("subcycle10")[1].splitlines()
    line = [ln for ln in sub_lines if "mode 2:" in ln][0]
    assert "zeta" in line and f"({mean[1, 2]:+.2%} +- {se[1, 2]:.2%})" in line
    assert f"({mean[1, 0]:+.2%} +- {se[1, 0]:.2%})" in line


def test_the_licence_needs_the_mean_and_two_standard_errors_inside_one_per_cent():
    """A scheme is licensed for a quantity only where |mean| + 2 SE < 1 %: a small mean with a wide scatter is not,
    and one seed (no standard error) licenses nothing."""
    lic = _module().licence
    mean = np.array([[0.002, 0.002, 0.009]])
    se = np.array([[0.001, 0.005, 0.0004]])
    assert lic(mean, se).tolist() == [[True, False, True]]
    assert lic(mean + 0.0006, se).tolist() == [[True, False, False]]
    assert not lic(mean, np.full_like(se, np.nan)).any()


def test_the_seeds_a_licence_needs_follow_from_the_mean_and_the_scatter():
    """With a mean difference of 0.4 % and a per-seed scatter of 1.5 % (SE 0.3 % over 25 seeds), 2 SE must fall under
    the 0.6 % left: sigma / sqrt(n) < 0.3 %, n >= 25; a mean of 1 % or more is licensed by no number of seeds."""
    need = _module().seeds_needed
    mean = np.array([[0.004, 0.012, 0.004]])
    se = np.array([[0.003, 0.001, np.nan]])
    got = need(mean, se, 25)
    assert got[0, 0] == 25.0
    assert np.isinf(got[0, 1]) and np.isinf(got[0, 2])
    # twice the scatter needs four times the seeds
    assert need(mean, 2 * se, 25)[0, 0] == 100.0


def test_overlapping_seeds_or_other_schemes_are_refused(tmp_path):
    ref = np.ones((4, 2, 3))
    a = _study(tmp_path / "a.json", 1, ref, ref)
    b = _study(tmp_path / "b.json", 3, ref, ref)
    with pytest.raises(SystemExit, match="overlap"):
        _module().main(["--combine", a, b])
    d = json.loads(Path(b).read_text())
    d["args"]["seed_start"] = 5
    d["args"]["duration"] = 4.0
    Path(b).write_text(json.dumps(d))
    with pytest.raises(SystemExit, match="duration"):
        _module().main(["--combine", a, b])


def test_a_scheme_pools_over_the_studies_that_ran_it(tmp_path, capsys):
    """A later call that runs only the 10-step scheme: that scheme pools over both calls' seeds (paired with each
    call's own reference), a scheme of the first call alone over its seeds alone; another reference is refused."""
    rng = np.random.default_rng(3)
    ref_a, ref_b = 1.0 + 0.1 * rng.random((4, 2, 3)), 1.0 + 0.1 * rng.random((3, 2, 3))
    sub_a, sub_b = ref_a * 1.02, ref_b * 0.99
    a = _study(tmp_path / "a.json", 1, ref_a, sub_a)
    d = json.loads(Path(a).read_text())
    d["runs"].append({"run": "subcycle20_seeds4", "modes_per_seed": (ref_a * 1.05).tolist()})
    Path(a).write_text(json.dumps(d))
    b = _study(tmp_path / "b.json", 5, ref_b, sub_b)
    assert _module().main(["--combine", a, b]) == 0
    out = capsys.readouterr().out
    rel = np.concatenate([sub_a / ref_a, sub_b / ref_b])[:, 0, 0] - 1.0
    lines = out.splitlines()
    i10 = lines.index("subcycle10")
    assert f"({rel.mean():+.2%} +- {rel.std(ddof=1) / np.sqrt(7):.2%})" in lines[i10 + 1]
    i20 = lines.index("subcycle20 (4 of the 7 seeds)")
    assert "(+5.00% +- 0.00%)" in lines[i20 + 1]
    d = json.loads(Path(b).read_text())
    d["runs"][0]["run"] = "stage_seeds3"
    Path(b).write_text(json.dumps(d))
    with pytest.raises(SystemExit, match="reference"):
        _module().main(["--combine", a, b])

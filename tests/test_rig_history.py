"""Tabulated rig motion (``rig.history``): the cell follows the table, and a run driven by a table of a
sine dissipates like the analytic sine rig."""

import h5py
import numpy as np
import pytest

import warpdamp
import warpdamp.api
from warpdamp.builder import ContactParameters, ModelBuilder, RigMotion
from warpdamp.errors import ConfigError
from warpdamp.geometry import hexagon_cell
from warpdamp.solver import SolverRK4


def test_cell_follows_the_table(device):
    """Heave and tilt from a tabulated history (plus an analytic part) against the exact functions."""
    rate, f = 20000.0, 80.0
    tk = np.arange(2000) / rate
    z = 2e-5 * np.sin(2 * np.pi * f * tk) + 1e-6 * tk / tk[-1]
    th = 1e-3 * np.cos(2 * np.pi * f * tk)
    rig = RigMotion(vz=1e-3, history_rate=rate, history_z=z, history_theta=th)
    b = ModelBuilder(hexagon_cell(0.003, 0.0254), 1)
    b.add_rig_case(rig, [[0.0, 0.0]], [(np.zeros((0, 3)), [], [])], ContactParameters())
    model = b.finalize(device, dt=1e-5)
    st = model.state()
    solver = SolverRK4(model)
    for n in (137, 1000, 1500):
        st.step.assign(np.array([n], dtype=np.int64))
        solver.evaluate(st)
        w, theta, wd, thd = st.cell_kin.numpy()[0]
        t = n * model.dt
        om = 2 * np.pi * f
        assert w == pytest.approx(1e-3 * t + 2e-5 * np.sin(om * t) + 1e-6 * t / tk[-1], rel=1e-4)
        assert wd == pytest.approx(1e-3 + 2e-5 * om * np.cos(om * t) + 1e-6 / tk[-1], rel=2e-3, abs=1e-9)
        assert theta == pytest.approx(1e-3 * np.cos(om * t), rel=1e-4, abs=1e-9)
        assert thd == pytest.approx(-1e-3 * om * np.sin(om * t), rel=2e-3, abs=1e-6)


def test_table_of_a_sine_runs_like_the_sine_rig(device, tmp_path):
    f, gamma = 100.0, 3.0
    A = gamma * 9.80665 / (2 * np.pi * f) ** 2
    t = np.arange(0, 0.021, 1 / 40000.0)
    csv = tmp_path / "motion.csv"
    np.savetxt(csv, np.column_stack([t, A * np.sin(2 * np.pi * f * t)]), delimiter=",", header="t,z", comments="")
    # a short record: the table is exact to ~1e-5 of the motion, so both runs follow the same impacts
    # before the packing's chaos separates them
    base = {"particles": {"per_cell": 6}, "run": {"duration": 0.006, "settle_time": 0.004, "device": device,
                                                  "record_rate": 20000.0}}
    out = {}
    for name, rig in (("sine", {"enabled": True, "frequency": f, "amplitude": A}),
                      ("table", {"enabled": True, "history": str(csv)})):
        path = tmp_path / f"{name}.h5"
        warpdamp.run(warpdamp.load_config(dict(base, rig=rig)), str(path), progress=False)
        with h5py.File(path) as h:
            out[name] = {k: h["energy"][k][0][-1] for k in ("cell_heave_work", "normal_damping", "friction")}
    for k in out["sine"]:
        assert out["table"][k] == pytest.approx(out["sine"][k], rel=0.01)
    assert out["sine"]["normal_damping"] > 0


def test_bad_history_files_name_the_key(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,z\n0,0\n0.1,0\n0.3,0\n0.4,0\n")
    nan = tmp_path / "nan.csv"  # a NaN heave once ran, silently
    nan.write_text("t,z\n0,0\n0.01,0\n0.02,nan\n0.03,0\n0.04,0\n")
    for path, words in ((tmp_path / "missing.csv", "no such file"), (bad, "uniformly"),
                        (nan, "row 3 after the header is not finite")):
        cfg = warpdamp.load_config({"rig": {"enabled": True, "history": str(path)}, "run": {"duration": 0.01}})
        with pytest.raises(ConfigError) as info:
            warpdamp.api.build(cfg, "cpu")
        assert info.value.key == "rig.history" and words in str(info.value)

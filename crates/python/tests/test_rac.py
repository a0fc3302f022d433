"""The Python bindings: models and dynamics against the repository's Pinocchio references,
identities, errors as exceptions, and closed-loop runs that depend only on their spec."""

import json
import pathlib
import threading

import numpy as np
import pytest

import rac

ROOT = pathlib.Path(__file__).resolve().parents[3]
REFERENCE = ROOT / "tests" / "reference"


def reference(robot):
    path = REFERENCE / f"{robot}.json"
    assert path.is_file(), f"missing reference {path}"  # a test without its data fails
    return json.loads(path.read_text())


@pytest.mark.parametrize("robot", ["ur5_robot", "rv4f", "panda"])
def test_dynamics_match_pinocchio(robot):
    ref = reference(robot)
    m = rac.Model.from_urdf(str(REFERENCE / "urdf" / ref["urdf_file"]))
    assert m.nv == ref["nv"]
    for s in ref["samples"][:10]:
        q, v, a = (np.array(s[k]) for k in ("q", "v", "a"))
        np.testing.assert_allclose(m.rnea(q, v, a), s["tau"], atol=1e-9)
        np.testing.assert_allclose(m.crba(q), s["M"], atol=1e-9)
        np.testing.assert_allclose(m.coriolis(q, v), s["C"], atol=1e-9)
        np.testing.assert_allclose(m.gravity(q), s["g"], atol=1e-9)
        np.testing.assert_allclose(m.aba(q, v, np.array(s["aba_tau"])), s["aba_ddq"], atol=1e-7)
        np.testing.assert_allclose(
            m.forward_kinematics(q, ref["ee_frame"]), s["ee_placement"], atol=1e-9
        )


def test_identities_hold():
    m = rac.Model.from_urdf(str(ROOT / "models" / "rv4f.urdf"))
    rng = np.random.default_rng(7)
    q, v, a = (rng.uniform(-1, 1, 6) for _ in range(3))
    mm = m.crba(q)
    np.testing.assert_allclose(mm, mm.T, atol=1e-12)
    np.testing.assert_allclose(m.minv(q) @ mm, np.eye(6), atol=1e-9)
    np.testing.assert_allclose(m.aba(q, v, m.rnea(q, v, a)), a, atol=1e-8)
    np.testing.assert_allclose(m.coriolis(q, v) @ v + m.gravity(q), m.rnea(q, v, np.zeros(6)), atol=1e-9)
    ts = m.task_space(q, v, "tcp")
    j = ts["jacobian"]
    np.testing.assert_allclose(j, m.frame_jacobian(q, "tcp"), atol=1e-12)
    np.testing.assert_allclose(ts["velocity"], j @ v, atol=1e-12)
    jinv = np.linalg.inv(j)
    np.testing.assert_allclose(ts["lambda"], jinv.T @ mm @ jinv, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(ts["p"], jinv.T @ m.gravity(q), atol=1e-8)
    y = m.regressor(q, v, a)
    assert y.shape == (6, 60)


def test_bad_input_raises_with_the_rust_message():
    with pytest.raises(OSError, match="no URDF file"):
        rac.Model.from_urdf("/nonexistent/robot.urdf")
    with pytest.raises(ValueError):
        rac.Model.from_urdf_string("<robot name='x'><link name=")
    m = rac.Model.from_urdf(str(ROOT / "models" / "rv4f.urdf"))
    with pytest.raises(ValueError, match="q"):
        m.rnea(np.zeros(5), np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError):
        m.gravity(np.array([np.nan, 0, 0, 0, 0, 0.0]))
    with pytest.raises(ValueError, match="tcpx"):
        m.frame_jacobian(np.zeros(6), "tcpx")
    with pytest.raises(ValueError, match="unknown controller"):
        rac.paper_cycle("pid")
    spec = rac.paper_cycle()
    spec["period"] = -1.0
    with pytest.raises(ValueError, match="period"):
        rac.run(spec)


def short(controller, seed):
    spec = rac.paper_cycle(controller, period=7.1e-3, seed=seed)
    spec["duration"] = 2.0
    return spec


def test_a_run_depends_only_on_its_spec_also_from_threads():
    specs = [short(c, s) for c in ("ra_physical", "pd_gravity") for s in (1, 2)]
    sequential = [rac.run(s) for s in specs]
    parallel = [None] * len(specs)

    def work(i):
        parallel[i] = rac.run(specs[i])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(specs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(sequential, parallel):
        assert a["summary"] == b["summary"]
        np.testing.assert_array_equal(a["series"]["tau"], b["series"]["tau"])
    # Different seeds and controllers give different runs; the series are consistent.
    assert sequential[0]["summary"] != sequential[1]["summary"]
    out = sequential[0]
    n = len(out["series"]["t"])
    assert out["summary"]["ticks"] == n
    assert out["series"]["q"].shape == (n, 6)
    assert np.isclose(np.sqrt(np.mean(out["series"]["pos_err_mm"] ** 2)), out["summary"]["rms_mm"], rtol=1e-9)
    assert out["spec"]["controller"] == "ra_physical"
    assert len(out["rho"]) == 6


def test_the_robust_adaptive_law_beats_pd_at_equal_feedback_through_python():
    # The paper cycle at the RV-4F's 7.1 ms: the library's verdict (report: 1.24 mm vs 3.38).
    ra = rac.run(rac.paper_cycle("ra_physical", 7.1e-3, 1))
    pd = rac.run(rac.paper_cycle("pd_gravity", 7.1e-3, 1))
    assert ra["rho"] == pd["rho"]
    assert ra["summary"]["rms_mm"] < 0.6 * pd["summary"]["rms_mm"]


def test_the_series_become_a_dataframe():
    import pandas  # installed by ci.sh: a missing one fails the test

    out = rac.run(short("pd_gravity", 1))
    df = rac.to_dataframe(out["series"])
    assert isinstance(df, pandas.DataFrame)
    assert {"t", "pos_err_mm", "tau_0", "tau_5"} <= set(df.columns)
    assert len(df) == len(out["series"]["t"])

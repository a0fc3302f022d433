"""The controller and the payload estimator as Python objects."""

import pathlib

import numpy as np
import pytest

import rac

ROOT = pathlib.Path(__file__).resolve().parents[3]
Q = np.array([0.0, 0.3, 1.5, 0.0, 0.9, 0.0])


@pytest.fixture()
def model():
    return rac.Model.from_urdf(str(ROOT / "models" / "rv4f.urdf"))


def test_at_the_reference_and_at_rest_the_law_is_gravity_compensation(model):
    ctl = rac.TaskController(model, "tcp", "ra_nominal", period=1e-3, q_ref=Q)
    pose = model.forward_kinematics(Q, "tcp")
    tau = ctl.step(Q, np.zeros(6), pose)
    np.testing.assert_allclose(tau, model.gravity(Q), atol=1e-9)
    np.testing.assert_allclose(ctl.torque, tau)
    assert np.linalg.norm(ctl.diagnostics["s"]) < 1e-12


def test_an_error_pushes_back_and_pd_gets_the_same_budget(model):
    pose = model.forward_kinematics(Q, "tcp")
    pose[0, 3] += 0.002
    forces = {}
    for c in ("ra_nominal", "pd_gravity", "computed_torque"):
        ctl = rac.TaskController(model, "tcp", c, period=1e-3, q_ref=Q)
        ctl.step(Q, np.zeros(6), pose)
        forces[c] = ctl.diagnostics["force"]
        assert forces[c][0] > 0.0, c  # towards the reference, along +x
    # The robust term is linear inside its layer: RA's feedback equals PD's at equal budget
    # (their task forces differ only by the model terms, here gravity at rest).
    ra, pd = forces["ra_nominal"], forces["pd_gravity"]
    np.testing.assert_allclose(ra[:3], pd[:3], rtol=1e-6, atol=1e-6)


def test_bad_input_is_refused_and_the_safe_torque_held(model):
    ctl = rac.TaskController(model, "tcp", "ra_nominal", period=1e-3, q_ref=Q)
    pose = model.forward_kinematics(Q, "tcp")
    with pytest.raises(ValueError, match="rotation"):
        ctl.step(Q, np.zeros(6), pose * 2.0)
    with pytest.raises(ValueError):
        ctl.step(np.full(6, np.nan), np.zeros(6), pose)
    assert ctl.diagnostics["safe_output"]
    assert np.all(np.isfinite(ctl.torque))
    with pytest.raises(ValueError, match="unknown preset"):
        rac.TaskController(model, "tcp", preset="fast")
    with pytest.raises(ValueError, match="singular"):
        rac.TaskController(model, "tcp")  # q_ref = 0: the stretched, wrist-singular pose


def test_the_payload_estimator_finds_no_payload_where_there_is_none_and_refuses_nan(model):
    est = rac.PayloadEstimator(model, "tcp", period=1e-3)
    for k in range(4000):
        t = k * 1e-3
        q = Q + 0.3 * np.sin(np.array([1.0, 1.3, 0.7, 2.1, 1.7, 2.9]) * t)
        v = 0.3 * np.array([1.0, 1.3, 0.7, 2.1, 1.7, 2.9]) * np.cos(np.array([1.0, 1.3, 0.7, 2.1, 1.7, 2.9]) * t)
        a = -0.3 * np.array([1.0, 1.3, 0.7, 2.1, 1.7, 2.9]) ** 2 * np.sin(np.array([1.0, 1.3, 0.7, 2.1, 1.7, 2.9]) * t)
        tau = model.rnea(q, v, a)
        status = est.update(q, v, tau)
        assert not status["rejected"]
    mass, com = est.payload
    # The model has friction the rigid-body torques above do not, so the friction estimates
    # may move; the payload must stay near zero.
    assert abs(mass) < 0.1, mass
    before = est.parameters.copy()
    # A NaN sample is a rejected sample (a status, not an exception) that leaves every state.
    assert est.update(np.full(6, np.nan), np.zeros(6), np.zeros(6))["rejected"]
    np.testing.assert_array_equal(est.parameters, before)
    with pytest.raises(ValueError):
        est.update(np.zeros(5), np.zeros(6), np.zeros(6))  # a wrong length is an error
    # The controller takes the estimate as its model.
    ctl = rac.TaskController(model, "tcp", "ra_physical", period=1e-3, q_ref=Q)
    tau = ctl.step(Q, np.zeros(6), model.forward_kinematics(Q, "tcp"), estimator=est)
    assert np.all(np.isfinite(tau))


def test_the_wrench_estimate_finds_a_push_on_the_tool_and_the_law_feeds_it_forward(model):
    # The drives hold against a push F on the tool: tau = rnea - J^T F. The estimate is the
    # wrench the drives supply, -F, and the law adds J^T of it to its torque.
    push = np.array([40.0, -25.0, 60.0, 2.0, -3.0, 1.5])
    est = rac.PayloadEstimator(model, "tcp", period=1e-3, wrench=True)
    assert rac.PayloadEstimator(model, "tcp").wrench is None
    # At rest (the preset aligns q and tau with a 100 Hz velocity filter and estimates
    # friction, both of which a moving test without the sensors' filter would confound).
    tau = model.rnea(Q, np.zeros(6), np.zeros(6)) - model.frame_jacobian(Q, "tcp").T @ push
    for _ in range(1000):
        assert not est.update(Q, np.zeros(6), tau)["rejected"]
    np.testing.assert_allclose(est.wrench, -push, rtol=0.0, atol=0.01 * np.linalg.norm(push))
    pose = model.forward_kinematics(Q, "tcp")
    ctl = rac.TaskController(model, "tcp", "ra_wrench", period=1e-3, q_ref=Q)
    plain = rac.PayloadEstimator(model, "tcp", period=1e-3)
    for e in (est, plain):  # the same bodies and friction: both start from the nominal model
        e.update(Q, np.zeros(6), model.rnea(Q, np.zeros(6), np.zeros(6)))
    with_w = ctl.step(Q, np.zeros(6), pose, estimator=est)
    without = ctl.step(Q, np.zeros(6), pose, estimator=plain)
    jt_w = model.frame_jacobian(Q, "tcp").T @ est.wrench
    assert np.linalg.norm(with_w - without - jt_w) < 0.05 * np.linalg.norm(jt_w)


def test_the_papers_estimator_learns_a_constant_force_and_feeds_the_law(model):
    est = rac.PaperEstimator(model, "tcp", Q, period=1e-3)
    g0 = est.parameters[12:].copy()
    force = np.array([5.0, -3.0, 40.0, 0.5, -0.2, 0.1])
    for k in range(5000):
        xdot = 0.05 * np.sin(np.arange(1, 7) * 1e-3 * k) * np.ones(6)
        status = est.update(xdot, force)
        assert not status["rejected"]
    g = est.parameters[12:]
    # G_k tracks the constant force on every axis (the other terms are excited only weakly).
    assert np.linalg.norm(g - force) < 0.2 * np.linalg.norm(g0 - force), (g0, g)
    assert est.update(np.full(6, np.nan), force)["rejected"]
    with pytest.raises(ValueError, match="xdot"):
        est.update(np.zeros(5), force)
    ctl = rac.TaskController(model, "tcp", "ra_paper", period=1e-3, q_ref=Q)
    tau = ctl.step(Q, np.zeros(6), model.forward_kinematics(Q, "tcp"), estimator=est)
    assert np.all(np.isfinite(tau))
    with pytest.raises(ValueError, match="estimator"):
        ctl.step(Q, np.zeros(6), model.forward_kinematics(Q, "tcp"), estimator=model)

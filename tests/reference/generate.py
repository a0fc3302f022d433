#!/usr/bin/env python3
"""Writes the Pinocchio reference files the tests in `tests/tests/reference_*.rs` read.

Rerun (from the repository root):

    python3 -m venv target/pin-venv
    target/pin-venv/bin/pip install pin==4.1.0 example-robot-data
    target/pin-venv/bin/python tests/reference/generate.py

For every robot below it copies the URDF into `tests/reference/urdf/` and writes
`tests/reference/<robot>.json`: 25 seeded random states and, at each, what Pinocchio 4.1.0
computes (the `schema` string of each file says what every field means). The states are
drawn with a fixed seed per robot, so a rerun with the same versions rewrites the same files.
"""

import hashlib
import json
import os
import shutil
import sys

import numpy as np
import pinocchio as pin

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SAMPLES = 25
LAMBDA_MAX_CONDITION = 1e6


def erd(*parts):
    """A file of the example-robot-data package (installed by pip under cmeel.prefix)."""
    import site

    for sp in site.getsitepackages():
        base = os.path.join(sp, "cmeel.prefix", "share", "example-robot-data", "robots")
        if os.path.isdir(base):
            return os.path.join(base, *parts)
    raise SystemExit("example-robot-data not found: pip install example-robot-data")


# (name, source URDF, end-effector frame)
ROBOTS = [
    ("ur5_robot", lambda: erd("ur_description", "urdf", "ur5_robot.urdf"), "tool0"),
    ("panda", lambda: erd("panda_description", "urdf", "panda.urdf"), "panda_hand_tcp"),
    ("rv4f", lambda: os.path.join(ROOT, "models", "rv4f.urdf"), "tcp"),
    ("ur10_robot", lambda: erd("ur_description", "urdf", "ur10_robot.urdf"), "tool0"),
    ("kinova", lambda: erd("kinova_description", "robots", "kinova.urdf"), "j2s6s200_end_effector"),
]

SCHEMA = """Pinocchio reference values for one fixed-base robot, written by tests/reference/generate.py.
Matrices are lists of rows, vectors lists; SI units. Joint-space quantities follow `joint_names`
(Pinocchio's joint order: depth-first from the root link, children of a branching link by
joint name). Each sample: q (one angle per movable joint; continuous joints as an angle too,
`q_pinocchio` is Pinocchio's cos/sin form), v, a; tau = rnea(q, v, a); M = crba (symmetric);
C = computeCoriolisMatrix(q, v) (Mdot - 2C skew); g = computeGeneralizedGravity(q);
ee_placement = 4x4 world_T_ee of frame `ee_frame`; ee_jacobian_lwa = frame Jacobian in
LOCAL_WORLD_ALIGNED, rows [linear; angular]; ee_dJdt_lwa its time derivative along v;
ee_dJdt_v_lwa = classical acceleration of the frame at a = 0 ([linear; angular]);
lambda = (J M^-1 J^T)^-1 or null when its condition exceeds `lambda_max_condition`;
aba_ddq = aba(q, v, aba_tau); regressor = computeJointTorqueRegressor(q, v, a) with
tau = regressor @ dynamic_parameters, each body [m, m c_x, m c_y, m c_z, Ixx, Ixy, Iyy, Ixz,
Iyz, Izz] about its joint frame; task_mu = J^-T (C - M J^-1 dJ/dt) J^-1 and task_p = J^-T g
when nv = 6 and lambda is not null; link_placements: 4x4 world placement of every URDF link.
Mimic tags are ignored (independent joints); no armature (a `.rac` sidecar is not read)."""


def mat(m):
    return [[float(x) for x in row] for row in np.asarray(m)]


def vec(v):
    return [float(x) for x in np.asarray(v).ravel()]


def generate(name, urdf_src, ee):
    urdf_dst = os.path.join(HERE, "urdf", name + ".urdf")
    shutil.copyfile(urdf_src, urdf_dst)
    with open(urdf_dst, "rb") as f:
        sha = hashlib.sha256(f.read()).hexdigest()
    model = pin.buildModelFromUrdf(urdf_dst)
    data = model.createData()
    fid = model.getFrameId(ee)
    if fid >= len(model.frames):
        raise SystemExit(f"{name}: no frame {ee}")
    names = [model.names[j] for j in range(1, model.njoints)]
    continuous = [model.names[j] for j in range(1, model.njoints) if model.joints[j].nq == 2]
    rng = np.random.default_rng(sum(map(ord, name)))
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    params = np.concatenate([model.inertias[j].toDynamicParameters() for j in range(1, model.njoints)])
    samples = []
    for _ in range(SAMPLES):
        q = np.zeros(model.nv)
        for j in range(1, model.njoints):
            jm = model.joints[j]
            lo = model.lowerPositionLimit[jm.idx_q]
            hi = model.upperPositionLimit[jm.idx_q]
            if jm.nq == 2 or not (np.isfinite(lo) and np.isfinite(hi)) or hi - lo > 2 * np.pi:
                lo, hi = -np.pi, np.pi
            q[jm.idx_v] = rng.uniform(lo, hi)
        v = rng.uniform(-1.0, 1.0, model.nv)
        a = rng.uniform(-1.0, 1.0, model.nv)
        qp = np.zeros(model.nq)
        for j in range(1, model.njoints):
            jm = model.joints[j]
            if jm.nq == 2:
                qp[jm.idx_q] = np.cos(q[jm.idx_v])
                qp[jm.idx_q + 1] = np.sin(q[jm.idx_v])
            else:
                qp[jm.idx_q] = q[jm.idx_v]
        tau = pin.rnea(model, data, qp, v, a).copy()
        M = pin.crba(model, data, qp).copy()
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(model, data, qp, v).copy()
        g = pin.computeGeneralizedGravity(model, data, qp).copy()
        pin.forwardKinematics(model, data, qp, v, 0 * v)
        pin.updateFramePlacements(model, data)
        placement = data.oMf[fid].homogeneous.copy()
        links = {}
        for f in model.frames:
            if f.type == pin.FrameType.BODY:
                links[f.name] = mat(data.oMf[model.getFrameId(f.name)].homogeneous)
        dJv = pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector.copy()
        J = pin.computeFrameJacobian(model, data, qp, fid, lwa).copy()
        pin.computeJointJacobiansTimeVariation(model, data, qp, v)
        pin.updateFramePlacements(model, data)
        dJ = pin.getFrameJacobianTimeVariation(model, data, fid, lwa).copy()
        A = J @ np.linalg.solve(M, J.T)
        cond = float(np.linalg.cond(A))
        lam = np.linalg.inv(A) if cond <= LAMBDA_MAX_CONDITION else None
        aba_tau = rng.uniform(-5.0, 5.0, model.nv)
        ddq = pin.aba(model, data, qp, v, aba_tau).copy()
        Y = pin.computeJointTorqueRegressor(model, data, qp, v, a).copy()
        mu = p = None
        if model.nv == 6 and lam is not None:
            Ji = np.linalg.inv(J)
            mu = Ji.T @ (C - M @ Ji @ dJ) @ Ji
            p = Ji.T @ g
        samples.append(
            {
                "q": vec(q),
                "q_pinocchio": vec(qp),
                "v": vec(v),
                "a": vec(a),
                "tau": vec(tau),
                "M": mat(M),
                "C": mat(C),
                "g": vec(g),
                "ee_placement": mat(placement),
                "ee_jacobian_lwa": mat(J),
                "ee_dJdt_lwa": mat(dJ),
                "ee_dJdt_v_lwa": vec(dJv),
                "lambda_inv_condition": cond,
                "lambda": None if lam is None else mat(lam),
                "aba_tau": vec(aba_tau),
                "aba_ddq": vec(ddq),
                "regressor": mat(Y),
                "task_mu": None if mu is None else mat(mu),
                "task_p": None if p is None else vec(p),
                "link_placements": links,
            }
        )
        # Self-checks: the identities the file promises.
        assert np.allclose(Y @ params, tau, atol=1e-9 * (1 + np.abs(tau).max()))
        assert np.allclose(M @ ddq + C @ v + g, aba_tau, atol=1e-8)
    out = {
        "schema": SCHEMA,
        "generator": "tests/reference/generate.py",
        "pinocchio_version": pin.__version__,
        "numpy_version": np.__version__,
        "robot": name,
        "urdf_file": name + ".urdf",
        "urdf_sha256": sha,
        "gravity": vec(model.gravity.linear),
        "nv": model.nv,
        "joint_names": names,
        "continuous_joints": continuous,
        "ee_frame": ee,
        "lambda_max_condition": LAMBDA_MAX_CONDITION,
        "dynamic_parameters": vec(params),
        "samples": samples,
    }
    with open(os.path.join(HERE, name + ".json"), "w") as f:
        json.dump(out, f, indent=0)
        f.write("\n")
    print(f"{name}: nv {model.nv}, {len(samples)} samples, ee {ee}")


if __name__ == "__main__":
    for name, src, ee in ROBOTS:
        generate(name, src(), ee)

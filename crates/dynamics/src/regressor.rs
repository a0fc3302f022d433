//! Inertial parameters `π` and the joint torque regressor `Y(q, q̇, q̈)` with `τ = Y π`.

use nalgebra::{DMatrix, DVector, SMatrix, Vector3};
use rac_kinematics::{Inertia, JointId, Model, Motion, check_vector, joint_placements_unchecked};

use crate::crba::{world_axes_and_inertias, world_motion_axis};
use crate::data::Data;
use crate::error::Error;
use crate::rnea::{rnea_backward_tau, rnea_passes};

/// The stacked inertial parameters `π` (length 10·nv): per body, in joint order,
/// `[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]` in the joint frame, rotational
/// inertia about the joint-frame origin (Pinocchio's order).
pub fn inertial_parameters(model: &Model) -> DVector<f64> {
    let mut pi = DVector::zeros(10 * model.nv());
    for (i, b) in model.body_inertias().iter().enumerate() {
        pi.rows_mut(10 * i, 10).copy_from_slice(&b.to_parameters());
    }
    pi
}

/// The model with its body inertias replaced by the parameters `pi` (layout of
/// [`inertial_parameters`]). Each body must be physical (mass ≥ 0, rotational inertia
/// about the COM positive semi-definite and satisfying the triangle inequality).
pub fn model_with_parameters(model: &Model, pi: &[f64]) -> Result<Model, Error> {
    check_vector("pi", pi, 10 * model.nv())?;
    let mut bodies = Vec::with_capacity(model.nv());
    for i in 0..model.nv() {
        let mut p = [0.0; 10];
        p.copy_from_slice(&pi[10 * i..10 * i + 10]);
        bodies.push(Inertia::from_parameters(&p));
    }
    for (body, (b, j)) in bodies.iter().zip(model.joints()).enumerate() {
        rac_kinematics::check_inertia(&format!("body of joint `{}`", j.name), b).map_err(
            |source| Error::Parameters {
                body,
                joint: j.name.clone(),
                source,
            },
        )?;
    }
    Ok(model.clone().with_body_inertias(&bodies)?)
}

/// The body regressor: the 6×10 matrix with `I a + v ×* I v = Yb(v, a) π_body` for a body
/// with twist `v` and spatial acceleration `a` in its own frame.
pub fn body_regressor(v: &Motion, a: &Motion) -> SMatrix<f64, 6, 10> {
    let w = v.angular;
    let alpha = a.angular;
    let abar = a.linear + w.cross(&v.linear);
    let mut y = SMatrix::<f64, 6, 10>::zeros();
    y.fixed_view_mut::<3, 1>(0, 0).copy_from(&abar);
    for k in 0..3 {
        let e = Vector3::ith(k, 1.0);
        let lin = alpha.cross(&e) + w.cross(&w.cross(&e));
        let ang = e.cross(&abar);
        y.fixed_view_mut::<3, 1>(0, 1 + k).copy_from(&lin);
        y.fixed_view_mut::<3, 1>(3, 1 + k).copy_from(&ang);
    }
    // Columns of the map from (Ixx, Ixy, Iyy, Ixz, Iyz, Izz) to I·x.
    let l = |x: &Vector3<f64>| {
        [
            Vector3::new(x.x, 0.0, 0.0),
            Vector3::new(x.y, x.x, 0.0),
            Vector3::new(0.0, x.y, 0.0),
            Vector3::new(x.z, 0.0, x.x),
            Vector3::new(0.0, x.z, x.y),
            Vector3::new(0.0, 0.0, x.z),
        ]
    };
    let (la, lw) = (l(&alpha), l(&w));
    for k in 0..6 {
        let ang = la[k] + w.cross(&lw[k]);
        y.fixed_view_mut::<3, 1>(3, 4 + k).copy_from(&ang);
    }
    y
}

/// The joint torque regressor `Y(q, q̇, q̈)` (nv × 10·nv) with `Y π = τ − diag(armature) q̈`
/// (armature is not an inertial parameter), in [`Data::regressor`].
pub fn joint_torque_regressor<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> Result<&'d DMatrix<f64>, Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    check_vector("v", v, model.nv())?;
    check_vector("a", a, model.nv())?;
    joint_placements_unchecked(model, &mut data.kin, q);
    rnea_passes(model, data, v, a, None);
    world_axes_and_inertias(model, model.body_inertias(), data);
    data.regressor.as_mut_slice().fill(0.0);
    for i in 0..model.nv() {
        let yb = body_regressor(&data.v[i], &data.a[i]);
        let w = data.kin.world_from_joint(i).force_matrix() * yb;
        data.body_regressor[i] = w;
        for &j in model.support(JointId(i)) {
            let row = w.tr_mul(&data.psi[j]);
            for k in 0..10 {
                data.regressor[(j, 10 * i + k)] = row[k];
            }
        }
    }
    crate::error::finite_result("joint torque regressor", data.regressor.as_slice())?;
    Ok(&data.regressor)
}

/// The columns of body `body` in the joint torque regressor (nv × 10: `Y_body π_body` is
/// that body's share of `τ`), in [`Data::body_torque_regressor`], and from the same passes
/// the inverse dynamics `τ(q, q̇, q̈)` of the model (armature included) in [`Data::tau`]:
/// what a payload estimator needs per sample — the payload's regressor on the last body and
/// the known robot's torque — at a sixth of [`joint_torque_regressor`]'s body products on a
/// 6-joint arm and without a second RNEA. The columns equal the full regressor's columns
/// `10·body … 10·body + 9` exactly (same arithmetic).
pub fn body_torque_regressor<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    body: JointId,
) -> Result<&'d DMatrix<f64>, Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    check_vector("v", v, model.nv())?;
    check_vector("a", a, model.nv())?;
    if body.0 >= model.nv() {
        return Err(Error::Config {
            field: "body",
            value: body.0 as f64,
            reason: "must be a joint of the model (an index below nv)",
        });
    }
    joint_placements_unchecked(model, &mut data.kin, q);
    rnea_passes(model, data, v, a, None);
    let i = body.0;
    let yb = body_regressor(&data.v[i], &data.a[i]);
    let w = data.kin.world_from_joint(i).force_matrix() * yb;
    data.body_regressor[i] = w;
    data.body_columns.as_mut_slice().fill(0.0);
    for &j in model.support(body) {
        // Not kept in `data.psi`: nothing reads it after this function, and the copy read
        // back the axis' just-stored parts as one wider load, which waits for the stores
        // (a quarter of this function's time).
        let psi = world_motion_axis(model, data, j);
        let row = w.tr_mul(&psi);
        for k in 0..10 {
            data.body_columns[(j, k)] = row[k];
        }
    }
    rnea_backward_tau(model, data, a);
    crate::error::finite_result("rnea", data.tau.as_slice())?;
    crate::error::finite_result("body torque regressor", data.body_columns.as_slice())?;
    Ok(&data.body_columns)
}

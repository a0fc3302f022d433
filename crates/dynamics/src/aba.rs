//! Forward dynamics by the articulated-body algorithm (world-frame form).

use nalgebra::{DVector, Vector3, Vector6};
use rac_kinematics::{Force, Model, Motion, check_vector, joint_placements_unchecked};

use crate::crba::{motion, world_axes_and_inertias};
use crate::data::Data;
use crate::error::Error;

fn aba_impl(
    model: &Model,
    data: &mut Data,
    v: &[f64],
    tau: &[f64],
    fext: Option<&[Force]>,
) -> Result<(), Error> {
    world_axes_and_inertias(model, model.body_inertias(), data);
    let n = model.nv();
    for i in 0..n {
        let parent_v = match model.joints()[i].parent {
            Some(p) => data.ov[p.0],
            None => Motion::zero(),
        };
        let vj = motion(&data.psi[i]) * v[i];
        let ov = parent_v + vj;
        data.ov[i] = ov;
        data.c_bias[i] = ov.cross_motion(&vj).to_vector();
        let yi = data.ycrb[i];
        let mut pa = ov.cross_force(&yi.mul(&ov));
        // A body no force acts on (every body while the robot touches nothing) skips the
        // transform: `pa − X·0` is `pa` (up to the sign of an exact zero).
        if let Some(fe) = fext
            && (fe[i].linear != Vector3::zeros() || fe[i].angular != Vector3::zeros())
        {
            pa = pa - data.kin.world_from_joint(i).act_force(&fe[i]);
        }
        data.pa[i] = pa.to_vector();
        yi.write_matrix(&mut data.ic[i]);
    }
    for i in (0..n).rev() {
        let joint = &model.joints()[i];
        let psi = data.psi[i];
        let u = data.ic[i] * psi;
        let d = psi.dot(&u) + joint.armature;
        if !(d > 0.0 && d.is_finite()) {
            return Err(Error::MassMatrixNotPositive {
                joint: joint.name.clone(),
                pivot: d,
            });
        }
        let uu = tau[i] - psi.dot(&data.pa[i]);
        // One division a joint: its reciprocal scales u, uu and the forward pass's q̈ (eight
        // divisions a joint before, whose throughput bounded the backward pass).
        let inv_d = 1.0 / d;
        data.u[i] = u;
        data.d[i] = inv_d;
        data.uu[i] = uu;
        if let Some(p) = joint.parent {
            // `I_art = I − u uᵀ/d` added into the parent's and `I_art c` accumulated, column
            // by column in one pass: the same operations in the same order as the matrix
            // expressions `ia − u (uᵀ/d)` and `ia_art * c` (nalgebra's product sums the
            // columns in order), without the two 6×6 temporaries.
            let (before, from_i) = data.ic.split_at_mut(i);
            let (ia, ip) = (from_i[0].as_slice(), before[p.0].as_mut_slice());
            let c = &data.c_bias[i];
            let us: [f64; 6] = u.into();
            let ws: [f64; 6] = (u * inv_d).into();
            let mut art_c = [0.0; 6];
            for (k, (col, pcol)) in ia.chunks_exact(6).zip(ip.chunks_exact_mut(6)).enumerate() {
                let (w, ck) = (ws[k], c[k]);
                for r in 0..6 {
                    let art = col[r] - us[r] * w;
                    pcol[r] += art;
                    art_c[r] = if k == 0 {
                        art * ck
                    } else {
                        art * ck + art_c[r]
                    };
                }
            }
            let pa = data.pa[i] + Vector6::from(art_c) + u * (uu * inv_d);
            data.pa[p.0] += pa;
        }
    }
    let a0 = Motion::new(-model.gravity(), Vector3::zeros()).to_vector();
    for i in 0..n {
        let ap: Vector6<f64> = match model.joints()[i].parent {
            Some(p) => data.oa[p.0],
            None => a0,
        };
        let ai = ap + data.c_bias[i];
        let qdd = (data.uu[i] - data.u[i].dot(&ai)) * data.d[i];
        data.ddq[i] = qdd;
        data.oa[i] = ai + data.psi[i] * qdd;
    }
    Ok(())
}

/// Forward dynamics `q̈ = M⁻¹ (τ − C q̇ − g)` (armature included) by the articulated-body
/// algorithm, in [`Data::ddq`].
pub fn aba<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
) -> Result<&'d DVector<f64>, Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    check_vector("v", v, model.nv())?;
    check_vector("tau", tau, model.nv())?;
    joint_placements_unchecked(model, &mut data.kin, q);
    aba_impl(model, data, v, tau, None)?;
    crate::error::finite_result("aba", data.ddq.as_slice())?;
    Ok(&data.ddq)
}

/// [`aba`] with external spatial forces on the bodies (one per joint, in joint frames, as
/// for [`crate::rnea_with_external_forces`]).
pub fn aba_with_external_forces<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    tau: &[f64],
    fext: &[Force],
) -> Result<&'d DVector<f64>, Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    check_vector("v", v, model.nv())?;
    check_vector("tau", tau, model.nv())?;
    crate::rnea::check_fext(model, fext)?;
    joint_placements_unchecked(model, &mut data.kin, q);
    aba_impl(model, data, v, tau, Some(fext))?;
    crate::error::finite_result("aba", data.ddq.as_slice())?;
    Ok(&data.ddq)
}

/// [`aba_with_external_forces`] on the placements already in `data.kin`: for a caller that
/// has just run [`rac_kinematics::forward_kinematics_unchecked`] (or [`rac_kinematics::joint_placements_unchecked`], or a checked variant) at the
/// same `q` — the plant, which needs the placements for its contact forces first — so the
/// kinematics is not computed twice. Placements from another `q` give another robot's
/// accelerations: the caller guarantees they match.
pub fn aba_with_external_forces_from_placements<'d>(
    model: &Model,
    data: &'d mut Data,
    v: &[f64],
    tau: &[f64],
    fext: &[Force],
) -> Result<&'d DVector<f64>, Error> {
    data.check(model)?;
    check_vector("v", v, model.nv())?;
    check_vector("tau", tau, model.nv())?;
    crate::rnea::check_fext(model, fext)?;
    aba_impl(model, data, v, tau, Some(fext))?;
    crate::error::finite_result("aba", data.ddq.as_slice())?;
    Ok(&data.ddq)
}

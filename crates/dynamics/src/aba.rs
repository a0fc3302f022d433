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
    // The arms rac ships with the size a constant (loops unrolled); any other the same body.
    match model.nv() {
        6 => aba_passes(model, data, v, tau, fext, 6),
        7 => aba_passes(model, data, v, tau, fext, 7),
        n => aba_passes(model, data, v, tau, fext, n),
    }
}

/// ABA's three passes on `n` joints, after the world axes and inertias. Every array is cut
/// to `n` entries first, so that the loops' indices need no bounds checks (and, inlined with
/// `n` a constant, unroll); a parent's index is checked still.
#[inline(always)]
fn aba_passes(
    model: &Model,
    data: &mut Data,
    v: &[f64],
    tau: &[f64],
    fext: Option<&[Force]>,
    n: usize,
) -> Result<(), Error> {
    let Data {
        kin,
        psi,
        ov,
        oa,
        ycrb,
        ic,
        pa,
        u,
        d,
        uu,
        c_bias,
        ddq,
        ..
    } = data;
    let joints = &model.joints()[..n];
    let (psi, ycrb) = (&psi[..n], &ycrb[..n]);
    let (ov, oa, ic, pa) = (&mut ov[..n], &mut oa[..n], &mut ic[..n], &mut pa[..n]);
    let (u, d, uu, c_bias) = (&mut u[..n], &mut d[..n], &mut uu[..n], &mut c_bias[..n]);
    let ddq = &mut ddq.as_mut_slice()[..n];
    let (v, tau) = (&v[..n], &tau[..n]);
    let fext = fext.map(|f| &f[..n]);
    for i in 0..n {
        let parent_v = match joints[i].parent {
            Some(p) => ov[p.0],
            None => Motion::zero(),
        };
        let vj = motion(&psi[i]) * v[i];
        let ovi = parent_v + vj;
        ov[i] = ovi;
        c_bias[i] = ovi.cross_motion(&vj).to_vector();
        let yi = ycrb[i];
        let mut pai = ovi.cross_force(&yi.mul(&ovi));
        // A body no force acts on (every body while the robot touches nothing) skips the
        // transform: `pa − X·0` is `pa` (up to the sign of an exact zero).
        if let Some(fe) = fext
            && (fe[i].linear != Vector3::zeros() || fe[i].angular != Vector3::zeros())
        {
            pai = pai - kin.world_from_joint(i).act_force(&fe[i]);
        }
        pa[i] = pai.to_vector();
        yi.write_matrix(&mut ic[i]);
    }
    for i in (0..n).rev() {
        let joint = &joints[i];
        let psii = psi[i];
        let ui = ic[i] * psii;
        let di = psii.dot(&ui) + joint.armature;
        if !(di > 0.0 && di.is_finite()) {
            return Err(Error::MassMatrixNotPositive {
                joint: joint.name.clone(),
                pivot: di,
            });
        }
        let uui = tau[i] - psii.dot(&pa[i]);
        // One division a joint: its reciprocal scales u, uu and the forward pass's q̈ (eight
        // divisions a joint before, whose throughput bounded the backward pass).
        let inv_d = 1.0 / di;
        u[i] = ui;
        d[i] = inv_d;
        uu[i] = uui;
        if let Some(p) = joint.parent {
            // `I_art = I − u uᵀ/d` added into the parent's and `I_art c` accumulated, column
            // by column in one pass: the same operations in the same order as the matrix
            // expressions `ia − u (uᵀ/d)` and `ia_art * c` (nalgebra's product sums the
            // columns in order), without the two 6×6 temporaries.
            let (before, from_i) = ic.split_at_mut(i);
            let (ia, ip) = (from_i[0].as_slice(), before[p.0].as_mut_slice());
            let c = &c_bias[i];
            let us: [f64; 6] = ui.into();
            let ws: [f64; 6] = (ui * inv_d).into();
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
            let pai = pa[i] + Vector6::from(art_c) + ui * (uui * inv_d);
            pa[p.0] += pai;
        }
    }
    let a0 = Motion::new(-model.gravity(), Vector3::zeros()).to_vector();
    for i in 0..n {
        let ap: Vector6<f64> = match joints[i].parent {
            Some(p) => oa[p.0],
            None => a0,
        };
        let ai = ap + c_bias[i];
        let qdd = (uu[i] - u[i].dot(&ai)) * d[i];
        ddq[i] = qdd;
        oa[i] = ai + psi[i] * qdd;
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

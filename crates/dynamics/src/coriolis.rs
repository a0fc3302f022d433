//! The Coriolis matrix `C(q, q̇)` with `Ṁ − 2C` skew-symmetric (the Christoffel-consistent
//! one), computed together with `M` and `g` from world composite inertias
//! (Echeandia & Wensing 2021, as in Pinocchio's `computeCoriolisMatrix`).

use nalgebra::{DMatrix, Vector3};
use rac_kinematics::{JointId, Model, Motion, check_vector, joint_placements_unchecked};

use crate::crba::{motion, world_axes_and_inertias};
use crate::data::Data;
use crate::error::Error;
use crate::inertia::CoriolisBlock;

/// `M`, `C` and `g` in one sweep; placements computed.
pub(crate) fn mass_coriolis_gravity_passes(
    model: &Model,
    bodies: &[rac_kinematics::Inertia],
    data: &mut Data,
    v: &[f64],
) {
    world_axes_and_inertias(model, bodies, data);
    mass_coriolis_gravity_sweep(model, data, v);
}

/// The sweep of [`mass_coriolis_gravity_passes`] once `data.psi` holds the world axes and
/// `data.ycrb` the world body inertias.
pub(crate) fn mass_coriolis_gravity_sweep(model: &Model, data: &mut Data, v: &[f64]) {
    let n = model.nv();
    for i in 0..n {
        let parent_v = match model.joints()[i].parent {
            Some(p) => data.ov[p.0],
            None => Motion::zero(),
        };
        let ov = parent_v + motion(&data.psi[i]) * v[i];
        data.ov[i] = ov;
        data.psi_dot[i] = ov.cross_motion(&motion(&data.psi[i])).to_vector();
        data.bc[i] = CoriolisBlock::new(&data.ycrb[i], &ov);
    }
    let a0 = Motion::new(-model.gravity(), Vector3::zeros());
    for j in (0..n).rev() {
        // The composites of j's subtree (the children were added below).
        let (ic, bc) = (data.ycrb[j], data.bc[j]);
        let psi_j = data.psi[j];
        let f1 = ic.mul(&motion(&data.psi_dot[j])).to_vector() + bc.mul(&psi_j);
        let f2 = ic.mul(&motion(&psi_j)).to_vector();
        let f3 = bc.tr_mul(&psi_j);
        data.c[(j, j)] = psi_j.dot(&f1);
        data.m[(j, j)] = psi_j.dot(&f2) + model.joints()[j].armature;
        data.g[j] = psi_j.dot(&ic.mul(&a0).to_vector());
        let support = model.support(JointId(j));
        for &i in &support[..support.len() - 1] {
            data.c[(i, j)] = data.psi[i].dot(&f1);
            data.c[(j, i)] = data.psi_dot[i].dot(&f2) + data.psi[i].dot(&f3);
            let mij = data.psi[i].dot(&f2);
            data.m[(i, j)] = mij;
            data.m[(j, i)] = mij;
        }
        if let Some(p) = model.joints()[j].parent {
            data.ycrb[p.0].add_assign(&ic);
            data.bc[p.0].add_assign(&bc);
        }
    }
    data.factorized = false;
}

/// `M`, `C` and `g` of `estimated` as `nominal`'s plus the share of body `k`, whose inertia
/// (world, about the origin) differs from the one `nominal` was swept with by `dy`. The
/// sweep is linear in the inertias, and body `k` enters only the composites of the joints
/// that support it, so its share is the sweep's terms for `j ∈ support(k)` with every
/// composite equal to `dy` (and its Coriolis block `B(dy, v_k)`, linear in `dy` too).
/// `nominal` holds a finished sweep at the same state (axes, their derivatives, the bodies'
/// velocities); `estimated` gets only `M`, `C` and `g`.
pub(crate) fn mass_coriolis_gravity_one_body(
    model: &Model,
    nominal: &Data,
    estimated: &mut Data,
    k: usize,
    dy: &crate::inertia::OriginInertia,
) {
    estimated.m.copy_from(&nominal.m);
    estimated.c.copy_from(&nominal.c);
    estimated.g.copy_from(&nominal.g);
    let bc = CoriolisBlock::new(dy, &nominal.ov[k]);
    let a0 = Motion::new(-model.gravity(), Vector3::zeros());
    let dy_a0 = dy.mul(&a0).to_vector();
    for &j in model.support(JointId(k)) {
        let psi_j = nominal.psi[j];
        let f1 = dy.mul(&motion(&nominal.psi_dot[j])).to_vector() + bc.mul(&psi_j);
        let f2 = dy.mul(&motion(&psi_j)).to_vector();
        let f3 = bc.tr_mul(&psi_j);
        estimated.c[(j, j)] += psi_j.dot(&f1);
        estimated.m[(j, j)] += psi_j.dot(&f2);
        estimated.g[j] += psi_j.dot(&dy_a0);
        let support = model.support(JointId(j));
        for &i in &support[..support.len() - 1] {
            estimated.c[(i, j)] += nominal.psi[i].dot(&f1);
            estimated.c[(j, i)] += nominal.psi_dot[i].dot(&f2) + nominal.psi[i].dot(&f3);
            let mij = nominal.psi[i].dot(&f2);
            estimated.m[(i, j)] += mij;
            estimated.m[(j, i)] += mij;
        }
    }
    estimated.factorized = false;
}

/// The Coriolis matrix `C(q, q̇)` (nv × nv) such that `C q̇ + g = h(q, q̇)` and `Ṁ − 2C`
/// is skew-symmetric, in [`Data::coriolis`]. Also leaves `M(q)` and `g(q)` in `data`.
pub fn coriolis_matrix<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
) -> Result<&'d DMatrix<f64>, Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    check_vector("v", v, model.nv())?;
    joint_placements_unchecked(model, &mut data.kin, q);
    data.c.as_mut_slice().fill(0.0);
    data.m.as_mut_slice().fill(0.0);
    mass_coriolis_gravity_passes(model, model.body_inertias(), data, v);
    crate::error::finite_result("coriolis matrix", data.c.as_slice())?;
    Ok(&data.c)
}

//! The Coriolis matrix `C(q, q̇)` with `Ṁ − 2C` skew-symmetric (the Christoffel-consistent
//! one), computed together with `M` and `g` from world composite inertias
//! (Echeandia & Wensing 2021, as in Pinocchio's `computeCoriolisMatrix`).

use nalgebra::{DMatrix, Vector3};
use rac_kinematics::{JointId, Model, Motion, check_vector, joint_placements_unchecked};

use crate::crba::{motion, world_axes_and_inertias};
use crate::data::Data;
use crate::error::Error;
use crate::inertia::{CoriolisBlock, Lanes};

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
    let a0 = Motion::new(-model.gravity(), Vector3::zeros()).to_vector();
    for j in (0..n).rev() {
        // The composites of j's subtree (the children were added below).
        let (ic, bc) = (data.ycrb[j], data.bc[j]);
        // The composite's three products in four-lane vectors (the same numbers as `ic.mul`).
        let lanes = Lanes::from(&ic);
        let psi_j = data.psi[j];
        let f1 = lanes.mul_motion(&data.psi_dot[j]) + bc.mul(&psi_j);
        let f2 = lanes.mul_motion(&psi_j);
        let f3 = bc.tr_mul(&psi_j);
        data.c[(j, j)] = psi_j.dot(&f1);
        data.m[(j, j)] = psi_j.dot(&f2) + model.joints()[j].armature;
        data.g[j] = psi_j.dot(&lanes.mul_motion(&a0));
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

/// `M` and `g` of [`mass_coriolis_gravity_sweep`] without `C` (and without the bodies'
/// velocities and axis derivatives it needs): the same operations on the same composites,
/// so the same `M` and `g` bit for bit, at about a third of the work. `data.c` is zeroed.
pub(crate) fn mass_gravity_sweep(model: &Model, data: &mut Data) {
    let n = model.nv();
    let a0 = Motion::new(-model.gravity(), Vector3::zeros()).to_vector();
    for j in (0..n).rev() {
        let ic = data.ycrb[j];
        let lanes = Lanes::from(&ic);
        let psi_j = data.psi[j];
        let f2 = lanes.mul_motion(&psi_j);
        data.m[(j, j)] = psi_j.dot(&f2) + model.joints()[j].armature;
        data.g[j] = psi_j.dot(&lanes.mul_motion(&a0));
        let support = model.support(JointId(j));
        for &i in &support[..support.len() - 1] {
            let mij = data.psi[i].dot(&f2);
            data.m[(i, j)] = mij;
            data.m[(j, i)] = mij;
        }
        if let Some(p) = model.joints()[j].parent {
            data.ycrb[p.0].add_assign(&ic);
        }
    }
    data.c.as_mut_slice().fill(0.0);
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
    // Every entry gets at most one term. When every joint supports `k` (a payload at a
    // chain's end) every entry gets one, written as `nominal + term` without copying
    // `nominal` first: reading back entries that a copy has just stored would wait for the
    // copy's stores. Otherwise the copy, then the terms added. The same numbers either way.
    let n = model.nv();
    let all = model.support(JointId(k)).len() == n;
    if !all {
        estimated.m.copy_from(&nominal.m);
        estimated.c.copy_from(&nominal.c);
        estimated.g.copy_from(&nominal.g);
    }
    let (m0, c0, g0) = (
        nominal.m.as_slice(),
        nominal.c.as_slice(),
        nominal.g.as_slice(),
    );
    let (m, c, g) = (
        estimated.m.as_mut_slice(),
        estimated.c.as_mut_slice(),
        estimated.g.as_mut_slice(),
    );
    // `x ← base + term`, base the nominal entry or the copy of it already in `x`.
    let add = |x: &mut f64, nominal: f64, term: f64| *x = if all { nominal } else { *x } + term;
    let bc = CoriolisBlock::new(dy, &nominal.ov[k]);
    let a0 = Motion::new(-model.gravity(), Vector3::zeros());
    let dy_a0 = dy.mul(&a0).to_vector();
    for &j in model.support(JointId(k)) {
        let psi_j = nominal.psi[j];
        let f1 = dy.mul(&motion(&nominal.psi_dot[j])).to_vector() + bc.mul(&psi_j);
        let f2 = dy.mul(&motion(&psi_j)).to_vector();
        let f3 = bc.tr_mul(&psi_j);
        let jj = j + j * n;
        add(&mut c[jj], c0[jj], psi_j.dot(&f1));
        add(&mut m[jj], m0[jj], psi_j.dot(&f2));
        add(&mut g[j], g0[j], psi_j.dot(&dy_a0));
        let support = model.support(JointId(j));
        for &i in &support[..support.len() - 1] {
            let (ij, ji) = (i + j * n, j + i * n);
            add(&mut c[ij], c0[ij], nominal.psi[i].dot(&f1));
            add(
                &mut c[ji],
                c0[ji],
                nominal.psi_dot[i].dot(&f2) + nominal.psi[i].dot(&f3),
            );
            let mij = nominal.psi[i].dot(&f2);
            add(&mut m[ij], m0[ij], mij);
            add(&mut m[ji], m0[ji], mij);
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

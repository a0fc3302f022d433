//! Composite-rigid-body mass matrix, its tree-sparse `LᵀDL` factorisation, solves and `M⁻¹`.

use nalgebra::{DMatrix, DVector, Vector3, Vector6};
use rac_kinematics::{JointType, Model, Motion, check_vector, forward_kinematics_unchecked};

use crate::data::Data;
use crate::error::Error;
use crate::inertia::OriginInertia;

/// World motion axes `Ψᵢ` and world body inertias about the origin, after placements.
#[inline]
pub(crate) fn world_axes_and_inertias(
    model: &Model,
    bodies: &[rac_kinematics::Inertia],
    data: &mut Data,
) {
    for (i, joint) in model.joints().iter().enumerate() {
        let x = data.kin.world_from_joint(i);
        let a = *data.kin.world_axis(i);
        data.psi[i] = match joint.kind {
            JointType::Prismatic => Vector6::new(a.x, a.y, a.z, 0.0, 0.0, 0.0),
            _ => {
                let l = x.translation.cross(&a);
                Vector6::new(l.x, l.y, l.z, a.x, a.y, a.z)
            }
        };
        data.ycrb[i] = OriginInertia::from_body(&bodies[i], x);
    }
}

#[inline]
pub(crate) fn motion(v: &Vector6<f64>) -> Motion {
    Motion::from_vector(v)
}

/// Mass matrix and gravity from world composite inertias (placements computed).
pub(crate) fn crba_passes(model: &Model, data: &mut Data) {
    world_axes_and_inertias(model, model.body_inertias(), data);
    let a0 = Motion::new(-model.gravity(), Vector3::zeros());
    data.m.fill(0.0);
    for j in (0..model.nv()).rev() {
        let yc = data.ycrb[j];
        let f = yc.mul(&motion(&data.psi[j])).to_vector();
        for &i in model.support(rac_kinematics::JointId(j)) {
            let mij = data.psi[i].dot(&f);
            data.m[(i, j)] = mij;
            data.m[(j, i)] = mij;
        }
        data.m[(j, j)] += model.joints()[j].armature;
        data.g[j] = data.psi[j].dot(&yc.mul(&a0).to_vector());
        if let Some(p) = model.joints()[j].parent {
            data.ycrb[p.0].add_assign(&yc);
        }
    }
    data.factorized = false;
}

/// The joint-space mass matrix `M(q)` (full symmetric, armature on the diagonal) by the
/// composite-rigid-body algorithm, in [`Data::mass_matrix`]. Also leaves `g(q)` in
/// [`Data::gravity`] (it falls out of the same composite inertias).
pub fn crba<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> Result<&'d DMatrix<f64>, Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    forward_kinematics_unchecked(model, &mut data.kin, q);
    crba_passes(model, data);
    Ok(&data.m)
}

/// Factorises the last mass matrix as `M = Lᵀ D L`, `L` unit lower triangular with the
/// sparsity of the kinematic tree (Featherstone's LTDL). Fails when a pivot is not positive.
pub fn factorize_mass_matrix(model: &Model, data: &mut Data) -> Result<(), Error> {
    let n = model.nv();
    let h = &mut data.ltdl;
    h.copy_from(&data.m);
    for k in (0..n).rev() {
        let hkk = h[(k, k)];
        if !(hkk > 0.0 && hkk.is_finite()) {
            data.factorized = false;
            return Err(Error::MassMatrixNotPositive {
                joint: model.joints()[k].name.clone(),
                pivot: hkk,
            });
        }
        let mut i = model.joints()[k].parent;
        while let Some(ip) = i {
            let a = h[(k, ip.0)] / hkk;
            let mut j = Some(ip);
            while let Some(jp) = j {
                h[(ip.0, jp.0)] -= a * h[(k, jp.0)];
                j = model.joints()[jp.0].parent;
            }
            h[(k, ip.0)] = a;
            i = model.joints()[ip.0].parent;
        }
    }
    data.factorized = true;
    Ok(())
}

/// Solves `M x = b` in place with the factorisation of [`factorize_mass_matrix`]
/// (`b` has length nv).
pub fn solve_mass_matrix(model: &Model, data: &Data, b: &mut DVector<f64>) -> Result<(), Error> {
    check_vector("b", b.as_slice(), model.nv())?;
    data.check(model)?;
    if !data.factorized {
        return Err(Error::MassMatrixNotPositive {
            joint: String::from("(not factorised)"),
            pivot: f64::NAN,
        });
    }
    solve_column(model, &data.ltdl, b.as_mut_slice());
    Ok(())
}

/// `x ← M⁻¹ x` with the `LᵀDL` factor `h`.
#[inline]
pub(crate) fn solve_column(model: &Model, h: &DMatrix<f64>, x: &mut [f64]) {
    let n = model.nv();
    // Lᵀ y = b
    for i in (0..n).rev() {
        let mut j = model.joints()[i].parent;
        while let Some(jp) = j {
            x[jp.0] -= h[(i, jp.0)] * x[i];
            j = model.joints()[jp.0].parent;
        }
    }
    for (i, xi) in x.iter_mut().enumerate() {
        *xi /= h[(i, i)];
    }
    // L x = z
    for i in 0..n {
        let mut j = model.joints()[i].parent;
        while let Some(jp) = j {
            x[i] -= h[(i, jp.0)] * x[jp.0];
            j = model.joints()[jp.0].parent;
        }
    }
}

/// `M(q)⁻¹` (CRBA, factorisation, nv solves), in [`Data::mass_matrix_inverse`].
pub fn mass_matrix_inverse<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d DMatrix<f64>, Error> {
    crba(model, data, q)?;
    factorize_mass_matrix(model, data)?;
    let n = model.nv();
    data.minv.fill(0.0);
    for k in 0..n {
        data.minv[(k, k)] = 1.0;
        let col = data.minv.column_mut(k);
        // Columns are contiguous in nalgebra's column-major storage.
        let slice = col.data.into_slice_mut();
        solve_column(model, &data.ltdl, slice);
    }
    Ok(&data.minv)
}

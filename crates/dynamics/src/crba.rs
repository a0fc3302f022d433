//! Composite-rigid-body mass matrix, its tree-sparse `LᵀDL` factorisation, solves and `M⁻¹`.

use nalgebra::{DMatrix, DVector, Vector6};
use rac_kinematics::{JointId, JointType, Model, Motion, check_vector, joint_placements_unchecked};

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
    for i in 0..model.nv() {
        data.psi[i] = world_motion_axis(model, data, i);
        data.ycrb[i] = OriginInertia::from_body(&bodies[i], data.kin.world_from_joint(i));
    }
}

/// Joint `i`'s world motion axis `Ψᵢ` (`[a; 0]` for a slide, `[p × a; a]` for a hinge
/// through `p`), after placements.
#[inline]
pub(crate) fn world_motion_axis(model: &Model, data: &Data, i: usize) -> Vector6<f64> {
    let a = *data.kin.world_axis(i);
    match model.joints()[i].kind {
        JointType::Prismatic => Vector6::new(a.x, a.y, a.z, 0.0, 0.0, 0.0),
        _ => {
            let l = data.kin.world_from_joint(i).translation.cross(&a);
            Vector6::new(l.x, l.y, l.z, a.x, a.y, a.z)
        }
    }
}

#[inline]
pub(crate) fn motion(v: &Vector6<f64>) -> Motion {
    Motion::from_vector(v)
}

/// `a · b` as three products summed in a tree (a shorter dependency chain than six in a row).
#[inline(always)]
fn dot6(a: &Vector6<f64>, b: &Vector6<f64>) -> f64 {
    (a[1].mul_add(b[1], a[0] * b[0]) + a[3].mul_add(b[3], a[2] * b[2]))
        + a[5].mul_add(b[5], a[4] * b[4])
}

/// The mass matrix from world composite inertias (placements computed).
pub(crate) fn crba_passes(model: &Model, data: &mut Data) {
    world_axes_and_inertias(model, model.body_inertias(), data);
    mass_matrix_from_world_inertias(model, data);
}

/// The composite pass of [`crba_passes`] on the world axes and body inertias in `data`.
fn mass_matrix_from_world_inertias(model: &Model, data: &mut Data) {
    let n = model.nv();
    // On a chain every entry is a pair of a joint and an ancestor: all are written below.
    let chain = n > 0 && model.support(JointId(n - 1)).len() == n;
    if !chain {
        data.m.as_mut_slice().fill(0.0);
    }
    let m = &mut data.m.as_mut_slice()[..n * n];
    let psi = &data.psi[..n];
    for j in (0..n).rev() {
        let yc = data.ycrb[j];
        let f = yc.mul_vector(&psi[j]);
        let support = model.support(JointId(j));
        if support.len() == j + 1 {
            // The support of j is 0..=j (every joint of a chain, and of a tree's first
            // branch): column j's rows 0..=j are contiguous, and their mirrors are row j of
            // the columns before (the same numbers as the loop below).
            let (before, from_j) = m.split_at_mut(j * n);
            for (i, (psi_i, mij_slot)) in psi[..=j].iter().zip(&mut from_j[..=j]).enumerate() {
                let mij = dot6(psi_i, &f);
                *mij_slot = mij;
                if i < j {
                    before[j + i * n] = mij;
                }
            }
        } else {
            for &i in support {
                let mij = dot6(&psi[i], &f);
                m[i + j * n] = mij;
                m[j + i * n] = mij;
            }
        }
        m[j + j * n] += model.joints()[j].armature;
        if let Some(p) = model.joints()[j].parent {
            data.ycrb[p.0].add_assign(&yc);
        }
    }
    data.factorized = false;
}

/// The joint-space mass matrix `M(q)` (full symmetric, armature on the diagonal) by the
/// composite-rigid-body algorithm, in [`Data::mass_matrix`]. `M` only, as Pinocchio's
/// `crba`: [`crate::gravity`] gives `g(q)`, and [`crate::coriolis_matrix`] gives `C`, `M` and
/// `g` from one sweep.
pub fn crba<'d>(model: &Model, data: &'d mut Data, q: &[f64]) -> Result<&'d DMatrix<f64>, Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    joint_placements_unchecked(model, &mut data.kin, q);
    crba_passes(model, data);
    Ok(&data.m)
}

/// [`crba`] on the placements already in `data.kin`, for a caller that has just placed the
/// joints at the same `q` (the plant, whose first stage's kinematics serve its CRBA), as
/// [`crate::aba_with_external_forces_from_placements`] does for ABA. Placements from another
/// `q` give another configuration's `M`: the caller guarantees they match.
pub fn crba_from_placements<'d>(
    model: &Model,
    data: &'d mut Data,
) -> Result<&'d DMatrix<f64>, Error> {
    data.check(model)?;
    crba_passes(model, data);
    Ok(&data.m)
}

/// [`crba_from_placements`] right after [`crate::aba_with_external_forces_from_placements`] (or
/// another ABA) at the same placements, with nothing in between: ABA leaves the world motion
/// axes and body inertias it computed in `data`, and they serve the composites here instead
/// of being computed again (the plant's first stage). The same numbers as
/// [`crba_from_placements`]; after anything else that used `data` they may be another
/// algorithm's, so the caller guarantees the order.
pub fn crba_after_aba<'d>(model: &Model, data: &'d mut Data) -> Result<&'d DMatrix<f64>, Error> {
    data.check(model)?;
    mass_matrix_from_world_inertias(model, data);
    Ok(&data.m)
}

/// Factorises the last mass matrix as `M = Lᵀ D L`, `L` unit lower triangular with the
/// sparsity of the kinematic tree (Featherstone's LTDL). Fails when a pivot is not positive.
pub fn factorize_mass_matrix(model: &Model, data: &mut Data) -> Result<(), Error> {
    data.ltdl.as_mut_slice().copy_from_slice(data.m.as_slice());
    factorize_in_place(model, data)
}

/// Factorises `M + diag(shift)` (the last mass matrix plus a diagonal, e.g. the `h D + h² K`
/// of a linearly implicit integrator's damping `D` and stiffness `K`) as
/// [`factorize_mass_matrix`] does; [`solve_mass_matrix`] then solves with that matrix.
/// The diagonal keeps the tree's sparsity. Fails when `shift` does not have length nv or
/// is not finite, or when a pivot is not positive (nothing factorised then).
pub fn factorize_mass_matrix_plus_diagonal(
    model: &Model,
    data: &mut Data,
    shift: &[f64],
) -> Result<(), Error> {
    check_vector("shift", shift, model.nv())?;
    data.check(model)?;
    let n = model.nv();
    data.ltdl.as_mut_slice().copy_from_slice(data.m.as_slice());
    for (k, s) in shift.iter().enumerate() {
        data.ltdl[k + k * n] += s;
    }
    factorize_in_place(model, data)
}

/// The `LᵀDL` factorisation of `data.ltdl` in place.
fn factorize_in_place(model: &Model, data: &mut Data) -> Result<(), Error> {
    let n = model.nv();
    let h = &mut data.ltdl;
    let d_inv = &mut data.d_inv;
    for k in (0..n).rev() {
        let hkk = h[(k, k)];
        if !(hkk > 0.0 && hkk.is_finite()) {
            data.factorized = false;
            return Err(Error::MassMatrixNotPositive {
                joint: model.joints()[k].name.clone(),
                pivot: hkk,
            });
        }
        let inv = 1.0 / hkk;
        d_inv[k] = inv;
        // The ancestors of k, root first; each one's own ancestors are a prefix of them.
        let s = model.support(JointId(k));
        for idx in (0..s.len() - 1).rev() {
            let i = s[idx];
            let a = h[(k, i)] * inv;
            for &j in &s[..=idx] {
                h[(i, j)] -= a * h[(k, j)];
            }
            h[(k, i)] = a;
            // Mirrored above the diagonal (nothing else reads there): column k then holds row
            // k of L contiguously, for `solve_column`'s chain path.
            h[(i, k)] = a;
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
    solve_column(model, &data.ltdl, &data.d_inv, b.as_mut_slice());
    Ok(())
}

/// `x ← M⁻¹ x` with the `LᵀDL` factor `h` and the inverse pivots `d_inv`.
#[inline]
pub(crate) fn solve_column(model: &Model, h: &DMatrix<f64>, d_inv: &[f64], x: &mut [f64]) {
    let n = model.nv();
    // `h[(i, p)]` is `hs[i + p n]` (column-major); slices index with one bounds check where
    // the matrix's `(i, p)` checks both. A joint whose support is `0..=i` (every joint of a
    // chain) counts `p` up to `i` instead of reading its support's index list: the same
    // operations in the same order.
    let hs = &h.as_slice()[..n * n];
    let x = &mut x[..n];
    if n > 0 && model.support(JointId(n - 1)).len() == n {
        // A chain (every joint an ancestor of the last): row i of L is `L_ip` for every p <
        // i, mirrored into column i (`factorize_in_place`), so both triangular solves walk
        // contiguous columns — the same operations in the same order as the loops below.
        // Six and seven joints take fixed-size arrays the compiler unrolls.
        match n {
            6 => solve_chain::<6>(hs, d_inv, x),
            7 => solve_chain::<7>(hs, d_inv, x),
            _ => solve_chain_dyn(n, hs, d_inv, x),
        }
        return;
    }
    // Lᵀ y = b
    for i in (0..n).rev() {
        let s = model.support(JointId(i));
        let xi = x[i];
        if s.len() == i + 1 {
            for p in 0..i {
                x[p] -= hs[i + p * n] * xi;
            }
        } else {
            for &p in &s[..s.len() - 1] {
                x[p] -= hs[i + p * n] * xi;
            }
        }
    }
    for (xi, di) in x.iter_mut().zip(d_inv) {
        *xi *= di;
    }
    // L x = z
    for i in 0..n {
        let s = model.support(JointId(i));
        let mut acc = x[i];
        if s.len() == i + 1 {
            for p in 0..i {
                acc -= hs[i + p * n] * x[p];
            }
        } else {
            for &p in &s[..s.len() - 1] {
                acc -= hs[i + p * n] * x[p];
            }
        }
        x[i] = acc;
    }
}

/// [`solve_column`] on a chain of `N` joints.
#[inline]
fn solve_chain<const N: usize>(hs: &[f64], d_inv: &[f64], x: &mut [f64]) {
    let (cols, _) = hs.as_chunks::<N>();
    let (Some(cols), Some(d_inv), true) = (cols.get(..N), d_inv.get(..N), x.len() == N) else {
        return solve_chain_dyn(N, hs, d_inv, x);
    };
    let mut y = [0.0; N];
    y.copy_from_slice(x);
    for i in (1..N).rev() {
        let yi = y[i];
        for p in 0..i {
            y[p] -= cols[i][p] * yi;
        }
    }
    for (yi, di) in y.iter_mut().zip(d_inv) {
        *yi *= di;
    }
    for i in 1..N {
        let mut acc = y[i];
        for p in 0..i {
            acc -= cols[i][p] * y[p];
        }
        y[i] = acc;
    }
    x.copy_from_slice(&y);
}

/// [`solve_column`] on a chain of `n` joints (any length).
fn solve_chain_dyn(n: usize, hs: &[f64], d_inv: &[f64], x: &mut [f64]) {
    for i in (1..n).rev() {
        let (head, tail) = x.split_at_mut(i);
        let xi = tail[0];
        for (xp, l) in head.iter_mut().zip(&hs[i * n..i * n + i]) {
            *xp -= l * xi;
        }
    }
    for (xi, di) in x.iter_mut().zip(d_inv) {
        *xi *= di;
    }
    for i in 1..n {
        let (head, tail) = x.split_at_mut(i);
        let mut acc = tail[0];
        for (l, xp) in hs[i * n..i * n + i].iter().zip(head.iter()) {
            acc -= l * xp;
        }
        tail[0] = acc;
    }
}

/// `M(q)⁻¹` (CRBA, factorisation, then `M⁻¹ = L⁻¹ D⁻¹ L⁻ᵀ` on the tree's sparsity), in
/// [`Data::mass_matrix_inverse`].
///
/// `U = L⁻¹` is unit lower triangular with `L`'s sparsity (row i non-zero only at i's
/// ancestors), row by row from the root: `U_ij = −Σ_k L_ik U_kj` over the ancestors k of i
/// at or below j. Then `(M⁻¹)_ab = Σ_k U_ak U_bk / D_k` over the common ancestors k of a
/// and b (each joint counted as its own ancestor): the common prefix of their supports.
pub fn mass_matrix_inverse<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d DMatrix<f64>, Error> {
    crba(model, data, q)?;
    factorize_mass_matrix(model, data)?;
    let n = model.nv();
    let (h, d_inv) = (&data.ltdl, &data.d_inv);
    // U = L⁻¹ into `minv`'s lower triangle first (columns j < i, and U_ii = 1 on the
    // diagonal), then M⁻¹ over it from the last row up: row a of M⁻¹ needs rows ≤ a of U
    // only, and U_aa only for (M⁻¹)_aa, the first entry of row a written.
    let u = &mut data.minv;
    u.as_mut_slice().fill(0.0);
    u.fill_diagonal(1.0);
    // Column-major entry (r, c) of an n × n matrix is r + c·n (flat indexing: no 2-D
    // bounds checks in the inner loops).
    let (h, u) = (h.as_slice(), u.as_mut_slice());
    for i in 0..n {
        let s = model.support(JointId(i));
        let anc = &s[..s.len() - 1];
        for (jdx, &j) in anc.iter().enumerate() {
            // U_ij = −L_ij − Σ_{k ∈ anc, j < k} L_ik U_kj (U_jj = 1).
            let mut acc = -h[i + j * n];
            for &k in &anc[jdx + 1..] {
                acc -= h[i + k * n] * u[k + j * n];
            }
            u[i + j * n] = acc;
        }
    }
    // (M⁻¹)_ab for b ≤ a, written into the upper triangle (a, b) → (b, a) first so that the
    // lower triangle keeps U until every entry is done, then mirrored.
    for a in (0..n).rev() {
        let sa = model.support(JointId(a));
        for b in (0..=a).rev() {
            let sb = model.support(JointId(b));
            // Common ancestors: the longest common prefix of the two supports — all of b's
            // when b is an ancestor of a (every pair on a chain).
            let common = if sb.len() <= sa.len() && sa[sb.len() - 1] == b {
                sb
            } else {
                let l = sa.iter().zip(sb).take_while(|(x, y)| x == y).count();
                &sb[..l]
            };
            let mut acc = 0.0;
            for &k in common {
                acc += u[a + k * n] * u[b + k * n] * d_inv[k];
            }
            u[b + a * n] = acc;
        }
    }
    for a in 0..n {
        for b in 0..a {
            u[a + b * n] = u[b + a * n];
        }
    }
    Ok(&data.minv)
}

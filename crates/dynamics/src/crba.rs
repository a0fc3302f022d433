//! Composite-rigid-body mass matrix, its tree-sparse `LᵀDL` factorisation, solves and `M⁻¹`.

use nalgebra::{DMatrix, DVector, Vector6};
use rac_kinematics::{JointId, JointType, Model, Motion, check_vector, joint_placements_unchecked};

use crate::data::Data;
use crate::error::Error;
use crate::inertia::{Lanes, OriginInertia};

/// `$f::<N>(args)` for `N = $n` from 1 to 12, `None` for any other size: the kernels written
/// on fixed-size arrays, which the compiler unrolls.
macro_rules! fixed_size {
    ($n:expr, $f:ident($($arg:expr),*)) => {
        match $n {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 => $f::<5>($($arg),*),
            6 => $f::<6>($($arg),*),
            7 => $f::<7>($($arg),*),
            8 => $f::<8>($($arg),*),
            9 => $f::<9>($($arg),*),
            10 => $f::<10>($($arg),*),
            11 => $f::<11>($($arg),*),
            12 => $f::<12>($($arg),*),
            _ => None,
        }
    };
}

/// World motion axes `Ψᵢ` and world body inertias about the origin, after placements.
#[inline]
pub(crate) fn world_axes_and_inertias(
    model: &Model,
    bodies: &[rac_kinematics::Inertia],
    data: &mut Data,
) {
    world_bodies(
        model,
        bodies,
        &data.kin,
        &mut data.psi,
        &mut data.ycrb,
        |y| y,
    );
}

/// Each joint's world motion axis into `psi` and its body's world inertia about the origin,
/// as `store` turns it, into `out`, after placements. Every array is cut to the joint count
/// first: the loop's indices need no bounds checks.
#[inline(always)]
fn world_bodies<T>(
    model: &Model,
    bodies: &[rac_kinematics::Inertia],
    kin: &rac_kinematics::Data,
    psi: &mut [Vector6<f64>],
    out: &mut [T],
    store: impl Fn(OriginInertia) -> T,
) {
    let n = model.nv();
    // The model's own bodies carry their principal-axes flags; any others (an estimate)
    // take the general product.
    let own = std::ptr::eq(bodies, model.body_inertias());
    let principal = &model.principal_axes()[..n];
    let (joints, bodies) = (&model.joints()[..n], &bodies[..n]);
    let (world, axes) = (&kin.world_from_joints()[..n], &kin.world_axes()[..n]);
    let (psi, out) = (&mut psi[..n], &mut out[..n]);
    for i in 0..n {
        psi[i] = motion_axis(joints[i].kind, &world[i], &axes[i]);
        let y = OriginInertia::from_body_principal(&bodies[i], &world[i], own && principal[i]);
        out[i] = store(y);
    }
}

/// Joint `i`'s world motion axis `Ψᵢ` (`[a; 0]` for a slide, `[p × a; a]` for a hinge
/// through `p`), after placements.
#[inline]
pub(crate) fn world_motion_axis(model: &Model, data: &Data, i: usize) -> Vector6<f64> {
    motion_axis(
        model.joints()[i].kind,
        data.kin.world_from_joint(i),
        data.kin.world_axis(i),
    )
}

/// The world motion axis of a joint of `kind` placed at `x` with world axis `a`
/// ([`world_motion_axis`]).
#[inline(always)]
fn motion_axis(
    kind: JointType,
    x: &rac_kinematics::Se3,
    a: &nalgebra::Vector3<f64>,
) -> Vector6<f64> {
    match kind {
        JointType::Prismatic => Vector6::new(a.x, a.y, a.z, 0.0, 0.0, 0.0),
        _ => {
            let l = x.translation.cross(a);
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

/// The mass matrix from world composite inertias (placements computed). The world body
/// inertias go straight into the composite pass's lanes (`data.ycrb_lanes`), not through
/// `data.ycrb`: the same numbers without a store and a reload in another layout.
pub(crate) fn crba_passes(model: &Model, data: &mut Data) {
    world_bodies(
        model,
        model.body_inertias(),
        &data.kin,
        &mut data.psi,
        &mut data.ycrb_lanes,
        |y| Lanes::from(&y),
    );
    mass_matrix_from_world_inertias(model, data);
}

/// The composite pass of [`crba_passes`] on the world axes in `data.psi` and the body
/// inertias in `data.ycrb_lanes`, which it uses as scratch (a joint's entry holds its body
/// and the children added in memory).
fn mass_matrix_from_world_inertias(model: &Model, data: &mut Data) {
    let n = model.nv();
    // On a chain every entry is a pair of a joint and an ancestor: all are written below.
    let chain = n > 0 && model.support(JointId(n - 1)).len() == n;
    // Up to twelve joints on fixed-size arrays (the same numbers, ur5's CRBA 4 % faster:
    // docs/perf.md); this loop for larger trees.
    {
        let m = &mut data.m.as_mut_slice()[..n * n];
        if fixed_size!(
            n,
            composite_pass(model, chain, &data.psi, &mut data.ycrb_lanes, m)
        )
        .is_some()
        {
            data.factorized = false;
            return;
        }
    }
    let m = &mut data.m.as_mut_slice()[..n * n];
    tree_pass(model, n, &data.psi[..n], &mut data.ycrb_lanes[..n], m);
    data.factorized = false;
}

/// The composite sweep from the last joint to the first on `n` joints (every entry of `m`
/// written, zero where a pair is not a joint and its ancestor; `lanes` the world body
/// inertias, used as scratch: a joint's entry holds its body and the children added in
/// memory). Inlined into the fixed-size pass, where `n` is a constant.
#[inline(always)]
fn tree_pass(model: &Model, n: usize, psi: &[Vector6<f64>], lanes: &mut [Lanes], m: &mut [f64]) {
    let joints = model.joints();
    // The composite of j when it was formed in registers (`carry`: j's parent is j − 1, the
    // last of its children the reverse sweep reaches; see below).
    let mut carried = Lanes::zero();
    let mut carry = false;
    for j in (0..n).rev() {
        let yc = if carry { carried } else { lanes[j] };
        let f = yc.mul_vector(&psi[j]);
        let support = model.support(JointId(j));
        let ancestors = support.split_last().map_or(&[][..], |(_, a)| a);
        // Supports run root first in increasing order: a last ancestor of len − 1 makes them
        // 0..len (a chain's, a first branch's, and a leaf on it such as a gripper finger),
        // rows the loop takes without reading the support.
        // Every entry of column and row j before the diagonal is written: the ancestors'
        // products, zero for the other joints (a finger beside its twin), so `m` needs no
        // zeroing beforehand.
        let k = ancestors.len();
        if ancestors.last().is_none_or(|&a| a + 1 == k) {
            for i in 0..k.min(j) {
                let mij = dot6(&psi[i], &f);
                m[i + j * n] = mij;
                m[j + i * n] = mij;
            }
            for i in k..j {
                m[i + j * n] = 0.0;
                m[j + i * n] = 0.0;
            }
        } else {
            let mut next = ancestors.iter().peekable();
            for i in 0..j {
                let mij = if next.next_if_eq(&&i).is_some() {
                    dot6(&psi[i], &f)
                } else {
                    0.0
                };
                m[i + j * n] = mij;
                m[j + i * n] = mij;
            }
        }
        // The diagonal with its armature, stored once (not stored, reloaded and stored again).
        m[j + j * n] = dot6(&psi[j], &f) + joints[j].armature;
        match joints[j].parent {
            // Joints are numbered parents first, so j − 1's other children come after j and
            // were added to its composite in memory already: j's share goes last, as in the
            // branch below, and the sum stays in registers for the next joint instead of
            // going through a store and a reload (a chain's every step).
            Some(p) if p.0 + 1 == j => {
                carried = lanes[p.0].plus(&yc);
                carry = true;
            }
            Some(p) => {
                lanes[p.0] = lanes[p.0].plus(&yc);
                carry = false;
            }
            None => carry = false,
        }
    }
}

/// The composite pass of [`mass_matrix_from_world_inertias`] for `N` joints on fixed-size
/// arrays, which the compiler unrolls and indexes without bounds checks: a chain's composite
/// carried in registers, any other tree through [`tree_pass`] with `N` a constant. The same
/// operations in the same order as the general sweep, so the same numbers. `None` (nothing
/// written) when the lengths are not `N`.
#[inline]
fn composite_pass<const N: usize>(
    model: &Model,
    chain: bool,
    psi: &[Vector6<f64>],
    lanes: &mut [Lanes],
    m: &mut [f64],
) -> Option<()> {
    let psi: &[Vector6<f64>; N] = psi.get(..N)?.try_into().ok()?;
    let lanes: &mut [Lanes; N] = lanes.get_mut(..N)?.try_into().ok()?;
    let (cols, _) = m.as_chunks_mut::<N>();
    let cols: &mut [[f64; N]; N] = cols.get_mut(..N)?.try_into().ok()?;
    let joints: &[rac_kinematics::Joint; N] = model.joints().get(..N)?.try_into().ok()?;
    if chain {
        // Joint j's parent is j − 1: the composite stays in registers from joint to joint,
        // and every entry is a pair of a joint and an ancestor.
        let mut yc = lanes[N - 1];
        for j in (0..N).rev() {
            if j + 1 < N {
                yc = lanes[j].plus(&yc);
            }
            let f = yc.mul_vector(&psi[j]);
            for i in 0..j {
                let mij = dot6(&psi[i], &f);
                cols[j][i] = mij;
                cols[i][j] = mij;
            }
            cols[j][j] = dot6(&psi[j], &f) + joints[j].armature;
        }
        return Some(());
    }
    tree_pass(model, N, psi, lanes, cols.as_flattened_mut());
    Some(())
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
    for (lanes, y) in data.ycrb_lanes.iter_mut().zip(&data.ycrb) {
        *lanes = Lanes::from(y);
    }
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
///
/// Featherstone's LTDL from the last joint up: pivot `k` eliminates row and column `k` from
/// the entries of `k`'s ancestors. The matrix is symmetric, so the elimination runs on the
/// upper triangle — `(j, i)` for `j ≤ i` holds the number the lower triangle's `(i, j)`
/// would — where the columns are contiguous; the same operations on the same numbers as on
/// the lower triangle, bit for bit. Row `k` of `L` goes to the lower triangle (`L_ki` at
/// `(k, i)`: the general solve reads it by rows, [`mass_matrix_inverse`] by columns) and
/// stays mirrored in column `k` (`(i, k)`, the chain solve's).
fn factorize_in_place(model: &Model, data: &mut Data) -> Result<(), Error> {
    let n = model.nv();
    // `h[(r, c)]` is `h[r + c n]` (column-major).
    let h = &mut data.ltdl.as_mut_slice()[..n * n];
    let d_inv = &mut data.d_inv[..n];
    // Up to twelve joints on fixed-size columns the compiler unrolls; the general loop for
    // more (and if the buffers were not nv long, which `Data` rules out).
    let done = fixed_size!(n, factorize_dense(h, d_inv))
        .unwrap_or_else(|| factorize_tree(model, h, d_inv));
    match done {
        Ok(()) => {
            data.factorized = true;
            Ok(())
        }
        Err((k, pivot)) => {
            data.factorized = false;
            Err(Error::MassMatrixNotPositive {
                joint: model.joints()[k].name.clone(),
                pivot,
            })
        }
    }
}

/// Whether a pivot can be divided by: positive and finite.
#[inline(always)]
fn pivot_ok(hkk: f64) -> bool {
    hkk > 0.0 && hkk.is_finite()
}

/// [`factorize_in_place`] on `N` joints with every joint before `k` taken as an ancestor of
/// `k`: column `i`'s rows `0..=i` take an axpy of column `k`'s. On a chain that is the tree's
/// elimination; on a branching tree the extra terms are products with the exact zeros
/// between joints that are not ancestor and descendant (`x − a·0 = x`), so every non-zero
/// entry takes the tree's operations in the tree's order: the same numbers (bit for bit on
/// `crba`'s matrices, whose zeros are `+0`; tested), up to the sign of a zero. On a failed
/// pivot, the joint and the pivot; `None` when `h` is not `N × N` or `d_inv` not `N` long.
#[inline]
fn factorize_dense<const N: usize>(
    h: &mut [f64],
    d_inv: &mut [f64],
) -> Option<Result<(), (usize, f64)>> {
    let (cols, _) = h.as_chunks_mut::<N>();
    let cols = <&mut [[f64; N]; N]>::try_from(cols).ok()?;
    let d_inv = <&mut [f64; N]>::try_from(d_inv).ok()?;
    for k in (0..N).rev() {
        let hkk = cols[k][k];
        if !pivot_ok(hkk) {
            return Some(Err((k, hkk)));
        }
        let inv = 1.0 / hkk;
        d_inv[k] = inv;
        let (before, from_k) = cols.split_at_mut(k);
        let col_k = &mut from_k[0];
        for i in (0..k).rev() {
            // Iteration i reads rows 0..=i of column k, which later iterations (smaller i)
            // do not write: `L_ki` replaces row i only after.
            let a = col_k[i] * inv;
            let col_i = &mut before[i];
            for (hji, hjk) in col_i[..=i].iter_mut().zip(&col_k[..=i]) {
                *hji -= a * hjk;
            }
            col_k[i] = a;
            col_i[k] = a;
        }
    }
    Some(Ok(()))
}

/// [`factorize_in_place`] on any tree.
fn factorize_tree(model: &Model, h: &mut [f64], d_inv: &mut [f64]) -> Result<(), (usize, f64)> {
    let n = d_inv.len();
    for k in (0..n).rev() {
        let hkk = h[k + k * n];
        if !pivot_ok(hkk) {
            return Err((k, hkk));
        }
        let inv = 1.0 / hkk;
        d_inv[k] = inv;
        // The ancestors of k, root first; each one's own ancestors are a prefix of them.
        let s = model.support(JointId(k));
        let (before, from_k) = h.split_at_mut(k * n);
        for idx in (0..s.len() - 1).rev() {
            let i = s[idx];
            let a = from_k[i] * inv;
            for &j in &s[..=idx] {
                before[j + i * n] -= a * from_k[j];
            }
            from_k[i] = a;
            before[k + i * n] = a;
        }
    }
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
/// `U = L⁻¹` is unit lower triangular with `L`'s sparsity, column by column: column `j` is
/// `L⁻¹ e_j`, forward substitution down `j`'s subtree, each step an axpy of a column of `L`
/// (joint `k`'s subtree is the contiguous `k..subtree_end(k)`). Then column `b` of `M⁻¹ = U
/// D⁻¹ Uᵀ` is `Σ_k (U_bk / D_k) U[:, k]` over the ancestors `k` of `b` (and `b`), on and
/// below the diagonal, mirrored above.
pub fn mass_matrix_inverse<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d DMatrix<f64>, Error> {
    crba(model, data, q)?;
    factorize_mass_matrix(model, data)?;
    let n = model.nv();
    let (h, d_inv) = (&data.ltdl.as_slice()[..n * n], &data.d_inv[..n]);
    let u = &mut data.minv.as_mut_slice()[..n * n];
    // Up to twelve joints on fixed-size columns; the general loop for more.
    let done = fixed_size!(n, inverse_dense(h, d_inv, u));
    if done.is_none() {
        inverse_tree(model, h, d_inv, u, &mut data.minv_col[..n]);
    }
    Ok(&data.minv)
}

/// [`mass_matrix_inverse`]'s `U D⁻¹ Uᵀ` on `N` joints, on fixed-size columns the compiler
/// unrolls, with `L` and `U` as dense lower triangles (on a branching tree their entries
/// between joints that are not ancestor and descendant are exact zeros, and stay so): `U`'s
/// columns by forward substitution down `L`'s columns, then `M⁻¹`'s column `b` (rows `a ≥
/// b`) as `Σ_{k ≤ b} (U_bk / D_k) U[:, k]`, mirrored. `None` when the buffers are not `N`
/// long.
#[inline]
fn inverse_dense<const N: usize>(h: &[f64], d_inv: &[f64], u: &mut [f64]) -> Option<()> {
    let hc = <&[[f64; N]; N]>::try_from(h.as_chunks::<N>().0).ok()?;
    let d = <&[f64; N]>::try_from(d_inv).ok()?;
    let out = <&mut [[f64; N]; N]>::try_from(u.as_chunks_mut::<N>().0).ok()?;
    // Every loop below runs over whole columns: a loop from a run-time row to the end is
    // vectorised with masked loads and stores, which some x86 cores (AMD's first Zen)
    // execute in microcode, slower than the scalar loop. In U's substitution the rows a
    // whole column adds take products with exact zeros and keep their entries; in M⁻¹'s
    // columns the rows above the diagonal are formed too, then replaced by the mirror.
    // L's columns below the diagonal (L_ik, i > k, is hc[k][i]), zeros on and above it.
    let mut lc = [[0.0; N]; N];
    for (k, (l, h)) in lc.iter_mut().zip(hc).enumerate() {
        for (i, (li, hi)) in l.iter_mut().zip(h).enumerate() {
            *li = if i > k { *hi } else { 0.0 };
        }
    }
    // uc[j][i] = U_ij: column j is L⁻¹ e_j, by forward substitution.
    let mut uc = [[0.0; N]; N];
    for (j, x) in uc.iter_mut().enumerate() {
        x[j] = 1.0;
        for (k, l) in lc.iter().enumerate().skip(j) {
            let xk = x[k];
            for (xi, lik) in x.iter_mut().zip(l) {
                *xi -= lik * xk;
            }
        }
    }
    // Column b of M⁻¹ from the columns k ≤ b of U; its rows a ≥ b are kept, and mirrored.
    for b in 0..N {
        let mut acc = [0.0; N];
        for (k, u) in uc.iter().enumerate().take(b + 1) {
            let w = u[b] * d[k];
            for (x, uak) in acc.iter_mut().zip(u) {
                *x += w * uak;
            }
        }
        out[b] = acc;
    }
    for b in 0..N {
        for a in b + 1..N {
            out[a][b] = out[b][a];
        }
    }
    Some(())
}

/// [`mass_matrix_inverse`]'s `U D⁻¹ Uᵀ` on any tree (`acc`: one column of scratch).
fn inverse_tree(model: &Model, h: &[f64], d_inv: &[f64], u: &mut [f64], acc: &mut [f64]) {
    let n = d_inv.len();
    // U into the lower triangle of `u`, column by column (column-major: entry (r, c) is
    // r + c·n); L's column k (rows below k) is in `h`'s lower triangle.
    u.fill(0.0);
    for j in 0..n {
        let end = model.subtree_end(JointId(j)).min(n);
        let col = &mut u[j * n..(j + 1) * n];
        col[j] = 1.0;
        for k in j..end {
            let xk = col[k];
            let kend = model.subtree_end(JointId(k)).min(n);
            for (xi, lik) in col[k + 1..kend]
                .iter_mut()
                .zip(&h[k + 1 + k * n..kend + k * n])
            {
                *xi -= lik * xk;
            }
        }
    }
    // M⁻¹'s columns from the last: column b reads the columns k ≤ b of U and replaces U's
    // column b only when every later column is done with it. Its rows a ≥ b share the
    // ancestors k of b that are ancestors of a, the rows of U's column k: k..subtree_end(k).
    for b in (0..n).rev() {
        let s = model.support(JointId(b));
        let top = model.subtree_end(JointId(s[0])).min(n);
        acc[b..top].fill(0.0);
        for &k in s {
            let end = model.subtree_end(JointId(k)).min(n);
            let w = u[b + k * n] * d_inv[k];
            for (x, uak) in acc[b..end].iter_mut().zip(&u[b + k * n..end + k * n]) {
                *x += w * uak;
            }
        }
        u[b + b * n..top + b * n].copy_from_slice(&acc[b..top]);
    }
    // The upper triangle from the lower.
    for b in 0..n {
        for a in b + 1..n {
            u[b + a * n] = u[a + b * n];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A branching tree of `2 b + c` revolute joints: a chain of `c` from the root, then two
    /// branches of `b` from its last link; rotated origins and axes that are not frame axes.
    fn tree_urdf(c: usize, b: usize) -> String {
        let mut links = String::from(r#"<link name="l0"/>"#);
        let mut joints = String::new();
        let mut add = |name: String, parent: String, k: usize| {
            let m = 0.5 + 0.1 * k as f64;
            links += &format!(
                r#"<link name="{name}"><inertial><origin xyz="0.02 {} 0.1" rpy="0.1 0.2 {}"/><mass value="{m}"/><inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.03" iyz="0.0015" izz="0.025"/></inertial></link>"#,
                0.01 * k as f64,
                0.3 * k as f64
            );
            joints += &format!(
                r#"<joint name="j_{name}" type="revolute"><parent link="{parent}"/><child link="{name}"/><origin xyz="0.05 0.0 0.2" rpy="{} 0.0 0.4"/><axis xyz="{} 1 0.5"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>"#,
                0.5 * (k % 3) as f64,
                (k % 2) as f64
            );
        };
        let mut parent = String::from("l0");
        for k in 0..c {
            let name = format!("c{k}");
            add(name.clone(), parent, k);
            parent = name;
        }
        for side in ["a", "b"] {
            let mut p = parent.clone();
            for k in 0..b {
                let name = format!("{side}{k}");
                add(name.clone(), p, c + k);
                p = name;
            }
        }
        format!(r#"<?xml version="1.0"?><robot name="tree">{links}{joints}</robot>"#)
    }

    fn models() -> Vec<(String, Model)> {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models");
        let mut out: Vec<(String, Model)> = ["rv4f", "test_tree"]
            .iter()
            .map(|name| {
                let path = root.join(format!("{name}.urdf"));
                let model = Model::from_urdf_path(&path)
                    .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                (name.to_string(), model)
            })
            .collect();
        // 14 joints: more than the fixed sizes go up to, so the public functions take the
        // general loops.
        let big = Model::from_urdf_str(&tree_urdf(6, 4)).expect("generated tree");
        assert_eq!(big.nv(), 14);
        out.push(("tree14".into(), big));
        out
    }

    fn q_of(model: &Model, k: usize) -> Vec<f64> {
        (0..model.nq())
            .map(|i| ((k * 7 + i * 13) as f64 * 0.37).sin() * 2.5)
            .collect()
    }

    /// `factorize_dense::<N>` for the model's size, through the same dispatch as the
    /// public functions for sizes up to 12 and directly for the 14-joint tree.
    fn dense_factorisation(n: usize, h: &mut [f64], d: &mut [f64]) -> Result<(), (usize, f64)> {
        let done = if n == 14 {
            factorize_dense::<14>(h, d)
        } else {
            fixed_size!(n, factorize_dense(h, d))
        };
        done.expect("sizes match")
    }

    fn dense_inverse(n: usize, h: &[f64], d: &[f64], u: &mut [f64]) {
        let done = if n == 14 {
            inverse_dense::<14>(h, d, u)
        } else {
            fixed_size!(n, inverse_dense(h, d, u))
        };
        done.expect("sizes match");
    }

    #[test]
    fn the_dense_factorisation_is_the_tree_one_bit_for_bit() {
        for (name, model) in models() {
            let n = model.nv();
            let mut data = Data::new(&model);
            for k in 0..20 {
                let m = crba(&model, &mut data, &q_of(&model, k))
                    .expect("crba")
                    .clone();
                let (mut h1, mut h2) = (m.as_slice().to_vec(), m.as_slice().to_vec());
                let (mut d1, mut d2) = (vec![0.0; n], vec![0.0; n]);
                dense_factorisation(n, &mut h1, &mut d1).expect("positive");
                factorize_tree(&model, &mut h2, &mut d2).expect("positive");
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&h1), bits(&h2), "{name}: L");
                assert_eq!(bits(&d1), bits(&d2), "{name}: D");
                // And both inverses agree (as numbers: a zero's sign may differ).
                let (mut u1, mut u2) = (vec![f64::NAN; n * n], vec![f64::NAN; n * n]);
                dense_inverse(n, &h1, &d1, &mut u1);
                inverse_tree(&model, &h2, &d2, &mut u2, &mut vec![0.0; n]);
                assert!(u1.iter().zip(&u2).all(|(a, b)| a == b), "{name}: M⁻¹");
            }
        }
    }

    /// The pass writes every entry (zero where two joints are on different branches)
    /// instead of clearing `M` first: a workspace that last held a chain's full `M` gives a
    /// tree of the same size the same `M` as a new one, on the fixed sizes and beyond.
    #[test]
    fn a_tree_after_a_chain_in_one_workspace_has_no_stale_entries() {
        for (c, b) in [(3, 3), (1, 4), (6, 4)] {
            let n = c + 2 * b;
            let chain = Model::from_urdf_str(&tree_urdf(n, 0)).expect("chain");
            let tree = Model::from_urdf_str(&tree_urdf(c, b)).expect("tree");
            assert_eq!((chain.nv(), tree.nv()), (n, n));
            let mut shared = Data::new(&chain);
            for k in 0..3 {
                let full = crba(&chain, &mut shared, &q_of(&chain, k)).expect("chain");
                assert!(full.iter().all(|x| *x != 0.0), "a chain's M is full");
                let q = q_of(&tree, k);
                let reused = crba(&tree, &mut shared, &q).expect("tree").clone();
                let fresh = crba(&tree, &mut Data::new(&tree), &q)
                    .expect("tree")
                    .clone();
                assert_eq!(reused, fresh, "c = {c}, b = {b}");
                // The two branches' joints do not couple.
                assert_eq!(fresh[(n - 1, c + b - 1)], 0.0);
            }
        }
    }

    #[test]
    fn the_general_loops_invert_and_refuse_as_the_fixed_sizes_do() {
        let (_, model) = models().pop().expect("tree14");
        let n = model.nv();
        let mut data = Data::new(&model);
        for k in 0..5 {
            let q = q_of(&model, k);
            let m = crba(&model, &mut data, &q).expect("crba").clone();
            let minv = mass_matrix_inverse(&model, &mut data, &q)
                .expect("minv")
                .clone();
            let err = (&minv * &m - DMatrix::<f64>::identity(n, n)).abs().max();
            assert!(err < 1e-10, "M⁻¹ M − 1: {err:e}");
            assert_eq!(minv, minv.transpose(), "M⁻¹ symmetric");
            let b = DVector::from_fn(n, |i, _| (i as f64 * 0.7).cos());
            let mut x = b.clone();
            factorize_mass_matrix(&model, &mut data).expect("factorise");
            solve_mass_matrix(&model, &data, &mut x).expect("solve");
            assert!((&m * &x - &b).abs().max() < 1e-10, "M x = b");
        }
        // An indefinite shift is refused, naming a joint, and leaves nothing factorised.
        let err = factorize_mass_matrix_plus_diagonal(&model, &mut data, &vec![-1e6; n])
            .expect_err("indefinite");
        assert!(matches!(err, Error::MassMatrixNotPositive { .. }), "{err}");
        assert!(solve_mass_matrix(&model, &data, &mut DVector::zeros(n)).is_err());
    }
}

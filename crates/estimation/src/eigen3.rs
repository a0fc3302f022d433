//! The eigen-decomposition of a symmetric 3 × 3 matrix in closed form, for the projection of
//! an estimated second moment onto physical ones ([`crate::physical_inertia`]), which runs at
//! every update of the physical estimators.
//!
//! nalgebra's `SymmetricEigen` (a Householder tridiagonalisation and implicit QR sweeps, for
//! any size) took 330–380 ns a 3 × 3 call and was the payload estimator's costliest single
//! call. Here, as in Eigen's `computeDirect`: the eigenvalue farthest from the middle one
//! from the trigonometric solution of the characteristic cubic, its eigenvector from cross
//! products of the rows of `A − λ 1`, and the other two from one Jacobi rotation of `A`
//! restricted to the plane orthogonal to it. The trigonometric formula alone loses accuracy
//! next to a double eigenvalue (the arccosine's slope is unbounded at ±1); the farthest
//! eigenvalue is not the one affected, its eigenvector is well separated, and the rotation
//! gives the other two to the rounding of `A`'s entries however close they are. Every
//! eigenvalue is then accurate to a few units of rounding of `‖A‖`, and the eigenvectors are
//! orthonormal by construction (within a near-double eigenvalue's plane their choice is free,
//! as it is for any solver).

use nalgebra::{Matrix3, Vector3};

/// Eigenvalues and orthonormal eigenvectors (the columns, in the eigenvalues' order) of the
/// symmetric `a` (only its lower triangle is read). Eigenvalues are in no particular order.
/// Non-finite entries give non-finite results.
pub(crate) fn symmetric_eigen3(a: &Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let (a00, a11, a22) = (a[(0, 0)], a[(1, 1)], a[(2, 2)]);
    let (a10, a20, a21) = (a[(1, 0)], a[(2, 0)], a[(2, 1)]);
    let a = Matrix3::new(a00, a10, a20, a10, a11, a21, a20, a21, a22);
    let off = a10 * a10 + a20 * a20 + a21 * a21;
    if off == 0.0 {
        return (Vector3::new(a00, a11, a22), Matrix3::identity());
    }
    // λ = q + 2 p cos(φ + 2πk/3), with B = (A − q 1)/p and cos 3φ = det(B)/2.
    let q = (a00 + a11 + a22) / 3.0;
    let (d0, d1, d2) = (a00 - q, a11 - q, a22 - q);
    let p = ((d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * off) / 6.0).sqrt();
    let b = (a - Matrix3::identity() * q) / p;
    let r = (b.determinant() * 0.5).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    // φ ∈ [0, π/3]: the largest eigenvalue is the farthest from the middle one for φ ≤ π/6
    // (r ≥ 0), the smallest for the rest.
    let far = if r >= 0.0 {
        q + 2.0 * p * phi.cos()
    } else {
        q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
    };
    let u = null_vector(&(a - Matrix3::identity() * far));
    // An orthonormal basis (e, f) of the plane orthogonal to u, and A restricted to it.
    let e = if u.x.abs() > u.y.abs() {
        Vector3::new(-u.z, 0.0, u.x) / u.x.hypot(u.z)
    } else {
        Vector3::new(0.0, u.z, -u.y) / u.y.hypot(u.z)
    };
    let f = u.cross(&e);
    let (ae, af) = (a * e, a * f);
    let (s00, s01, s11) = (e.dot(&ae), e.dot(&af), f.dot(&af));
    // The Jacobi rotation that zeroes s01: t = tan θ, the smaller root of t² + 2τt − 1 = 0.
    let (c, s, t) = if s01 == 0.0 {
        (1.0, 0.0, 0.0)
    } else {
        let tau = (s11 - s00) / (2.0 * s01);
        let t = 1.0_f64.copysign(tau) / (tau.abs() + 1.0_f64.hypot(tau));
        let c = 1.0 / 1.0_f64.hypot(t);
        (c, t * c, t)
    };
    let (v1, v2) = (e * c - f * s, e * s + f * c);
    // The far eigenvalue as u's Rayleigh quotient: as accurate as u, to second order.
    let values = Vector3::new(u.dot(&(a * u)), s00 - t * s01, s11 + t * s01);
    (values, Matrix3::from_columns(&[u, v1, v2]))
}

/// A unit vector `x` with `c x ≈ 0` for a `c` of rank two (a symmetric `A − λ 1` at a simple
/// eigenvalue `λ`): the longest of the cross products of `c`'s rows, normalised.
fn null_vector(c: &Matrix3<f64>) -> Vector3<f64> {
    let (r0, r1, r2) = (
        c.row(0).transpose(),
        c.row(1).transpose(),
        c.row(2).transpose(),
    );
    let candidates = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let mut best = candidates[0];
    let mut best_norm = best.norm_squared();
    for x in &candidates[1..] {
        let n = x.norm_squared();
        if n > best_norm {
            best = *x;
            best_norm = n;
        }
    }
    if best_norm > 0.0 {
        best / best_norm.sqrt()
    } else {
        // `c` of rank one or zero: every vector orthogonal to its rows is a null vector.
        let row = [r0, r1, r2]
            .into_iter()
            .max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))
            .unwrap_or(r0);
        let any = if row.x.abs() > row.y.abs() {
            Vector3::new(-row.z, 0.0, row.x)
        } else {
            Vector3::new(0.0, row.z, -row.y)
        };
        let n = any.norm();
        if n > 0.0 { any / n } else { Vector3::x() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::SymmetricEigen;

    /// `V diag(λ) Vᵀ` gives `a` back, `V` is orthonormal, and the eigenvalues are
    /// nalgebra's, each to `tol` of `‖a‖`.
    fn check(a: &Matrix3<f64>, tol: f64) {
        let (l, v) = symmetric_eigen3(a);
        let scale = a.norm().max(f64::MIN_POSITIVE);
        let back = v * Matrix3::from_diagonal(&l) * v.transpose();
        assert!((back - a).norm() <= tol * scale, "{a}: {l} {v}");
        assert!(
            (v.transpose() * v - Matrix3::identity()).norm() <= tol,
            "{a}: {v}"
        );
        let mut ours = [l[0], l[1], l[2]];
        let reference = SymmetricEigen::new(*a).eigenvalues;
        let mut theirs = [reference[0], reference[1], reference[2]];
        ours.sort_by(f64::total_cmp);
        theirs.sort_by(f64::total_cmp);
        for k in 0..3 {
            assert!(
                (ours[k] - theirs[k]).abs() <= tol * scale,
                "{a}: {ours:?} {theirs:?}"
            );
        }
    }

    fn rotation(x: f64, y: f64, z: f64) -> Matrix3<f64> {
        *nalgebra::Rotation3::from_euler_angles(x, y, z).matrix()
    }

    #[test]
    fn decomposes_random_symmetric_matrices() {
        // A fixed linear congruential sequence: varied signs, scales and conditioning.
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut next = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let scale = 10f64.powf(6.0 * next());
            let e = [next(), next(), next(), next(), next(), next()].map(|x| x * scale);
            let a = Matrix3::new(e[0], e[1], e[2], e[1], e[3], e[4], e[2], e[4], e[5]);
            check(&a, 1e-14);
        }
    }

    #[test]
    fn keeps_its_accuracy_at_double_and_triple_eigenvalues() {
        let r = rotation(0.3, -1.1, 0.7);
        for d in [
            [1.0, 1.0, 2.0],
            [1.0, 2.0, 2.0],
            [1.0, 1.0 + 1e-9, 3.0],
            [-1.0, 1e-12, 1e-12],
            [0.002, 0.002, 0.002],
            [0.0, 0.0, 1.0],
            [0.0, 0.0, 0.0],
            [5.0, -5.0, 5.0 + 1e-13],
        ] {
            let a = r * Matrix3::from_diagonal(&Vector3::from(d)) * r.transpose();
            check(&a, 1e-14);
        }
        // Diagonal and rank-one inputs take the shortcuts.
        check(&Matrix3::from_diagonal(&Vector3::new(3.0, -1.0, 2.0)), 0.0);
        let x = Vector3::new(0.2, -0.5, 0.7);
        check(&(x * x.transpose()), 1e-14);
    }

    #[test]
    fn non_finite_entries_give_non_finite_results() {
        let mut a = Matrix3::identity();
        a[(1, 0)] = f64::NAN;
        a[(0, 1)] = f64::NAN;
        let (l, _) = symmetric_eigen3(&a);
        assert!(l.iter().any(|x| !x.is_finite()));
    }
}

//! Task-space references and errors: `e = x_d ⊖ x` with the position difference and the SO(3)
//! log of `R_d Rᵀ` (world axes, `docs/conventions.md`), so that `ė = ẋ_d − ẋ` to first order.

use nalgebra::{Matrix3, Vector3, Vector6};
use rac_kinematics::Se3;

/// The desired tip motion at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskReference {
    /// Desired pose `x_d` (world placement of the tip).
    pub pose: Se3,
    /// Desired twist `ẋ_d = [ṗ_d; ω_d]` (world axes).
    pub twist: Vector6<f64>,
    /// Desired acceleration `ẍ_d = [p̈_d; ω̇_d]`.
    pub accel: Vector6<f64>,
}

impl TaskReference {
    /// A constant pose (zero twist and acceleration).
    pub fn hold(pose: Se3) -> Self {
        Self {
            pose,
            twist: Vector6::zeros(),
            accel: Vector6::zeros(),
        }
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.pose.is_finite()
            && self
                .twist
                .as_slice()
                .iter()
                .chain(self.accel.as_slice())
                .all(|x| x.is_finite())
    }
}

/// The rotation vector `log(R)` (axis × angle, angle in `[0, π]`), accurate to rounding near
/// 0 (where `acos` of the trace loses half the digits) and near π.
pub fn so3_log(r: &Matrix3<f64>) -> Vector3<f64> {
    let cos = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let w = Vector3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let sin = w.norm();
    let theta = sin.atan2(cos);
    if sin > 1e-6 {
        return w * (theta / sin);
    }
    if cos > 0.0 {
        // θ ≈ 0: θ/sin θ = 1 + θ²/6 + O(θ⁴).
        return w * (1.0 + theta * theta / 6.0);
    }
    // θ ≈ π: (R + Rᵀ)/2 − cos θ·1 = (1 − cos θ) a aᵀ.
    let b = (r + r.transpose()) * 0.5 - Matrix3::identity() * cos;
    let k = (0..3)
        .max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)]))
        .unwrap_or(0);
    let mut a = b.column(k) / (b[(k, k)] * (1.0 - cos)).max(f64::MIN_POSITIVE).sqrt();
    a /= a.norm().max(f64::MIN_POSITIVE);
    // Keep the sign consistent with the (tiny) antisymmetric part when there is one.
    if a.dot(&w) < 0.0 {
        a = -a;
    }
    a * theta
}

/// The rotation vector of `r` nearest `near` among its equivalent representations
/// `(θ + 2πk)·a` (k ∈ {−1, 0, 1}, `θa = log(R)`): a chart of SO(3) that is continuous along a
/// path when `near` is the previous sample, unlike the principal log whose axis flips where
/// the angle crosses π. Used for reporting (Eq. 30, Fig. 3), never for control.
pub fn rotation_vector_near(r: &Matrix3<f64>, near: &Vector3<f64>) -> Vector3<f64> {
    let principal = so3_log(r);
    let theta = principal.norm();
    if theta < 1e-12 {
        return principal;
    }
    let axis = principal / theta;
    let tau = 2.0 * std::f64::consts::PI;
    // The nearest by squared distance (the same order as the distance, without its roots).
    [principal, axis * (theta - tau), axis * (theta + tau)]
        .into_iter()
        .min_by(|a, b| {
            (a - near)
                .norm_squared()
                .total_cmp(&(b - near).norm_squared())
        })
        .unwrap_or(principal)
}

/// Pose error `[p_d − p; log(R_d Rᵀ)]` in world axes.
pub fn pose_error(desired: &Se3, actual: &Se3) -> Vector6<f64> {
    let dp = desired.translation - actual.translation;
    let dr = so3_log(&(desired.rotation * actual.rotation.transpose()));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

#[cfg(test)]
mod tests {

    #[test]
    fn the_rotation_vector_stays_continuous_through_pi() {
        use nalgebra::Rotation3;
        let axis = nalgebra::Vector3::new(0.3, -0.5, 0.8).normalize();
        let mut near = super::so3_log(
            Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), 3.0).matrix(),
        );
        for k in 0..200 {
            let angle = 3.0 + 0.002 * k as f64; // through π at k ≈ 71
            let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
            let v = super::rotation_vector_near(r.matrix(), &near);
            assert!((v - axis * angle).norm() < 1e-9, "angle {angle}: {v:?}");
            // The same rotation, whichever representative.
            let back = Rotation3::new(v);
            assert!((back.matrix() - r.matrix()).norm() < 1e-9);
            near = v;
        }
        // The principal log flips there.
        let past = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), 3.2);
        assert!(
            (super::so3_log(past.matrix()) + axis * (2.0 * std::f64::consts::PI - 3.2)).norm()
                < 1e-9
        );
    }
    use super::*;
    use nalgebra::Rotation3;

    fn rz(a: f64) -> Matrix3<f64> {
        *Rotation3::from_axis_angle(&Vector3::z_axis(), a).matrix()
    }

    #[test]
    fn zero_error_and_wrap_around_pi() {
        let x = Se3::from_xyz_rpy([0.3, 0.1, 0.5], [0.2, -0.4, 1.0]);
        assert_eq!(pose_error(&x, &x).norm(), 0.0);
        let d = 179f64.to_radians();
        let e = pose_error(
            &Se3::new(rz(d), Vector3::zeros()),
            &Se3::new(rz(-d), Vector3::zeros()),
        );
        // R_d Rᵀ = Rz(358°) = Rz(−2°): the short way round, not 358°.
        assert!(
            (e[5].abs() - 2f64.to_radians()).abs() < 1e-12 && e[3].abs() < 1e-12,
            "{e}"
        );
        // Exactly π: magnitude π about z, either sign.
        let e = pose_error(
            &Se3::new(rz(std::f64::consts::PI), Vector3::zeros()),
            &Se3::identity(),
        );
        assert!((e.norm() - std::f64::consts::PI).abs() < 1e-9 && e.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn small_rotation_error_is_the_angular_difference() {
        let w = Vector3::new(0.01, -0.02, 0.015);
        let r = Rotation3::from_scaled_axis(w);
        let e = pose_error(&Se3::new(*r.matrix(), Vector3::zeros()), &Se3::identity());
        assert!((e.fixed_rows::<3>(3) - w).norm() < 1e-16);
        // and exp(log(R)) = R near π
        let r = Rotation3::from_scaled_axis(
            Vector3::new(0.3, -2.0, 2.2).normalize() * (std::f64::consts::PI - 1e-9),
        );
        let back = Rotation3::from_scaled_axis(so3_log(r.matrix()));
        assert!((back.matrix() - r.matrix()).norm() < 1e-8);
    }
}

//! Spatial algebra: rigid transforms, spatial motion and force vectors, rigid-body inertia.
//!
//! All six-vectors are ordered `[linear; angular]` (Pinocchio's convention). A transform
//! `a_from_b: Se3` maps coordinates of a point in frame `b` to frame `a`:
//! `p_a = rotation * p_b + translation`.

use nalgebra::{Matrix3, Matrix6, Rotation3, SymmetricEigen, Vector3, Vector6};

use crate::Error;

/// Skew-symmetric cross-product matrix: `skew(a) * b == a.cross(&b)`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// A rigid transform (element of SE(3)) stored as a rotation matrix and a translation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Se3 {
    /// Rotation matrix (orthonormal, determinant +1): columns are the axes of `b` in `a`.
    pub rotation: Matrix3<f64>,
    /// Origin of `b` expressed in `a`.
    pub translation: Vector3<f64>,
}

impl Default for Se3 {
    fn default() -> Self {
        Self::identity()
    }
}

impl Se3 {
    /// The identity transform.
    #[inline]
    pub fn identity() -> Self {
        Self {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// Builds a transform from a rotation matrix and a translation.
    #[inline]
    pub fn new(rotation: Matrix3<f64>, translation: Vector3<f64>) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    /// Builds a transform from URDF's `xyz` and `rpy` (fixed-axis roll about x, then pitch
    /// about y, then yaw about z: `R = Rz(yaw) Ry(pitch) Rx(roll)`).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let r = Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        Self {
            rotation: *r.matrix(),
            translation: Vector3::new(xyz[0], xyz[1], xyz[2]),
        }
    }

    /// The 4×4 homogeneous matrix `[[R, p], [0, 1]]`.
    pub fn to_homogeneous(&self) -> nalgebra::Matrix4<f64> {
        let mut m = nalgebra::Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// Composition `self * other` (`a_from_b * b_from_c = a_from_c`).
    #[inline]
    pub fn compose(&self, other: &Se3) -> Se3 {
        Se3 {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }

    /// The inverse transform (`a_from_b` → `b_from_a`).
    #[inline]
    pub fn inverse(&self) -> Se3 {
        let rt = self.rotation.transpose();
        Se3 {
            rotation: rt,
            translation: -(rt * self.translation),
        }
    }

    /// Transforms a point of `b` into `a`.
    #[inline]
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// Moves a motion vector expressed in `b` into `a`.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let angular = self.rotation * m.angular;
        Motion {
            linear: self.rotation * m.linear + self.translation.cross(&angular),
            angular,
        }
    }

    /// Moves a motion vector expressed in `a` into `b` (the inverse action, without forming
    /// the inverse).
    #[inline]
    pub fn act_inv_motion(&self, m: &Motion) -> Motion {
        let rt = self.rotation.transpose();
        Motion {
            linear: rt * (m.linear - self.translation.cross(&m.angular)),
            angular: rt * m.angular,
        }
    }

    /// Moves a force vector expressed in `b` into `a`.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let linear = self.rotation * f.linear;
        Force {
            linear,
            angular: self.rotation * f.angular + self.translation.cross(&linear),
        }
    }

    /// Moves a force vector expressed in `a` into `b`.
    #[inline]
    pub fn act_inv_force(&self, f: &Force) -> Force {
        let rt = self.rotation.transpose();
        Force {
            linear: rt * f.linear,
            angular: rt * (f.angular - self.translation.cross(&f.linear)),
        }
    }

    /// The 6×6 matrix of [`Se3::act_motion`] (`[v; ω]` ordering).
    pub fn motion_matrix(&self) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rotation);
        x.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(skew(&self.translation) * self.rotation));
        x
    }

    /// The 6×6 matrix of [`Se3::act_force`] (`[f; n]` ordering); equals `motion_matrix⁻ᵀ`.
    pub fn force_matrix(&self) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rotation);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rotation);
        x.fixed_view_mut::<3, 3>(3, 0)
            .copy_from(&(skew(&self.translation) * self.rotation));
        x
    }

    /// True when every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.rotation
            .as_slice()
            .iter()
            .chain(self.translation.as_slice())
            .all(|x| x.is_finite())
    }
}

impl std::ops::Mul for Se3 {
    type Output = Se3;
    #[inline]
    fn mul(self, rhs: Se3) -> Se3 {
        self.compose(&rhs)
    }
}

/// A spatial motion vector (twist or spatial acceleration), `[linear; angular]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Linear part (velocity of the point at the frame origin, for a twist).
    pub linear: Vector3<f64>,
    /// Angular part.
    pub angular: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    #[inline]
    pub fn zero() -> Self {
        // `new` rather than `zeros`: nalgebra builds `zeros` from an iterator through a stack
        // temporary whose two narrow stores a 32-byte load then cannot forward (a
        // store-forwarding stall per zeroed force in the plant's stage loop, docs/perf.md).
        Self {
            linear: Vector3::new(0.0, 0.0, 0.0),
            angular: Vector3::new(0.0, 0.0, 0.0),
        }
    }

    /// Builds a motion from its parts.
    #[inline]
    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        Self { linear, angular }
    }

    /// Spatial cross product of motions `self ×ₘ m` (the derivative of `m` in a frame moving
    /// with `self`).
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion {
            linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular),
            angular: self.angular.cross(&m.angular),
        }
    }

    /// Spatial cross product with a force `self ×* f`.
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force {
            linear: self.angular.cross(&f.linear),
            angular: self.angular.cross(&f.angular) + self.linear.cross(&f.linear),
        }
    }

    /// The power pairing `mᵀ f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.linear.dot(&f.linear) + self.angular.dot(&f.angular)
    }

    /// As a stacked 6-vector `[linear; angular]`.
    #[inline]
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.linear.x,
            self.linear.y,
            self.linear.z,
            self.angular.x,
            self.angular.y,
            self.angular.z,
        )
    }

    /// From a stacked 6-vector `[linear; angular]`.
    #[inline]
    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self {
            linear: Vector3::new(v[0], v[1], v[2]),
            angular: Vector3::new(v[3], v[4], v[5]),
        }
    }
}

impl std::ops::Add for Motion {
    type Output = Motion;
    #[inline]
    fn add(self, o: Motion) -> Motion {
        Motion {
            linear: self.linear + o.linear,
            angular: self.angular + o.angular,
        }
    }
}

impl std::ops::Sub for Motion {
    type Output = Motion;
    #[inline]
    fn sub(self, o: Motion) -> Motion {
        Motion {
            linear: self.linear - o.linear,
            angular: self.angular - o.angular,
        }
    }
}

impl std::ops::Mul<f64> for Motion {
    type Output = Motion;
    #[inline]
    fn mul(self, s: f64) -> Motion {
        Motion {
            linear: self.linear * s,
            angular: self.angular * s,
        }
    }
}

/// A spatial force vector (wrench), `[linear (force); angular (moment about the origin)]`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// Force.
    pub linear: Vector3<f64>,
    /// Moment about the frame origin.
    pub angular: Vector3<f64>,
}

impl Force {
    /// The zero force.
    #[inline]
    pub fn zero() -> Self {
        // `new` rather than `zeros`: nalgebra builds `zeros` from an iterator through a stack
        // temporary whose two narrow stores a 32-byte load then cannot forward (a
        // store-forwarding stall per zeroed force in the plant's stage loop, docs/perf.md).
        Self {
            linear: Vector3::new(0.0, 0.0, 0.0),
            angular: Vector3::new(0.0, 0.0, 0.0),
        }
    }

    /// Builds a force from its parts.
    #[inline]
    pub fn new(linear: Vector3<f64>, angular: Vector3<f64>) -> Self {
        Self { linear, angular }
    }

    /// As a stacked 6-vector `[linear; angular]`.
    #[inline]
    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.linear.x,
            self.linear.y,
            self.linear.z,
            self.angular.x,
            self.angular.y,
            self.angular.z,
        )
    }

    /// From a stacked 6-vector `[linear; angular]`.
    #[inline]
    pub fn from_vector(v: &Vector6<f64>) -> Self {
        Self {
            linear: Vector3::new(v[0], v[1], v[2]),
            angular: Vector3::new(v[3], v[4], v[5]),
        }
    }
}

impl std::ops::Add for Force {
    type Output = Force;
    #[inline]
    fn add(self, o: Force) -> Force {
        Force {
            linear: self.linear + o.linear,
            angular: self.angular + o.angular,
        }
    }
}

impl std::ops::AddAssign for Force {
    #[inline]
    fn add_assign(&mut self, o: Force) {
        self.linear += o.linear;
        self.angular += o.angular;
    }
}

impl std::ops::Sub for Force {
    type Output = Force;
    #[inline]
    fn sub(self, o: Force) -> Force {
        Force {
            linear: self.linear - o.linear,
            angular: self.angular - o.angular,
        }
    }
}

impl std::ops::Mul<f64> for Force {
    type Output = Force;
    #[inline]
    fn mul(self, s: f64) -> Force {
        Force {
            linear: self.linear * s,
            angular: self.angular * s,
        }
    }
}

/// Rigid-body inertia: mass, centre of mass and rotational inertia about the centre of mass,
/// all expressed in the body's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the body frame (m).
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, in body-frame axes (kg·m²).
    pub rot_inertia: Matrix3<f64>,
}

impl Default for Inertia {
    fn default() -> Self {
        Self::zero()
    }
}

impl Inertia {
    /// Whether every off-diagonal product of the rotational inertia is zero: the body frame
    /// lies along the principal axes ([`crate::Model::principal_axes`]).
    pub fn is_principal(&self) -> bool {
        let i = &self.rot_inertia;
        (0..3).all(|r| (0..3).all(|c| r == c || i[(r, c)] == 0.0))
    }

    /// Checks that the inertia is physical: finite, mass ≥ 0 (and > 0 when the rotational
    /// inertia is non-zero), rotational inertia symmetric positive semi-definite and
    /// satisfying the triangle inequality. `element` names it in the error.
    pub fn check(&self, element: &str) -> Result<(), Error> {
        let finite =
            |field: &'static str, values: &[f64]| match values.iter().find(|v| !v.is_finite()) {
                Some(&value) => Err(Error::NonFiniteValue {
                    element: element.to_owned(),
                    field,
                    value,
                }),
                None => Ok(()),
            };
        finite("mass", &[self.mass])?;
        finite("com", self.com.as_slice())?;
        finite("inertia", self.rot_inertia.as_slice())?;
        let scale = self.rot_inertia.abs().max().max(f64::MIN_POSITIVE);
        if self.mass < 0.0 || (self.mass == 0.0 && self.rot_inertia.abs().max() > 0.0) {
            return Err(Error::InvalidMass {
                link: element.to_owned(),
                mass: self.mass,
            });
        }
        let sym = (self.rot_inertia + self.rot_inertia.transpose()) * 0.5;
        let eig = SymmetricEigen::new(sym).eigenvalues;
        let mut m = [eig[0], eig[1], eig[2]];
        m.sort_by(|a, b| a.total_cmp(b));
        let tol = 1e-10 * scale;
        if m[0] < -tol {
            return Err(Error::InertiaNotPositive {
                link: element.to_owned(),
                eigenvalue: m[0],
            });
        }
        if m[0] + m[1] < m[2] - tol {
            return Err(Error::TriangleInequality {
                link: element.to_owned(),
                moments: m,
            });
        }
        Ok(())
    }

    /// The inertia of nothing.
    #[inline]
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            rot_inertia: Matrix3::zeros(),
        }
    }

    /// Builds an inertia from mass, centre of mass and rotational inertia about the COM.
    #[inline]
    pub fn new(mass: f64, com: Vector3<f64>, rot_inertia: Matrix3<f64>) -> Self {
        Self {
            mass,
            com,
            rot_inertia,
        }
    }

    /// A point mass at `com`.
    pub fn point_mass(mass: f64, com: Vector3<f64>) -> Self {
        Self {
            mass,
            com,
            rot_inertia: Matrix3::zeros(),
        }
    }

    /// Rotational inertia about the frame origin: `I_c + m (|c|² 1 − c cᵀ)`.
    #[inline]
    pub fn rot_inertia_at_origin(&self) -> Matrix3<f64> {
        let c = &self.com;
        self.rot_inertia + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * self.mass
    }

    /// The ten inertial parameters `[m, m·cx, m·cy, m·cz, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]`
    /// with the rotational inertia about the frame origin (Pinocchio's order).
    pub fn to_parameters(&self) -> [f64; 10] {
        let i = self.rot_inertia_at_origin();
        let h = self.com * self.mass;
        [
            self.mass,
            h.x,
            h.y,
            h.z,
            i[(0, 0)],
            i[(0, 1)],
            i[(1, 1)],
            i[(0, 2)],
            i[(1, 2)],
            i[(2, 2)],
        ]
    }

    /// Inverse of [`Inertia::to_parameters`]. A zero mass gives a zero first moment (the COM
    /// is then meaningless and set to the origin).
    pub fn from_parameters(p: &[f64; 10]) -> Self {
        let mass = p[0];
        let com = if mass != 0.0 {
            Vector3::new(p[1], p[2], p[3]) / mass
        } else {
            Vector3::zeros()
        };
        let io = Matrix3::new(p[4], p[5], p[7], p[5], p[6], p[8], p[7], p[8], p[9]);
        let rot_inertia =
            io - (Matrix3::identity() * com.norm_squared() - com * com.transpose()) * mass;
        Self {
            mass,
            com,
            rot_inertia,
        }
    }

    /// The inertia seen from frame `a` when this one is expressed in frame `b`
    /// (`a_from_b`).
    #[inline]
    pub fn transformed(&self, a_from_b: &Se3) -> Inertia {
        let r = &a_from_b.rotation;
        Inertia {
            mass: self.mass,
            com: a_from_b.transform_point(&self.com),
            rot_inertia: r * self.rot_inertia * r.transpose(),
        }
    }

    /// Sum of two rigid bodies expressed in the same frame (parallel-axis theorem).
    pub fn add(&self, other: &Inertia) -> Inertia {
        let m = self.mass + other.mass;
        if m <= 0.0 {
            return Inertia {
                mass: m,
                com: Vector3::zeros(),
                rot_inertia: self.rot_inertia + other.rot_inertia,
            };
        }
        let com = (self.com * self.mass + other.com * other.mass) / m;
        let shift = |i: &Inertia| {
            let d = i.com - com;
            i.rot_inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * i.mass
        };
        Inertia {
            mass: m,
            com,
            rot_inertia: shift(self) + shift(other),
        }
    }

    /// Spatial momentum (force-like) `I v` of a body moving with twist `v`.
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        let linear = (v.linear - self.com.cross(&v.angular)) * self.mass;
        Force {
            linear,
            angular: self.rot_inertia * v.angular + self.com.cross(&linear),
        }
    }

    /// The 6×6 spatial inertia matrix about the frame origin (`[linear; angular]`).
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        let h = skew(&(self.com * self.mass));
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * self.mass));
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-h));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&h);
        m.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&self.rot_inertia_at_origin());
        m
    }

    /// Kinetic energy `½ vᵀ I v` of the body moving with twist `v`.
    pub fn kinetic_energy(&self, v: &Motion) -> f64 {
        0.5 * v.dot(&self.mul_motion(v))
    }
}

/// [`Inertia::check`] as a free function (`element` names the inertia in the error).
pub fn check_inertia(element: &str, i: &Inertia) -> Result<(), Error> {
    i.check(element)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn sample_se3() -> Se3 {
        Se3::from_xyz_rpy([0.3, -0.2, 0.5], [0.4, -1.1, 2.3])
    }

    #[test]
    fn inverse_composes_to_identity() {
        let x = sample_se3();
        let id = x.compose(&x.inverse());
        assert_relative_eq!(id.rotation, Matrix3::identity(), epsilon = 1e-14);
        assert_relative_eq!(id.translation, Vector3::zeros(), epsilon = 1e-14);
    }

    #[test]
    fn actions_match_their_matrices() {
        let x = sample_se3();
        let m = Motion::new(Vector3::new(1.0, 2.0, -0.5), Vector3::new(-0.3, 0.7, 0.2));
        let f = Force::new(Vector3::new(0.2, -1.0, 3.0), Vector3::new(0.1, 0.4, -0.9));
        assert_relative_eq!(
            x.act_motion(&m).to_vector(),
            x.motion_matrix() * m.to_vector(),
            epsilon = 1e-13
        );
        assert_relative_eq!(
            x.act_force(&f).to_vector(),
            x.force_matrix() * f.to_vector(),
            epsilon = 1e-13
        );
        assert_relative_eq!(
            x.act_inv_motion(&x.act_motion(&m)).to_vector(),
            m.to_vector(),
            epsilon = 1e-13
        );
        assert_relative_eq!(
            x.act_inv_force(&x.act_force(&f)).to_vector(),
            f.to_vector(),
            epsilon = 1e-13
        );
        // Power is frame-invariant.
        assert_relative_eq!(
            x.act_motion(&m).dot(&x.act_force(&f)),
            m.dot(&f),
            epsilon = 1e-13
        );
    }

    #[test]
    fn inertia_parameters_round_trip_and_matrix() {
        let i = Inertia::new(
            2.5,
            Vector3::new(0.1, -0.05, 0.2),
            Matrix3::new(0.03, 0.001, -0.002, 0.001, 0.04, 0.003, -0.002, 0.003, 0.05),
        );
        let back = Inertia::from_parameters(&i.to_parameters());
        assert_relative_eq!(back.mass, i.mass, epsilon = 1e-14);
        assert_relative_eq!(back.com, i.com, epsilon = 1e-14);
        assert_relative_eq!(back.rot_inertia, i.rot_inertia, epsilon = 1e-14);
        let v = Motion::new(Vector3::new(0.3, -0.1, 0.7), Vector3::new(1.0, 0.5, -0.2));
        assert_relative_eq!(
            i.mul_motion(&v).to_vector(),
            i.to_matrix() * v.to_vector(),
            epsilon = 1e-13
        );
    }

    #[test]
    fn transformed_inertia_is_consistent_with_force_action() {
        let i = Inertia::new(
            1.7,
            Vector3::new(0.2, 0.1, -0.3),
            Matrix3::from_diagonal(&Vector3::new(0.02, 0.03, 0.04)),
        );
        let x = sample_se3();
        let v_a = Motion::new(Vector3::new(0.3, -0.1, 0.7), Vector3::new(1.0, 0.5, -0.2));
        let lhs = i.transformed(&x).mul_motion(&v_a);
        let rhs = x.act_force(&i.mul_motion(&x.act_inv_motion(&v_a)));
        assert_relative_eq!(lhs.to_vector(), rhs.to_vector(), epsilon = 1e-13);
    }

    #[test]
    fn adding_inertias_adds_spatial_matrices() {
        let a = Inertia::new(
            1.0,
            Vector3::new(0.1, 0.0, 0.0),
            Matrix3::from_diagonal(&Vector3::new(0.01, 0.02, 0.03)),
        );
        let b = Inertia::new(
            3.0,
            Vector3::new(-0.2, 0.3, 0.1),
            Matrix3::from_diagonal(&Vector3::new(0.05, 0.04, 0.02)),
        );
        assert_relative_eq!(
            a.add(&b).to_matrix(),
            a.to_matrix() + b.to_matrix(),
            epsilon = 1e-13
        );
    }
}

//! World-frame spatial inertia about the world origin, in the additive form
//! (mass, first moment, rotational inertia about the origin).

use nalgebra::{Matrix3, Matrix6, Vector3};
use rac_kinematics::spatial::skew;
use rac_kinematics::{Force, Inertia, Motion, Se3};

/// Spatial inertia about a frame origin: `I = [[m·1, −[h]×], [[h]×, I_o]]`. Sums of bodies
/// are sums of fields, which is why the composite algorithms use it.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct OriginInertia {
    pub m: f64,
    pub h: Vector3<f64>,
    pub io: Matrix3<f64>,
}

impl OriginInertia {
    #[inline]
    pub fn zero() -> Self {
        Self {
            m: 0.0,
            h: Vector3::zeros(),
            io: Matrix3::zeros(),
        }
    }

    /// The body inertia `b` (expressed in a frame placed at `x` in world) about the world origin.
    #[inline]
    pub fn from_body(b: &Inertia, x: &Se3) -> Self {
        let c = x.transform_point(&b.com);
        let r = &x.rotation;
        let ic = r * b.rot_inertia * r.transpose();
        let io = ic + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * b.mass;
        Self {
            m: b.mass,
            h: c * b.mass,
            io,
        }
    }

    #[inline]
    pub fn add_assign(&mut self, o: &OriginInertia) {
        self.m += o.m;
        self.h += o.h;
        self.io += o.io;
    }

    /// `I v`.
    #[inline]
    pub fn mul(&self, v: &Motion) -> Force {
        Force {
            linear: v.linear * self.m - self.h.cross(&v.angular),
            angular: self.h.cross(&v.linear) + self.io * v.angular,
        }
    }

    pub fn to_matrix(self) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        let hx = skew(&self.h);
        x.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * self.m));
        x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hx));
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&hx);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.io);
        x
    }
}

/// Matrix of `m ↦ v ×ₘ m` (`[linear; angular]`).
#[inline]
pub(crate) fn motion_cross_matrix(v: &Motion) -> Matrix6<f64> {
    let w = skew(&v.angular);
    let l = skew(&v.linear);
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    x.fixed_view_mut::<3, 3>(0, 3).copy_from(&l);
    x.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    x
}

/// Matrix of `f ↦ v ×* f`.
#[inline]
pub(crate) fn force_cross_matrix(v: &Motion) -> Matrix6<f64> {
    let w = skew(&v.angular);
    let l = skew(&v.linear);
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    x.fixed_view_mut::<3, 3>(3, 0).copy_from(&l);
    x.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
    x
}

/// Matrix of `m ↦ m ×* f` (the "×̄" operator of Echeandia & Wensing).
#[inline]
pub(crate) fn force_bar_matrix(f: &Force) -> Matrix6<f64> {
    let fl = skew(&f.linear);
    let fa = skew(&f.angular);
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-fl));
    x.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-fl));
    x.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-fa));
    x
}

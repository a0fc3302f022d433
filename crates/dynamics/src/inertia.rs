//! World-frame spatial inertia about the world origin, in the additive form
//! (mass, first moment, rotational inertia about the origin).

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use rac_kinematics::spatial::skew;
use rac_kinematics::{Force, Inertia, Motion, Se3};
use wide::f64x4;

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
    /// `R I_c Rᵀ` is formed column by column in four-lane vectors (`A = R I_c`, then `A Rᵀ`),
    /// of which the six entries on and below the diagonal are kept (the result is symmetric);
    /// the parallel-axis term entry by entry.
    #[inline]
    pub fn from_body(b: &Inertia, x: &Se3) -> Self {
        let c = x.transform_point(&b.com);
        let r = &x.rotation;
        let m = b.mass;
        // R I Rᵀ by columns, four lanes (three used): A = R I, then W = A Rᵀ.
        let col = |k: usize| f64x4::from([r[(0, k)], r[(1, k)], r[(2, k)], 0.0]);
        let (r0, r1, r2) = (col(0), col(1), col(2));
        let ic = &b.rot_inertia;
        let a = |l: usize| {
            r0 * f64x4::splat(ic[(0, l)])
                + r1 * f64x4::splat(ic[(1, l)])
                + r2 * f64x4::splat(ic[(2, l)])
        };
        let (a0, a1, a2) = (a(0), a(1), a(2));
        let w = |q: usize| {
            (a0 * f64x4::splat(r[(q, 0)])
                + a1 * f64x4::splat(r[(q, 1)])
                + a2 * f64x4::splat(r[(q, 2)]))
            .to_array()
        };
        let (w0, w1, w2) = (w(0), w(1), w(2));
        let (xx, yy, zz) = (c.x * c.x, c.y * c.y, c.z * c.z);
        let i00 = w0[0] + m * (yy + zz);
        let i11 = w1[1] + m * (xx + zz);
        let i22 = w2[2] + m * (xx + yy);
        let i01 = w0[1] - m * c.x * c.y;
        let i02 = w0[2] - m * c.x * c.z;
        let i12 = w1[2] - m * c.y * c.z;
        Self {
            m,
            h: c * m,
            io: Matrix3::new(i00, i01, i02, i01, i11, i12, i02, i12, i22),
        }
    }

    /// `self − o`, field by field (inertias about the origin add and subtract as their
    /// fields do).
    #[inline]
    pub fn minus(&self, o: &OriginInertia) -> OriginInertia {
        OriginInertia {
            m: self.m - o.m,
            h: self.h - o.h,
            io: self.io - o.io,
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

    /// The 6×6 matrix (the tests' dense reference; the algorithms use
    /// [`Self::write_matrix`]).
    #[cfg(test)]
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

    /// [`Self::to_matrix`] written into `x`, the same numbers bit for bit (the identity's
    /// zeros times `m`, the skew block's zeros negated): ABA fills one per body per call, and
    /// a matrix returned by value is built on the stack and then copied into place.
    #[inline]
    pub fn write_matrix(&self, x: &mut Matrix6<f64>) {
        let hx = skew(&self.h);
        let zero = 0.0 * self.m;
        for c in 0..3 {
            for r in 0..3 {
                x[(r, c)] = if r == c { self.m } else { zero };
                x[(r, c + 3)] = -hx[(r, c)];
                x[(r + 3, c)] = hx[(r, c)];
                x[(r + 3, c + 3)] = self.io[(r, c)];
            }
        }
    }
}

/// The Coriolis-sweep block `B = ½ (v×* I − I v×ₘ + (I v)×̄)` of a body inertia `I` about
/// the origin moving with spatial velocity `v = (l, ω)` (Echeandia & Wensing), in the form it
/// always has: with `a = m l + ω × h`, `B = [[0, −[a]×], [0, Q]]` and
/// `Q = ½ (2(l·h) 1 − h lᵀ − l hᵀ + [ω]× I_o − I_o [ω]× − [h × l + I_o ω]×)`. Two 3×3
/// products instead of two 6×6 ones; sums of blocks are sums of fields, as for the inertias.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct CoriolisBlock {
    pub a: Vector3<f64>,
    pub q: Matrix3<f64>,
}

impl CoriolisBlock {
    #[inline(always)]
    pub fn new(y: &OriginInertia, v: &Motion) -> Self {
        let (l, w) = (&v.linear, &v.angular);
        let a = l * y.m + w.cross(&y.h);
        let fa = y.h.cross(l) + y.io * w;
        let hl = y.h * l.transpose();
        // `[ω]× I_o − I_o [ω]× = W + Wᵀ` with `W = [ω]× I_o` (`I_o` is symmetric, `[ω]×`
        // skew), and `W`'s columns are `ω × (I_o's columns)`: one product of three cross
        // products instead of two 3×3 products. The entries are the two products' bit for bit
        // (the same terms summed in the same order, `[ω]×`'s zeros left out), up to the sign
        // of a zero.
        let wi = skew_times(w, &y.io);
        let q =
            (Matrix3::identity() * (2.0 * l.dot(&y.h)) - hl - hl.transpose() + wi + wi.transpose()
                - skew(&fa))
                * 0.5;
        Self { a, q }
    }

    #[inline]
    pub fn add_assign(&mut self, o: &CoriolisBlock) {
        self.a += o.a;
        self.q += o.q;
    }

    /// `B x` for `x = [linear; angular]`.
    #[inline]
    pub fn mul(&self, x: &Vector6<f64>) -> Vector6<f64> {
        let xa = Vector3::new(x[3], x[4], x[5]);
        let top = -self.a.cross(&xa);
        let bottom = self.q * xa;
        Vector6::new(top.x, top.y, top.z, bottom.x, bottom.y, bottom.z)
    }

    /// `Bᵀ x`.
    #[inline]
    pub fn tr_mul(&self, x: &Vector6<f64>) -> Vector6<f64> {
        let xl = Vector3::new(x[0], x[1], x[2]);
        let xa = Vector3::new(x[3], x[4], x[5]);
        let bottom = self.a.cross(&xl) + self.q.tr_mul(&xa);
        Vector6::new(0.0, 0.0, 0.0, bottom.x, bottom.y, bottom.z)
    }
}

/// `[ω]× A` as the cross products of `ω` with `A`'s columns.
#[inline]
fn skew_times(w: &Vector3<f64>, a: &Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::from_columns(&[
        w.cross(&a.column(0).into_owned()),
        w.cross(&a.column(1).into_owned()),
        w.cross(&a.column(2).into_owned()),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Matrix of `m ↦ v ×ₘ m` (`[linear; angular]`).
    fn motion_cross_matrix(v: &Motion) -> Matrix6<f64> {
        let w = skew(&v.angular);
        let l = skew(&v.linear);
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
        x.fixed_view_mut::<3, 3>(0, 3).copy_from(&l);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&w);
        x
    }

    /// Matrix of `f ↦ v ×* f`: the dual of the motion cross product, `−(v×ₘ)ᵀ`.
    fn force_cross_matrix(v: &Motion) -> Matrix6<f64> {
        -motion_cross_matrix(v).transpose()
    }

    /// Matrix of `m ↦ m ×* f` (the "×̄" operator of Echeandia & Wensing).
    fn force_bar_matrix(f: &Force) -> Matrix6<f64> {
        let fl = skew(&f.linear);
        let fa = skew(&f.angular);
        let mut x = Matrix6::zeros();
        x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-fl));
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-fl));
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-fa));
        x
    }

    #[test]
    fn the_matrix_written_in_place_is_the_returned_one_bit_for_bit() {
        let body = Inertia {
            mass: 2.3,
            com: Vector3::new(0.11, 0.0, -0.23),
            rot_inertia: Matrix3::new(0.05, 0.004, -0.006, 0.004, 0.07, 0.003, -0.006, 0.003, 0.04),
        };
        let x = Se3 {
            rotation: nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner(),
            translation: Vector3::new(0.4, 0.0, -0.3),
        };
        for y in [
            OriginInertia::from_body(&body, &x),
            OriginInertia::from_body(&body, &Se3::identity()),
            OriginInertia::zero(),
        ] {
            let mut w = Matrix6::from_element(f64::NAN);
            y.write_matrix(&mut w);
            let bits = |m: &Matrix6<f64>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&w), bits(&y.to_matrix()));
        }
    }

    #[test]
    fn the_commutator_by_cross_products_is_the_two_products_exactly() {
        let body = Inertia {
            mass: 1.7,
            com: Vector3::new(-0.13, 0.29, 0.07),
            rot_inertia: Matrix3::new(
                0.031, -0.002, 0.005, -0.002, 0.052, 0.0011, 0.005, 0.0011, 0.027,
            ),
        };
        let x = Se3 {
            rotation: nalgebra::Rotation3::from_euler_angles(-1.2, 0.4, 2.9).into_inner(),
            translation: Vector3::new(-0.2, 0.35, 0.6),
        };
        let y = OriginInertia::from_body(&body, &x);
        for w in [
            Vector3::new(0.3, -1.2, 0.8),
            Vector3::new(-2.5, 0.01, 7.3),
            Vector3::new(0.0, 1.0, -0.5),
        ] {
            let ws = skew(&w);
            let two = ws * y.io - y.io * ws;
            let wi = skew_times(&w, &y.io);
            let one = wi + wi.transpose();
            // Equal as numbers (a zero's sign may differ: `==` treats ±0 alike).
            for (a, b) in one.iter().zip(two.iter()) {
                assert!(a == b, "{a:e} against {b:e}");
            }
        }
    }

    #[test]
    fn the_coriolis_block_is_the_dense_formula() {
        // A body off the origin, rotated, with a generic spatial velocity and test vector.
        let body = Inertia {
            mass: 2.3,
            com: Vector3::new(0.11, -0.07, 0.23),
            rot_inertia: Matrix3::new(0.05, 0.004, -0.006, 0.004, 0.07, 0.003, -0.006, 0.003, 0.04),
        };
        let x = Se3 {
            rotation: nalgebra::Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner(),
            translation: Vector3::new(0.4, 0.2, -0.3),
        };
        let y = OriginInertia::from_body(&body, &x);
        let v = Motion::new(Vector3::new(0.3, -1.2, 0.8), Vector3::new(-0.9, 0.4, 1.7));
        let i6 = y.to_matrix();
        let iv = y.mul(&v);
        let dense = (force_cross_matrix(&v) * i6 - i6 * motion_cross_matrix(&v)
            + force_bar_matrix(&iv))
            * 0.5;
        let b = CoriolisBlock::new(&y, &v);
        let t = Vector6::new(0.7, -0.2, 0.5, 1.3, -0.8, 0.1);
        let scale = dense.norm() * t.norm();
        assert!((b.mul(&t) - dense * t).norm() <= 1e-14 * scale);
        assert!((b.tr_mul(&t) - dense.transpose() * t).norm() <= 1e-14 * scale);
    }
}

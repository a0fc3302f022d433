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
        Self::from_body_principal(b, x, false)
    }

    /// [`Self::from_body`] for a body known to lie along its principal axes when
    /// `principal` ([`rac_kinematics::Model::principal_axes`]): `R I` is then `R`'s columns
    /// scaled, without the products with the zero off-diagonal entries, which only ever
    /// added `±0` — the same numbers, an exact zero's sign aside.
    #[inline]
    pub fn from_body_principal(b: &Inertia, x: &Se3, principal: bool) -> Self {
        let c = x.transform_point(&b.com);
        let r = &x.rotation;
        let m = b.mass;
        // R I Rᵀ by columns, four lanes (three used): A = R I, then W = A Rᵀ.
        let col = |k: usize| f64x4::from([r[(0, k)], r[(1, k)], r[(2, k)], 0.0]);
        let (r0, r1, r2) = (col(0), col(1), col(2));
        let ic = &b.rot_inertia;
        let [a0, a1, a2] = rotated_columns([r0, r1, r2], ic, principal);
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

/// The columns of `R I` from `R`'s columns `r` (four lanes, three used): with `principal`
/// (`I`'s off-diagonal entries zero), `R`'s columns scaled, which is every entry of the
/// product but for the `±0` that the zeros' products add; otherwise the product, column `l`
/// as `(r₀ I₀ₗ + r₁ I₁ₗ) + r₂ I₂ₗ`.
#[inline(always)]
fn rotated_columns(r: [f64x4; 3], i: &Matrix3<f64>, principal: bool) -> [f64x4; 3] {
    let [r0, r1, r2] = r;
    if principal {
        [
            r0 * f64x4::splat(i[(0, 0)]),
            r1 * f64x4::splat(i[(1, 1)]),
            r2 * f64x4::splat(i[(2, 2)]),
        ]
    } else {
        std::array::from_fn(|l| {
            r0 * f64x4::splat(i[(0, l)])
                + r1 * f64x4::splat(i[(1, l)])
                + r2 * f64x4::splat(i[(2, l)])
        })
    }
}

/// A 6-vector `[l; ω]` in the lanes a cross product with [`Lanes`]' first moment takes: `l`,
/// both halves in the cyclic orders `[y, z, x]` and `[z, x, y]`, and `ω`'s entries.
struct Cyclic {
    l: f64x4,
    l_yzx: f64x4,
    l_zxy: f64x4,
    w_yzx: f64x4,
    w_zxy: f64x4,
    w: [f64; 3],
}

impl Cyclic {
    #[inline(always)]
    fn of(v: &Vector6<f64>) -> Self {
        let (l0, l1, l2, w0, w1, w2) = (v[0], v[1], v[2], v[3], v[4], v[5]);
        Self {
            l: f64x4::from([l0, l1, l2, 0.0]),
            l_yzx: f64x4::from([l1, l2, l0, 0.0]),
            l_zxy: f64x4::from([l2, l0, l1, 0.0]),
            w_yzx: f64x4::from([w1, w2, w0, 0.0]),
            w_zxy: f64x4::from([w2, w0, w1, 0.0]),
            w: [w0, w1, w2],
        }
    }
}

/// An [`OriginInertia`] in four-lane vectors for CRBA's composite pass and the Coriolis sweep: the first moment in the
/// two cyclic orders a cross product takes (`[h_y, h_z, h_x]` and `[h_z, h_x, h_y]`) and the
/// rotational inertia by columns, the fourth lane zero. The sum of two is the fields' sums
/// lane by lane, and [`Lanes::mul_vector`] computes each entry of `I ψ` by the scalar
/// formula the pass used before, lane by lane (the same products, fused the same way when
/// the target has FMA, as `x86-64-v3` does): the same numbers with fewer instructions, and
/// the composite carried from joint to joint stays in registers instead of spilling.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Lanes {
    m: f64,
    h_yzx: f64x4,
    h_zxy: f64x4,
    cols: [f64x4; 3],
}

impl Lanes {
    #[inline(always)]
    pub fn zero() -> Self {
        Self {
            m: 0.0,
            h_yzx: f64x4::ZERO,
            h_zxy: f64x4::ZERO,
            cols: [f64x4::ZERO; 3],
        }
    }

    #[inline(always)]
    pub fn from(y: &OriginInertia) -> Self {
        let (h, io) = (&y.h, &y.io);
        let col = |k: usize| f64x4::from([io[(0, k)], io[(1, k)], io[(2, k)], 0.0]);
        Self {
            m: y.m,
            h_yzx: f64x4::from([h.y, h.z, h.x, 0.0]),
            h_zxy: f64x4::from([h.z, h.x, h.y, 0.0]),
            cols: [col(0), col(1), col(2)],
        }
    }

    /// `self + o`, field by field.
    #[inline(always)]
    pub fn plus(&self, o: &Lanes) -> Lanes {
        Lanes {
            m: self.m + o.m,
            h_yzx: self.h_yzx + o.h_yzx,
            h_zxy: self.h_zxy + o.h_zxy,
            cols: [
                self.cols[0] + o.cols[0],
                self.cols[1] + o.cols[1],
                self.cols[2] + o.cols[2],
            ],
        }
    }

    /// `I ψ` for a motion axis `ψ = [linear; angular]`, as a force `[m l − h × ω; h × l + I_o ω]`.
    #[inline(always)]
    pub fn mul_vector(&self, psi: &Vector6<f64>) -> Vector6<f64> {
        let Cyclic {
            l,
            l_yzx,
            l_zxy,
            w_yzx,
            w_zxy,
            w: [w0, w1, w2],
        } = Cyclic::of(psi);
        // m l − h × ω, lane r: m l_r − (h_{r+1} ω_{r+2} − h_{r+2} ω_{r+1}), fused as there.
        let lin = f64x4::splat(self.m) * l - self.h_yzx.mul_add(w_zxy, -(self.h_zxy * w_yzx));
        // h × l + I_o ω, lane r: (h_{r+1} l_{r+2} − h_{r+2} l_{r+1}) + (I_r0 ω0 + (I_r1 ω1 + I_r2 ω2)).
        let [c0, c1, c2] = self.cols;
        let iw = c0 * f64x4::splat(w0) + c1.mul_add(f64x4::splat(w1), c2 * f64x4::splat(w2));
        let ang = self.h_yzx.mul_add(l_zxy, -(self.h_zxy * l_yzx)) + iw;
        let (a, b) = (lin.to_array(), ang.to_array());
        Vector6::new(a[0], a[1], a[2], b[0], b[1], b[2])
    }

    /// [`OriginInertia::mul`] (`I v` for a motion `v`, as a force `[m l − h × ω; h × l + I_o
    /// ω]`) lane by lane, with nalgebra's operations in nalgebra's order: the cross products
    /// as `a_y b_z − a_z b_y` (cyclic), `I_o ω` as `(c₀ω₀ + c₁ω₁) + c₂ω₂`, nothing fused. The
    /// same numbers.
    #[inline(always)]
    pub fn mul_motion(&self, v: &Vector6<f64>) -> Vector6<f64> {
        let Cyclic {
            l,
            l_yzx,
            l_zxy,
            w_yzx,
            w_zxy,
            w: [w0, w1, w2],
        } = Cyclic::of(v);
        let lin = l * f64x4::splat(self.m) - (self.h_yzx * w_zxy - self.h_zxy * w_yzx);
        let [c0, c1, c2] = self.cols;
        let iw = (c0 * f64x4::splat(w0) + c1 * f64x4::splat(w1)) + c2 * f64x4::splat(w2);
        let ang = (self.h_yzx * l_zxy - self.h_zxy * l_yzx) + iw;
        let (a, b) = (lin.to_array(), ang.to_array());
        Vector6::new(a[0], a[1], a[2], b[0], b[1], b[2])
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
    use nalgebra::Rotation3;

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
    fn a_principal_body_rotates_as_the_full_product_does() {
        // Rotations with negative entries and with exact zeros (where the products with the
        // zeros could change a sign), and a body off its joint.
        let rotations = [
            Rotation3::from_euler_angles(0.3, -1.1, 2.4),
            Rotation3::from_euler_angles(std::f64::consts::FRAC_PI_2, 0.0, -0.7),
            Rotation3::identity(),
        ];
        let body = Inertia {
            mass: 2.5,
            com: Vector3::new(0.01, -0.2, 0.05),
            rot_inertia: Matrix3::from_diagonal(&Vector3::new(0.0507, 0.0726, 0.0325)),
        };
        assert!(body.is_principal());
        for rot in rotations {
            let r = rot.matrix();
            let col = |k: usize| f64x4::from([r[(0, k)], r[(1, k)], r[(2, k)], 0.0]);
            let cols = [col(0), col(1), col(2)];
            let fast = rotated_columns(cols, &body.rot_inertia, true);
            let full = rotated_columns(cols, &body.rot_inertia, false);
            for (a, b) in fast.iter().zip(&full) {
                // Equal as numbers (an exact zero may differ in its sign only).
                assert_eq!(a.to_array(), b.to_array());
            }
            let x = Se3 {
                rotation: *r,
                translation: Vector3::new(0.3, 0.1, -0.4),
            };
            let (y, general) = (
                OriginInertia::from_body_principal(&body, &x, true),
                OriginInertia::from_body(&body, &x),
            );
            assert_eq!((y.m, y.h, y.io), (general.m, general.h, general.io));
            let c = x.transform_point(&body.com);
            let expected = r * body.rot_inertia * r.transpose()
                + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * body.mass;
            assert!(
                (y.io - expected).amax() < 1e-15,
                "{}",
                (y.io - expected).amax()
            );
        }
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

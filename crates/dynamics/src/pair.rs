//! Two 3-vectors side by side in two-lane registers, for the passes that apply the same
//! transform or inertia to a body's velocity and its acceleration (RNEA's forward pass).
//!
//! Lane 0 holds one vector, lane 1 the other; every operation is the scalar one lane by lane,
//! in the same order as nalgebra's (`R v` as `(R₀₀ v₀ + R₀₁ v₁) + R₀₂ v₂`, the cross product's
//! two products subtracted), so each lane's result is the scalar code's bit for bit: the pair
//! halves the instructions, not the precision.

use nalgebra::{Matrix3, Vector3};
use wide::f64x2;

/// Two 3-vectors, coordinate by coordinate: `x = [a.x, b.x]` and so on.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pair3 {
    pub x: f64x2,
    pub y: f64x2,
    pub z: f64x2,
}

impl Pair3 {
    /// `a` in lane 0, `b` in lane 1.
    #[inline(always)]
    pub fn new(a: &Vector3<f64>, b: &Vector3<f64>) -> Self {
        Self {
            x: f64x2::from([a.x, b.x]),
            y: f64x2::from([a.y, b.y]),
            z: f64x2::from([a.z, b.z]),
        }
    }

    /// The vector in lane `k` (0 or 1).
    #[inline(always)]
    pub fn lane(&self, k: usize) -> Vector3<f64> {
        Vector3::new(
            self.x.to_array()[k],
            self.y.to_array()[k],
            self.z.to_array()[k],
        )
    }

    #[inline(always)]
    pub fn add(&self, o: &Pair3) -> Pair3 {
        Pair3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }

    #[inline(always)]
    pub fn sub(&self, o: &Pair3) -> Pair3 {
        Pair3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }

    #[inline(always)]
    pub fn scale(&self, s: f64) -> Pair3 {
        let s = f64x2::splat(s);
        Pair3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    /// `p × self` lane by lane, for a vector `p` common to both lanes.
    #[inline(always)]
    pub fn crossed_by(&self, p: &Vector3<f64>) -> Pair3 {
        let (px, py, pz) = (f64x2::splat(p.x), f64x2::splat(p.y), f64x2::splat(p.z));
        Pair3 {
            x: py * self.z - pz * self.y,
            y: pz * self.x - px * self.z,
            z: px * self.y - py * self.x,
        }
    }

    /// `m self` lane by lane.
    #[inline(always)]
    pub fn mul_by(&self, m: &Matrix3<f64>) -> Pair3 {
        let e = |r: usize, c: usize| f64x2::splat(m[(r, c)]);
        Pair3 {
            x: e(0, 0) * self.x + e(0, 1) * self.y + e(0, 2) * self.z,
            y: e(1, 0) * self.x + e(1, 1) * self.y + e(1, 2) * self.z,
            z: e(2, 0) * self.x + e(2, 1) * self.y + e(2, 2) * self.z,
        }
    }

    /// `mᵀ self` lane by lane.
    #[inline(always)]
    pub fn tr_mul_by(&self, m: &Matrix3<f64>) -> Pair3 {
        let e = |r: usize, c: usize| f64x2::splat(m[(r, c)]);
        Pair3 {
            x: e(0, 0) * self.x + e(1, 0) * self.y + e(2, 0) * self.z,
            y: e(0, 1) * self.x + e(1, 1) * self.y + e(2, 1) * self.z,
            z: e(0, 2) * self.x + e(1, 2) * self.y + e(2, 2) * self.z,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(v: &Vector3<f64>) -> [u64; 3] {
        [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
    }

    #[test]
    fn each_lane_is_the_scalar_operation_bit_for_bit() {
        let a = Vector3::new(0.3127, -1.2191, 0.8043);
        let b = Vector3::new(-2.71, 0.0917, 1.6181);
        let p = Vector3::new(0.089_159, -0.134_2, 0.425);
        let m = Matrix3::new(
            0.36, -0.48, 0.8, 0.8, 0.6, 0.0, -0.48, 0.64, 0.6, //
        );
        let pair = Pair3::new(&a, &b);
        for (k, u) in [a, b].iter().enumerate() {
            assert_eq!(bits(&pair.lane(k)), bits(u));
            assert_eq!(bits(&pair.crossed_by(&p).lane(k)), bits(&p.cross(u)));
            assert_eq!(bits(&pair.mul_by(&m).lane(k)), bits(&(m * u)));
            assert_eq!(
                bits(&pair.tr_mul_by(&m).lane(k)),
                bits(&(m.transpose() * u))
            );
            assert_eq!(bits(&pair.scale(2.3).lane(k)), bits(&(u * 2.3)));
            let other = Pair3::new(&b, &a);
            let o = other.lane(k);
            assert_eq!(bits(&pair.add(&other).lane(k)), bits(&(u + o)));
            assert_eq!(bits(&pair.sub(&other).lane(k)), bits(&(u - o)));
        }
    }
}

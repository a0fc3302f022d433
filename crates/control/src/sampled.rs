//! The sampled loop of one decoupled task axis: what a control period, a zero-order hold, a
//! computation delay and the velocity estimate's filter do to the stability of a linear
//! feedback law, computed exactly (`docs/paper.md`, "The sampled loop").
//!
//! The axis is a unit mass `ẍ = u` (the law's model compensation and inertia shaping reduce
//! every task axis to this inside the boundary layer). At tick `k` the controller samples
//! the position `x_k`, estimates the velocity `v̂_k` and computes `u = −k_v v̂ − k_p x`,
//! which the hold applies over `[(k+d)T, (k+d+1)T)`, `d` ticks later. The loop is a linear
//! recurrence on a small state; it is stable exactly when every eigenvalue of its transition
//! matrix lies inside the unit circle.
//!
//! ```
//! use rac_control::sampled::{SampledLoop, VelocityEstimate};
//!
//! // 1 ms, velocity from encoder differences low-passed at 100 Hz (rac-sim's sensors).
//! let l = SampledLoop::new(1e-3, VelocityEstimate::Filtered { cutoff_hz: 100.0 }, 0)?;
//! // The robust adaptive law's loop with Λ_g = ω/2: stable up to about ω = 680 1/s.
//! let limit = l.rate_limit(0.5, true)?;
//! assert!(limit > 600.0 && limit < 760.0);
//! assert!(l.spectral_radius(1.5 * 0.5 * limit, 0.5 * 0.25 * limit * limit) < 1.0);
//! # Ok::<(), rac_control::Error>(())
//! ```

use nalgebra::DMatrix;

use crate::error::Error;

/// How the controller gets the velocity it feeds back.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VelocityEstimate {
    /// The true velocity at the sampling instant (an ideal sensor).
    Exact,
    /// The backward difference of the sampled positions over one period, then a first-order
    /// low-pass with cut-off `cutoff_hz`, discretised with its exact pole
    /// `a = exp(−2π f_c T)` (rac-sim's velocity estimate). An infinite cut-off is the bare
    /// difference.
    Filtered {
        /// Cut-off of the low-pass (Hz), > 0.
        cutoff_hz: f64,
    },
}

/// One task axis under sampled feedback.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampledLoop {
    period: f64,
    velocity: VelocityEstimate,
    delay: usize,
}

/// Longest computation delay the analysis takes (ticks).
pub const MAX_DELAY_TICKS: usize = 8;

impl SampledLoop {
    /// A loop with control period `period` (s), velocity estimate `velocity` and a
    /// computation delay of `delay_ticks` whole periods between the sample and the instant
    /// the torque takes effect (0: it takes effect at once, as in rac-sim).
    pub fn new(period: f64, velocity: VelocityEstimate, delay_ticks: usize) -> Result<Self, Error> {
        if !(period.is_finite() && period > 0.0) {
            return Err(Error::Config(format!(
                "the control period must be positive, got {period} s"
            )));
        }
        if let VelocityEstimate::Filtered { cutoff_hz } = velocity
            && (cutoff_hz.is_nan() || cutoff_hz <= 0.0)
        {
            return Err(Error::Config(format!(
                "the velocity filter's cut-off must be positive, got {cutoff_hz} Hz"
            )));
        }
        if delay_ticks > MAX_DELAY_TICKS {
            return Err(Error::Config(format!(
                "a computation delay of {delay_ticks} ticks is beyond the analysis' {MAX_DELAY_TICKS}"
            )));
        }
        Ok(Self {
            period,
            velocity,
            delay: delay_ticks,
        })
    }

    /// The control period (s).
    pub fn period(&self) -> f64 {
        self.period
    }

    /// The transition matrix of the loop `u = −k_v v̂ − k_p x` on the unit mass. State:
    /// `[x_k, v_k, x_{k−1}, v̂_{k−1}, u_{k−1}, …, u_{k−d}]` (with an exact velocity the
    /// filter's two entries stay zero).
    pub fn transition(&self, kv: f64, kp: f64) -> DMatrix<f64> {
        let t = self.period;
        let n = 4 + self.delay;
        let unit = |i: usize| {
            let mut r = vec![0.0; n];
            r[i] = 1.0;
            r
        };
        // The velocity estimate at tick k as a row over the state at tick k.
        let vhat = match self.velocity {
            VelocityEstimate::Exact => unit(1),
            VelocityEstimate::Filtered { cutoff_hz } => {
                let a = (-2.0 * std::f64::consts::PI * cutoff_hz * t).exp();
                let mut r = vec![0.0; n];
                r[3] = a;
                r[0] += (1.0 - a) / t;
                r[2] -= (1.0 - a) / t;
                r
            }
        };
        let mut u: Vec<f64> = vhat.iter().map(|x| -kv * x).collect();
        u[0] -= kp;
        // The input the hold applies over this period.
        let applied = if self.delay == 0 {
            u.clone()
        } else {
            unit(4 + self.delay - 1)
        };
        let (x, v) = (unit(0), unit(1));
        let mut m = DMatrix::zeros(n, n);
        for c in 0..n {
            m[(0, c)] = x[c] + t * v[c] + 0.5 * t * t * applied[c];
            m[(1, c)] = v[c] + t * applied[c];
            m[(2, c)] = x[c];
            m[(3, c)] = match self.velocity {
                VelocityEstimate::Exact => 0.0,
                VelocityEstimate::Filtered { .. } => vhat[c],
            };
        }
        if self.delay > 0 {
            for c in 0..n {
                m[(4, c)] = u[c];
            }
            for i in 1..self.delay {
                m[(4 + i, 4 + i - 1)] = 1.0;
            }
        }
        m
    }

    /// The largest eigenvalue modulus of [`SampledLoop::transition`]: below 1 exactly when
    /// the loop is stable; the error then shrinks by about this factor per tick.
    /// NaN when a gain or an eigenvalue is not finite (then [`SampledLoop::is_stable`] is
    /// false): `f64::max` would otherwise drop a NaN and report a stable loop.
    pub fn spectral_radius(&self, kv: f64, kp: f64) -> f64 {
        if !(kv.is_finite() && kp.is_finite()) {
            return f64::NAN;
        }
        let m = self.transition(kv, kp);
        m.complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, |a: f64, b| {
                if a.is_nan() || b.is_nan() {
                    f64::NAN
                } else {
                    a.max(b)
                }
            })
    }

    /// Whether `u = −k_v v̂ − k_p x` is stable.
    pub fn is_stable(&self, kv: f64, kp: f64) -> bool {
        self.spectral_radius(kv, kp) < 1.0
    }

    /// The gains of the design family at loop rate ω: `k_p = r ω²` and `k_v = ω` (PD: `F =
    /// K s`, `K = ω Λ̂`, `Λ_g = r ω`) or, with `compensated`, `k_v = (1 + r) ω` (the robust
    /// adaptive law, whose model term `Λ̂ Λ_g ė` adds `Λ_g` to the velocity gain).
    pub fn gains(omega: f64, ratio: f64, compensated: bool) -> (f64, f64) {
        let kv = if compensated {
            omega * (1.0 + ratio)
        } else {
            omega
        };
        (kv, ratio * omega * omega)
    }

    /// The largest loop rate ω (1/s) below which the design family of
    /// [`SampledLoop::gains`] with `Λ_g = ratio·ω` is stable: the first loss of stability
    /// going up from ω = 0, located to 1e-6 relative by bisection.
    pub fn rate_limit(&self, ratio: f64, compensated: bool) -> Result<f64, Error> {
        if !(ratio.is_finite() && ratio > 0.0) {
            return Err(Error::Config(format!(
                "the convergence ratio Λ_g/ω must be positive, got {ratio}"
            )));
        }
        let stable = |w: f64| {
            let (kv, kp) = Self::gains(w, ratio, compensated);
            self.is_stable(kv, kp)
        };
        // Any loop of this family is unstable beyond ωT = 4 (ZOH alone: k_v T < 2).
        let top = 4.0 / self.period;
        let steps = 400;
        let mut lo = 0.0;
        let mut hi = None;
        for i in 1..=steps {
            let w = top * i as f64 / steps as f64;
            if stable(w) {
                lo = w;
            } else {
                hi = Some(w);
                break;
            }
        }
        let Some(mut hi) = hi else {
            return Err(Error::Config(format!(
                "no stability limit found below ωT = 4 at T = {} s",
                self.period
            )));
        };
        if lo == 0.0 {
            return Err(Error::Config(format!(
                "the loop is unstable at every rate at T = {} s",
                self.period
            )));
        }
        while hi - lo > 1e-6 * hi {
            let mid = 0.5 * (lo + hi);
            if stable(mid) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(lo)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Jury's test for `z² + c1 z + c0`: both roots inside the unit circle.
    fn jury(c1: f64, c0: f64) -> bool {
        c0.abs() < 1.0 && c1.abs() < 1.0 + c0
    }

    #[test]
    fn exact_velocity_matches_the_closed_form() {
        // ZOH on a unit mass with u = −kv v − kp x: characteristic polynomial
        // z² − (2 − kv T − kp T²/2) z + (1 − kv T + kp T²/2).
        let t = 1e-3;
        let l = SampledLoop::new(t, VelocityEstimate::Exact, 0).expect("test input");
        let mut disagreements = 0;
        for i in 0..60 {
            for j in 0..60 {
                let kv = i as f64 * 0.05 / t;
                let kp = j as f64 * 0.1 / (t * t);
                let c1 = -(2.0 - kv * t - 0.5 * kp * t * t);
                let c0 = 1.0 - kv * t + 0.5 * kp * t * t;
                // Skip the boundary itself, where rounding decides.
                let r = l.spectral_radius(kv, kp);
                if (r - 1.0).abs() < 1e-9 {
                    continue;
                }
                if (r < 1.0) != jury(c1, c0) {
                    disagreements += 1;
                }
            }
        }
        assert_eq!(disagreements, 0);
    }

    #[test]
    fn one_tick_delay_halves_the_velocity_loop_limit() {
        // Velocity loop alone (kp → 0): v_{k+1} = v_k − kv T v_{k−d}. d = 0: kv T < 2;
        // d = 1: z² − z + kv T, stable for kv T < 1.
        let t = 2e-3;
        let kp = 1e-9;
        for (d, limit) in [(0usize, 2.0), (1, 1.0)] {
            let l = SampledLoop::new(t, VelocityEstimate::Exact, d).expect("test input");
            assert!(l.is_stable(0.98 * limit / t, kp), "d = {d} below the limit");
            assert!(
                !l.is_stable(1.02 * limit / t, kp),
                "d = {d} above the limit"
            );
        }
    }

    #[test]
    fn the_filter_and_the_model_term_lower_the_limit() {
        let t = 1e-3;
        let exact = SampledLoop::new(t, VelocityEstimate::Exact, 0).expect("test input");
        let filt = SampledLoop::new(t, VelocityEstimate::Filtered { cutoff_hz: 100.0 }, 0)
            .expect("test input");
        let late = SampledLoop::new(t, VelocityEstimate::Filtered { cutoff_hz: 100.0 }, 1)
            .expect("test input");
        let a = exact.rate_limit(0.5, true).expect("test input");
        let b = filt.rate_limit(0.5, true).expect("test input");
        let c = late.rate_limit(0.5, true).expect("test input");
        let pd = filt.rate_limit(0.5, false).expect("test input");
        assert!(a > b && b > c, "{a} {b} {c}");
        assert!(
            pd > b,
            "the model term's velocity gain costs margin: {pd} vs {b}"
        );
        // The limit is a boundary: stable just below, unstable just above.
        let (kv, kp) = SampledLoop::gains(0.999 * b, 0.5, true);
        assert!(filt.is_stable(kv, kp));
        let (kv, kp) = SampledLoop::gains(1.001 * b, 0.5, true);
        assert!(!filt.is_stable(kv, kp));
    }

    #[test]
    fn the_recurrence_decays_or_grows_as_the_radius_says() {
        // Iterate the loop itself from a unit error on either side of the limit.
        let t = 7.1e-3;
        let l = SampledLoop::new(t, VelocityEstimate::Filtered { cutoff_hz: 100.0 }, 0)
            .expect("test input");
        let w = l.rate_limit(0.5, true).expect("test input");
        for (scale, grows) in [(0.9, false), (1.1, true)] {
            let (kv, kp) = SampledLoop::gains(scale * w, 0.5, true);
            let m = l.transition(kv, kp);
            let mut x = nalgebra::DVector::zeros(m.nrows());
            x[0] = 1.0;
            x[2] = 1.0;
            for _ in 0..3000 {
                x = &m * &x;
            }
            assert_eq!(x[0].abs() > 1.0, grows, "ω = {} ω_lim: x = {}", scale, x[0]);
        }
    }

    #[test]
    fn half_the_loop_rate_as_convergence_rate_is_near_the_stiffest_loop() {
        // The static stiffness of the error loop at the design rate ω = ω_lim/2 is
        // k_p = r ω²; over r in [0.1, 1] it is largest near r = 1 and r = 1/2 is within
        // 10 % of that, far above r = 0.1 or 0.2 (the former design's 1/5).
        for t in [1e-3, 3.5e-3, 7.1e-3] {
            let l = SampledLoop::new(t, VelocityEstimate::Filtered { cutoff_hz: 100.0 }, 0)
                .expect("test input");
            let stiffness = |r: f64| {
                let w = l.rate_limit(r, true).expect("test input") / 2.0;
                r * w * w
            };
            let best = (1..=10)
                .map(|i| stiffness(0.1 * i as f64))
                .fold(0.0, f64::max);
            assert!(stiffness(0.5) >= 0.9 * best, "T = {t}");
            assert!(stiffness(0.2) < 0.9 * stiffness(0.5), "T = {t}");
        }
    }

    #[test]
    fn a_non_finite_gain_is_never_called_stable() {
        let l = SampledLoop::new(1e-3, VelocityEstimate::Exact, 0).expect("test input");
        for (kv, kp) in [
            (f64::NAN, 1.0),
            (1.0, f64::INFINITY),
            (f64::NEG_INFINITY, 0.0),
        ] {
            assert!(l.spectral_radius(kv, kp).is_nan());
            assert!(!l.is_stable(kv, kp));
        }
    }

    #[test]
    fn bad_settings_are_refused() {
        assert!(SampledLoop::new(0.0, VelocityEstimate::Exact, 0).is_err());
        assert!(
            SampledLoop::new(
                1e-3,
                VelocityEstimate::Filtered {
                    cutoff_hz: f64::NAN
                },
                0
            )
            .is_err()
        );
        assert!(SampledLoop::new(1e-3, VelocityEstimate::Exact, 99).is_err());
        let l = SampledLoop::new(1e-3, VelocityEstimate::Exact, 0).expect("test input");
        assert!(l.rate_limit(0.0, true).is_err());
    }
}

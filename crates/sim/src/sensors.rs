//! What the controller sees: quantised encoders, a velocity estimate from them, noisy joint
//! torques and a noisy load cell — all seeded.
//!
//! Encoder: `q_m = res · round(q / res)`, `res = 2π / counts` (default 2²² counts per joint
//! revolution: the RV-4F has 22-bit absolute motor encoders behind reducers of about 1:80,
//! so this is still some 80 times coarser than the real arm).
//! Velocity: the backward difference of `q_m` over the control period, low-passed at
//! `velocity_cutoff_hz` (first order, exact ZOH pole). Torque: `τ + N(0, σ_τ²)`. Load cell:
//! the contact wrench at the tool `+ N(0, σ_F²)` per component.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Sensor settings.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorConfig {
    /// Encoder counts per joint revolution (0 = no quantisation).
    pub counts_per_rev: f64,
    /// Cut-off of the velocity estimate's low-pass (Hz).
    pub velocity_cutoff_hz: f64,
    /// Joint-torque measurement noise σ (N·m).
    pub torque_noise: f64,
    /// Load-cell noise σ (N or N·m per component).
    pub force_noise: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        Self {
            counts_per_rev: 4_194_304.0,
            velocity_cutoff_hz: 100.0,
            torque_noise: 0.2,
            force_noise: 0.5,
        }
    }
}

impl SensorConfig {
    /// Perfect sensors: no quantisation, no noise, velocity passed through.
    pub fn ideal() -> Self {
        Self {
            counts_per_rev: 0.0,
            velocity_cutoff_hz: 0.0,
            torque_noise: 0.0,
            force_noise: 0.0,
        }
    }
}

/// The sensor state.
#[derive(Clone, Debug)]
pub struct Sensors {
    cfg: SensorConfig,
    rng: ChaCha8Rng,
    q_prev: Vec<f64>,
    v_f: Vec<f64>,
    started: bool,
    /// Measured positions of the last sample.
    pub q: Vec<f64>,
    /// Estimated velocities of the last sample.
    pub v: Vec<f64>,
    /// Measured torques of the last sample.
    pub tau: Vec<f64>,
}

impl Sensors {
    /// Sensors for `n` joints, seeded.
    pub fn new(n: usize, cfg: SensorConfig, seed: u64) -> Self {
        Self {
            cfg,
            rng: ChaCha8Rng::seed_from_u64(seed),
            q_prev: vec![0.0; n],
            v_f: vec![0.0; n],
            started: false,
            q: vec![0.0; n],
            v: vec![0.0; n],
            tau: vec![0.0; n],
        }
    }

    fn gauss(&mut self, sigma: f64) -> f64 {
        if sigma > 0.0 {
            Normal::new(0.0, sigma).map_or(0.0, |n| n.sample(&mut self.rng))
        } else {
            0.0
        }
    }

    /// Samples positions and estimates velocities (`v_true` is used only by ideal sensors).
    pub fn sample_motion(&mut self, q_true: &[f64], v_true: &[f64], period: f64) {
        let ideal_velocity = self.cfg.velocity_cutoff_hz <= 0.0;
        for i in 0..q_true.len() {
            let q = if self.cfg.counts_per_rev > 0.0 {
                let res = 2.0 * std::f64::consts::PI / self.cfg.counts_per_rev;
                res * (q_true[i] / res).round()
            } else {
                q_true[i]
            };
            if ideal_velocity {
                self.v[i] = v_true[i];
            } else {
                let raw = if self.started {
                    (q - self.q_prev[i]) / period
                } else {
                    0.0
                };
                let a = (-2.0 * std::f64::consts::PI * self.cfg.velocity_cutoff_hz * period).exp();
                self.v_f[i] = a * self.v_f[i] + (1.0 - a) * raw;
                self.v[i] = self.v_f[i];
            }
            self.q_prev[i] = q;
            self.q[i] = q;
        }
        self.started = true;
    }

    /// Measures the applied joint torques.
    pub fn sample_torque(&mut self, tau: &[f64]) {
        for i in 0..tau.len() {
            let noise = self.gauss(self.cfg.torque_noise);
            self.tau[i] = tau[i] + noise;
        }
    }

    /// A load-cell reading of `wrench`.
    pub fn sample_force(&mut self, wrench: &nalgebra::Vector6<f64>) -> nalgebra::Vector6<f64> {
        let s = self.cfg.force_noise;
        nalgebra::Vector6::from_fn(|k, _| wrench[k] + self.gauss(s))
    }
}

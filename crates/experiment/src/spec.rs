//! Experiment specifications: plain serde structs with defaults and named presets, so that a
//! row of a report is `run(&spec)` away, and the Monte Carlo sampler of the robustness study.

use nalgebra::{Matrix3, Vector3};
use rac_kinematics::Inertia;
use rac_sim::Perturbation;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::controllers::{Controller, Preset};

/// The collision time of the paper cycle (s), during the hold that starts at 4 s.
pub const T_HIT: f64 = 4.2;
/// The payload of the paper cycle (kg), unknown to the controller.
pub const PAYLOAD_KG: f64 = 2.0;
/// The paper cycle's duration (s).
pub const CYCLE_S: f64 = 12.0;

/// Errors of the controller's model against the true robot (drawn per body, seeded).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Uncertainty {
    /// Relative mass error σ_m.
    pub mass: f64,
    /// COM shift σ_c (m).
    pub com: f64,
    /// Relative inertia error σ_I.
    pub inertia: f64,
    /// Relative joint-friction error σ_f (viscous and Coulomb; ±30 % when absent).
    #[serde(default = "default_friction_error")]
    pub friction: f64,
}

fn default_friction_error() -> f64 {
    Perturbation::default().friction
}

impl Default for Uncertainty {
    /// Mass ±15 %, COM ±1 cm, inertia ±20 %, friction ±30 %
    /// (`rac_sim::Perturbation::default()`).
    fn default() -> Self {
        let p = Perturbation::default();
        Self {
            mass: p.mass,
            com: p.com,
            inertia: p.inertia,
            friction: p.friction,
        }
    }
}

impl From<Uncertainty> for Perturbation {
    fn from(u: Uncertainty) -> Self {
        Perturbation {
            mass: u.mass,
            com: u.com,
            inertia: u.inertia,
            friction: u.friction,
        }
    }
}

/// A second robot hitting the tool.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Collision {
    /// How far its gripper would reach into ours (m).
    pub overlap: f64,
    /// When (s).
    pub t_hit: f64,
}

/// One closed-loop run of the paper cycle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// The controller.
    pub controller: Controller,
    /// The gains the comparison's budget comes from.
    pub preset: Preset,
    /// Control period (s).
    pub period: f64,
    /// Seed of every random draw (model error, sensor noise).
    pub seed: u64,
    /// Payload mass (kg), unknown to the controller; 0: none.
    pub payload: f64,
    /// The controller model's error.
    pub uncertainty: Uncertainty,
    /// Sensor noise scale (1 = the defaults: 2^22 counts/rev, 0.2 N·m, 0.5 N).
    pub noise: f64,
    /// The second robot's hit, if any.
    pub collision: Option<Collision>,
    /// Duration (s), from the start of the cycle.
    pub duration: f64,
    /// Faults injected into the run (none by default).
    #[serde(default)]
    pub faults: Vec<rac_sim::Fault>,
    /// Gains below the preset's budget, for a gain search (none: the budget itself).
    #[serde(default)]
    pub tuning: Option<Tuning>,
    /// Clip the commanded torques at the joints' effort limits (the default, as a real drive
    /// does). Off: the plant gets whatever the law commands — a study of a law's sampled-loop
    /// stability without saturation, where an unstable design diverges (and the run says so).
    #[serde(default = "limits_on")]
    pub torque_limits: bool,
}

fn limits_on() -> bool {
    true
}

/// Gains of a derived preset below its budget: the loop rate a fraction of the budget's and
/// the convergence ratio `Λ_g/ω` chosen, every other derivation step as the preset's. The
/// equal-feedback budget stays the upper bound: a gain search (`rac.tune` in Python) explores
/// `loop_scale ≤ 1` only.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tuning {
    /// The loop rate as a fraction of the preset's, in (0, 1].
    pub loop_scale: f64,
    /// `Λ_g/ω`, in [0.05, 2].
    pub convergence_ratio: f64,
}

impl RunSpec {
    /// The paper cycle: suited gains, a 2 kg payload, the default model error and noise, a
    /// 1 cm collision at 4.2 s, the whole 12 s.
    pub fn paper_cycle(controller: Controller, period: f64, seed: u64) -> Self {
        Self {
            controller,
            preset: Preset::Suited,
            period,
            seed,
            payload: PAYLOAD_KG,
            uncertainty: Uncertainty::default(),
            noise: 1.0,
            collision: Some(Collision {
                overlap: 0.01,
                t_hit: T_HIT,
            }),
            duration: CYCLE_S,
            faults: Vec::new(),
            tuning: None,
            torque_limits: true,
        }
    }

    /// The same run for another controller (the comparison's other rows).
    pub fn with_controller(&self, controller: Controller) -> Self {
        Self {
            controller,
            ..self.clone()
        }
    }

    /// Checks the fields (finite, in range), naming the first one that is not.
    pub fn validate(&self) -> Result<(), crate::Error> {
        let bad = |what: &str, v: f64| crate::Error::Spec(format!("{what} = {v} is out of range"));
        if !(self.period.is_finite() && self.period > 0.0 && self.period <= 0.1) {
            return Err(bad("period (s, in (0, 0.1])", self.period));
        }
        if !(self.duration.is_finite() && self.duration > 0.0 && self.duration <= CYCLE_S) {
            return Err(bad("duration (s, in (0, 12])", self.duration));
        }
        if !(self.payload.is_finite()
            && (0.0..=crate::estimators::PAYLOAD_MASS_MAX).contains(&self.payload))
        {
            return Err(bad("payload (kg, in [0, 4])", self.payload));
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return Err(bad("noise", self.noise));
        }
        let u = self.uncertainty;
        for (what, v) in [
            ("uncertainty.mass", u.mass),
            ("uncertainty.com", u.com),
            ("uncertainty.inertia", u.inertia),
            ("uncertainty.friction", u.friction),
        ] {
            if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                return Err(bad(what, v));
            }
        }
        if let Some(t) = self.tuning {
            if !(t.loop_scale.is_finite() && t.loop_scale > 0.0 && t.loop_scale <= 1.0) {
                return Err(bad(
                    "tuning.loop_scale (in (0, 1]: the budget is the upper bound)",
                    t.loop_scale,
                ));
            }
            if !(t.convergence_ratio.is_finite() && (0.05..=2.0).contains(&t.convergence_ratio)) {
                return Err(bad(
                    "tuning.convergence_ratio (in [0.05, 2])",
                    t.convergence_ratio,
                ));
            }
            if self.preset == Preset::Table1 {
                return Err(crate::Error::Spec(
                    "tuning needs a derived preset, not Table 1's fixed gains".into(),
                ));
            }
        }
        if let Some(c) = self.collision
            && !(c.overlap.is_finite()
                && (0.0..=0.05).contains(&c.overlap)
                && c.t_hit.is_finite()
                && c.t_hit >= 0.6)
        {
            return Err(crate::Error::Spec(format!(
                "collision overlap {} m (in [0, 0.05]) at {} s (≥ 0.6 s)",
                c.overlap, c.t_hit
            )));
        }
        Ok(())
    }
}

/// The payload of the runs: a mass 5 cm below the tool point with a small inertia.
pub fn payload_inertia(mass: f64) -> Inertia {
    Inertia::new(
        mass,
        Vector3::new(0.0, 0.0, 0.05),
        Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.0)) * (2e-3 * mass / 2.0),
    )
}

/// What the Monte Carlo study draws, uniformly: model error up to `mass`/`com`/`inertia`
/// scaled by one spread in [0, 1], payload in `payload` kg, noise scale in `noise`, collision
/// overlap in `overlap` m at a time in `t_hit` s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MonteCarlo {
    /// Largest model error.
    pub uncertainty: Uncertainty,
    /// Payload range (kg).
    pub payload: (f64, f64),
    /// Noise scale range.
    pub noise: (f64, f64),
    /// Collision overlap range (m).
    pub overlap: (f64, f64),
    /// Collision time range (s).
    pub t_hit: (f64, f64),
    /// Duration of each run (s).
    pub duration: f64,
    /// Control period (s).
    pub period: f64,
}

impl Default for MonteCarlo {
    /// Mass ±30 %, COM ±2 cm, inertia ±40 %, friction ±60 %; payload 0–4 kg; noise ×0.5–2; overlap 0–2 cm at
    /// 3.5–5 s; 8 s of the cycle at 1 ms.
    fn default() -> Self {
        Self {
            uncertainty: Uncertainty {
                mass: 0.3,
                com: 0.02,
                inertia: 0.4,
                friction: 0.6,
            },
            payload: (0.0, 4.0),
            noise: (0.5, 2.0),
            overlap: (0.0, 0.02),
            t_hit: (3.5, 5.0),
            duration: 8.0,
            period: 1e-3,
        }
    }
}

impl MonteCarlo {
    /// `draws` seeded draws; each draw is run by every controller of `controllers` (suited
    /// gains), so the rows of one draw differ only in the controller.
    pub fn sample(&self, draws: usize, seed: u64, controllers: &[Controller]) -> Vec<RunSpec> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xB0B);
        let mut out = Vec::with_capacity(draws * controllers.len());
        for k in 0..draws {
            let spread: f64 = rng.random_range(0.0..=1.0);
            let uncertainty = Uncertainty {
                mass: self.uncertainty.mass * spread,
                com: self.uncertainty.com * spread,
                inertia: self.uncertainty.inertia * spread,
                friction: self.uncertainty.friction * spread,
            };
            let payload = rng.random_range(self.payload.0..=self.payload.1);
            let noise = rng.random_range(self.noise.0..=self.noise.1);
            let overlap = rng.random_range(self.overlap.0..=self.overlap.1);
            let t_hit = rng.random_range(self.t_hit.0..=self.t_hit.1);
            for &controller in controllers {
                out.push(RunSpec {
                    controller,
                    preset: Preset::Suited,
                    period: self.period,
                    seed: seed + 1000 + k as u64,
                    payload,
                    uncertainty,
                    noise,
                    collision: Some(Collision { overlap, t_hit }),
                    duration: self.duration,
                    faults: Vec::new(),
                    tuning: None,
                    torque_limits: true,
                });
            }
        }
        out
    }
}

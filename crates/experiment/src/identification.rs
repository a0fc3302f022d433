//! The identification experiment (Table 2's layout): the RV-4F follows a finite-Fourier
//! exciting trajectory under joint computed torque on a perturbed nominal model, carrying a
//! payload it is not told about, while the physical estimators (payload only, and every
//! body) run on the measured, noisy signals of the [`Simulation`].

use nalgebra::DVector;
use rac_dynamics::TaskSpaceConfig;
use rac_estimation::{PhysicalEstimator, relative_absolute_error};
use rac_sim::{
    EstimatorChoice, FourierTrajectory, PlantConfig, Scenario, SensorConfig, Simulation, Tracking,
    perturbed,
};
use serde::{Deserialize, Serialize};

use crate::robot::{PaperSetup, TOOL};
use crate::spec::{Uncertainty, payload_inertia};
use crate::{Error, estimators};

/// One identification test.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IdentificationSpec {
    /// Seed (model error of the nominal model, sensor noise).
    pub seed: u64,
    /// Duration (s); the RAE is scored over the second half.
    pub duration: f64,
    /// Sample period (s).
    pub period: f64,
    /// Payload mass (kg).
    pub payload: f64,
    /// Error of the nominal model the controller and the full estimator start from.
    pub uncertainty: Uncertainty,
    /// Period of the exciting trajectory (s).
    pub trajectory_period: f64,
    /// Harmonics of the exciting trajectory.
    pub harmonics: usize,
    /// Joint computed torque gains `(k_p 1/s², k_d 1/s)`.
    pub gains: (f64, f64),
}

impl IdentificationSpec {
    /// The default test: 32 s at 1 ms, 2 kg payload, 5 % / 3 mm / 5 % model error, a
    /// 4-harmonic 8 s trajectory with speeds up to half the joint limits, `k_p = 400`,
    /// `k_d = 40`.
    pub fn new(seed: u64) -> Self {
        Self {
            seed,
            duration: 32.0,
            period: 1e-3,
            payload: 2.0,
            uncertainty: Uncertainty {
                mass: 0.05,
                com: 0.003,
                inertia: 0.05,
            },
            trajectory_period: 8.0,
            harmonics: 4,
            gains: (400.0, 40.0),
        }
    }
}

/// The outcome of one identification test.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IdentificationResult {
    /// What was run.
    pub spec: IdentificationSpec,
    /// RAE per joint of the payload estimator's torque prediction (second half).
    pub rae_payload: Vec<f64>,
    /// RAE per joint of the full estimator's torque prediction (second half).
    pub rae_full: Vec<f64>,
    /// The payload mass estimate over time `(t s, kg)`, every 20 ticks.
    pub mass_history: Vec<(f64, f64)>,
    /// The final payload mass estimate (kg).
    pub mass_end: f64,
    /// Change of the mass estimate over the last 20 % of the test (kg).
    pub mass_drift: f64,
    /// Distance of the estimated payload COM from the true one (m).
    pub com_error: f64,
}

/// The exciting trajectory of the tests around the cycle's start pose.
pub fn exciting_trajectory(setup: &PaperSetup, spec: &IdentificationSpec) -> FourierTrajectory {
    let speed: Vec<f64> = setup
        .truth
        .joints()
        .iter()
        .map(|j| 0.5 * j.limits.velocity.min(8.0))
        .collect();
    let range = [1.0, 0.5, 0.5, 1.0, 0.7, 1.5];
    FourierTrajectory::exciting(
        &setup.cycle.q0,
        &range,
        &speed,
        spec.trajectory_period,
        spec.harmonics,
    )
}

/// Runs one test. The payload estimator is given the true robot (only the payload is
/// unknown); the full estimator starts from the perturbed nominal model.
pub fn identify(
    setup: &PaperSetup,
    spec: &IdentificationSpec,
) -> Result<IdentificationResult, Error> {
    if !(spec.duration.is_finite() && spec.duration > 0.0) {
        return Err(Error::Spec(format!("duration {} s", spec.duration)));
    }
    let truth = &setup.truth;
    let tcp = truth.frame_id(TOOL)?;
    let pl = payload_inertia(spec.payload);
    let nominal = perturbed(truth, &spec.uncertainty.into(), spec.seed)?;
    let sc = Scenario {
        truth: truth.clone(),
        tip: TOOL.into(),
        controller_model: nominal.clone(),
        tracking: Tracking::Joint {
            trajectory: exciting_trajectory(setup, spec),
            kp: spec.gains.0,
            kd: spec.gains.1,
        },
        task: TaskSpaceConfig::default(),
        torque_limits: true,
        estimator: EstimatorChoice::None,
        q0: setup.cycle.q0.clone(),
        payload: (spec.payload > 0.0).then_some((pl, 0.0, f64::INFINITY)),
        intruder: None,
        plant: PlantConfig::default(),
        sensors: SensorConfig::default(),
        control_period: spec.period,
        duration: spec.duration,
        seed: spec.seed,
    };
    let mut sim = Simulation::new(&sc)?;
    let mut est_p =
        PhysicalEstimator::new(truth, &estimators::payload_identification(tcp, spec.period))?;
    let mut est_f =
        PhysicalEstimator::new(&nominal, &estimators::full_identification(tcp, spec.period))?;
    let (mut pred_p, mut pred_f) = (DVector::zeros(6), DVector::zeros(6));
    let mut series: Vec<[Vec<f64>; 3]> = (0..6).map(|_| Default::default()).collect();
    let mut mass_history = Vec::new();
    while !sim.is_done() {
        let t = sim.time();
        let k = sim.tick();
        sim.step()?;
        // The measurements of the tick just simulated.
        let m = sim.sensors();
        est_p.update(&m.q, &m.v, &m.tau)?;
        est_f.update(&m.q, &m.v, &m.tau)?;
        est_p.predicted_torque(&mut pred_p);
        est_f.predicted_torque(&mut pred_f);
        if t > spec.duration / 2.0 {
            for i in 0..6 {
                series[i][0].push(est_p.filtered_torque()[i]);
                series[i][1].push(pred_p[i]);
                series[i][2].push(pred_f[i]);
            }
        }
        if k % 20 == 0 {
            mass_history.push((t, est_p.payload().map_or(0.0, |p| p.mass)));
        }
    }
    let rec = sim.finish();
    if let Some((t, why)) = rec.diverged {
        return Err(Error::Spec(format!(
            "the identification run diverged at {t:.3} s: {why}"
        )));
    }
    let rae = |col: usize| -> Vec<f64> {
        (0..6)
            .map(|i| relative_absolute_error(&series[i][col], &series[i][0]).unwrap_or(f64::NAN))
            .collect()
    };
    let p = est_p
        .payload()
        .ok_or_else(|| Error::Spec("the payload estimator has no payload".into()))?;
    let at = |frac: f64| {
        mass_history
            .iter()
            .find(|(t, _)| *t >= frac * spec.duration)
            .map_or(0.0, |(_, m)| *m)
    };
    Ok(IdentificationResult {
        spec: spec.clone(),
        rae_payload: rae(1),
        rae_full: rae(2),
        mass_end: p.mass,
        mass_drift: (p.mass - at(0.8)).abs(),
        com_error: (p.com - pl.com).norm(),
        mass_history,
    })
}

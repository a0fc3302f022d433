//! The identification experiment (Table 2 and Fig. 5 as the paper defines them): the RV-4F
//! follows a finite-Fourier exciting trajectory under joint computed torque on a perturbed
//! nominal model, carrying a payload it is not told about, while three estimators run on the
//! measured, noisy signals of the [`Simulation`]: the paper's 18 per-axis parameters at
//! Table 1's α = 0.4 (its task force mapped to joint torques through `Jᵀ`), and the physical
//! estimator — payload only and every body — both starting from the perturbed model.
//!
//! Scored as Eq. 33 means it: the RAE of the **a-priori** torque prediction (the parameters
//! estimated up to the previous tick predict this tick) against the measured joint torque τ*
//! (the noisy sensor signal), per joint; and, cross-validated, with the parameters frozen at
//! the end of one test predicting another test's torques on another trajectory.

use nalgebra::{DVector, Vector6};
use rac_dynamics::{Data, TaskSpaceConfig, task_space};
use rac_estimation::{PaperEstimator, PhysicalEstimator, UpdateStatus, relative_absolute_error};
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
    /// Which exciting trajectory (coefficient pattern, `FourierTrajectory::exciting_variant`).
    pub variant: u32,
    /// Duration (s); the RAE is scored over the second half.
    pub duration: f64,
    /// Sample period (s).
    pub period: f64,
    /// Payload mass (kg).
    pub payload: f64,
    /// Error of the nominal model the controller and the estimators start from.
    pub uncertainty: Uncertainty,
    /// Period of the exciting trajectory (s).
    pub trajectory_period: f64,
    /// Harmonics of the exciting trajectory.
    pub harmonics: usize,
    /// Joint computed torque gains `(k_p 1/s², k_d 1/s)`.
    pub gains: (f64, f64),
}

impl IdentificationSpec {
    /// Test `k` of the series (seed `seed + k`, trajectory variant `k`): 32 s at 1 ms, 2 kg
    /// payload, 5 % / 3 mm / 5 % model error, a 4-harmonic 8 s trajectory with speeds up to
    /// half the joint limits, `k_p = 400`, `k_d = 40`.
    pub fn test(seed: u64, k: u32) -> Self {
        Self {
            seed: seed + u64::from(k),
            variant: k,
            duration: 32.0,
            period: 1e-3,
            payload: 2.0,
            uncertainty: Uncertainty {
                mass: 0.05,
                com: 0.003,
                inertia: 0.05,
                friction: 0.1,
            },
            trajectory_period: 8.0,
            harmonics: 4,
            gains: (400.0, 40.0),
        }
    }
}

/// The three estimators of a test, as they stand at its end.
#[derive(Clone, Debug)]
pub struct Estimators {
    /// The paper's per-axis estimator.
    pub paper: PaperEstimator,
    /// The physical estimator, payload mode.
    pub payload: PhysicalEstimator,
    /// The physical estimator, every body.
    pub full: PhysicalEstimator,
    /// The physical payload estimator given the true robot: only the payload is unknown, so
    /// its estimate says whether the payload is identified (mass, COM), apart from model
    /// error.
    pub payload_truth: PhysicalEstimator,
}

/// Names of the estimators, in result order.
pub const ESTIMATORS: [&str; 3] = [
    "paper (18 per-axis)",
    "physical, payload (10)",
    "physical, full (60 + friction)",
];

/// How one estimator did in one test.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EstimatorScore {
    /// A-priori RAE per joint against the measured torque τ* (second half of the test).
    pub rae: Vec<f64>,
    /// A-priori RAE per joint against the pre-filtered measured torque (the signal the
    /// regression fits; the difference to `rae` is the noise and the filter's lag).
    pub rae_filtered: Vec<f64>,
    /// Eq. 32's normalised average `(1/p) Σ θ̂_k/|θ_max,k|` over time `(t s, %)`, every 20
    /// ticks (Fig. 5).
    pub normalised: Vec<(f64, f64)>,
    /// Largest change of one parameter over the last 20 % of the test, in % of its bound
    /// range `θ_max − θ_min`.
    pub final_change_pct: f64,
    /// Time after which every parameter stays within 2 % of its bound range of its final
    /// value (s); `None`: some parameter never settles before the end.
    pub settle_s: Option<f64>,
    /// Eq. 26's excitation level over time `(t s, λ_min)`, every 20 ticks.
    pub excitation: Vec<(f64, f64)>,
    /// Share of updates with the covariance bound active (Eq. 24), %.
    pub bound_active_pct: f64,
    /// Share of updates where the projection clamped a parameter (Eq. 25), %.
    pub projected_pct: f64,
}

/// The outcome of one identification test.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IdentificationResult {
    /// What was run.
    pub spec: IdentificationSpec,
    /// One score per estimator, in [`ESTIMATORS`] order.
    pub scores: Vec<EstimatorScore>,
    /// The noise floor of the RAE against τ* per joint: the RAE of the torque actually
    /// applied (no estimator can predict the sensor's noise), second half.
    pub noise_floor: Vec<f64>,
    /// The payload mass estimate of the estimator given the true robot over time
    /// `(t s, kg)`, every 20 ticks.
    pub mass_history: Vec<(f64, f64)>,
    /// Its final payload mass estimate (kg).
    pub mass_end: f64,
    /// Change of its mass estimate over the last 20 % of the test (kg).
    pub mass_drift: f64,
    /// Distance of its estimated payload COM from the true one (m).
    pub com_error: f64,
    /// The final payload mass of the estimator on the perturbed model (kg): the payload
    /// plus what it absorbs of the model error.
    pub mass_end_nominal: f64,
    /// Its COM error (m).
    pub com_error_nominal: f64,
    /// For the paper estimator: the RMS of the task force's off-diagonal part
    /// `(Λ̂ − diag Λ̂) ẍ + (μ̂ − diag μ̂) ẋ` (nominal model, measured state, `ẍ` as the model
    /// reads it from the measured force) over the RMS of the whole task force, second half —
    /// the coupling its per-axis model cannot represent.
    pub coupling_share: f64,
}

/// The exciting trajectory of a test around the cycle's start pose.
pub fn exciting_trajectory(setup: &PaperSetup, spec: &IdentificationSpec) -> FourierTrajectory {
    let speed: Vec<f64> = setup
        .truth
        .joints()
        .iter()
        .map(|j| 0.5 * j.limits.velocity.min(8.0))
        .collect();
    let range = [1.0, 0.5, 0.5, 1.0, 0.7, 1.5];
    FourierTrajectory::exciting_variant(
        &setup.cycle.q0,
        &range,
        &speed,
        spec.trajectory_period,
        spec.harmonics,
        spec.variant,
    )
}

fn scenario(setup: &PaperSetup, spec: &IdentificationSpec) -> Result<Scenario, Error> {
    if !(spec.duration.is_finite() && spec.duration > 0.0) {
        return Err(Error::Spec(format!("duration {} s", spec.duration)));
    }
    let nominal = perturbed(&setup.truth, &spec.uncertainty.into(), spec.seed)?;
    Ok(Scenario {
        truth: setup.truth.clone(),
        tip: TOOL.into(),
        controller_model: nominal,
        tracking: Tracking::Joint {
            trajectory: exciting_trajectory(setup, spec),
            kp: spec.gains.0,
            kd: spec.gains.1,
        },
        task: TaskSpaceConfig::default(),
        torque_limits: true,
        estimator: EstimatorChoice::None,
        q0: setup.cycle.q0.clone(),
        payload: (spec.payload > 0.0).then_some((
            payload_inertia(spec.payload),
            0.0,
            f64::INFINITY,
        )),
        intruder: None,
        plant: PlantConfig::default(),
        sensors: SensorConfig::default(),
        control_period: spec.period,
        duration: spec.duration,
        seed: spec.seed,
        faults: Vec::new(),
        joint_reference: None,
    })
}

/// Fresh estimators for a test, from its perturbed nominal model.
pub fn estimators(setup: &PaperSetup, spec: &IdentificationSpec) -> Result<Estimators, Error> {
    let nominal = perturbed(&setup.truth, &spec.uncertainty.into(), spec.seed)?;
    let tcp = nominal.frame_id(TOOL)?;
    Ok(Estimators {
        paper: PaperEstimator::new(&estimators::paper(
            &nominal,
            tcp,
            &setup.cycle.q0,
            spec.period,
        )?)?,
        payload: PhysicalEstimator::new(
            &nominal,
            &estimators::payload_identification(tcp, spec.period),
        )?,
        full: PhysicalEstimator::new(&nominal, &estimators::full_identification(tcp, spec.period))?,
        payload_truth: PhysicalEstimator::new(
            &setup.truth,
            &estimators::payload_identification(tcp, spec.period),
        )?,
    })
}

struct Series {
    /// Per estimator, per joint: (a-priori prediction, τ*, filtered τ).
    pred: [Vec<Vec<f64>>; 3],
    meas: Vec<Vec<f64>>,
    applied: Vec<Vec<f64>>,
    filt: [Vec<Vec<f64>>; 3],
    params: [Vec<(f64, Vec<f64>)>; 3],
    excitation: [Vec<(f64, f64)>; 3],
    bound: [usize; 3],
    projected: [usize; 3],
    updates: usize,
    mass: Vec<(f64, f64)>,
    coupling: (f64, f64),
}

fn drive(
    setup: &PaperSetup,
    spec: &IdentificationSpec,
    est: &mut Estimators,
) -> Result<Series, Error> {
    let sc = scenario(setup, spec)?;
    let nominal = sc.controller_model.clone();
    let tcp = nominal.frame_id(TOOL)?;
    let mut sim = Simulation::new(&sc)?;
    let mut data = Data::new(&nominal);
    let n = nominal.nv();
    let empty = || (0..n).map(|_| Vec::new()).collect::<Vec<Vec<f64>>>();
    let mut s = Series {
        pred: [empty(), empty(), empty()],
        meas: empty(),
        applied: empty(),
        filt: [empty(), empty(), empty()],
        params: Default::default(),
        excitation: Default::default(),
        bound: [0; 3],
        projected: [0; 3],
        updates: 0,
        mass: Vec::new(),
        coupling: (0.0, 0.0),
    };
    let mut tau_paper = DVector::zeros(n);
    let task_cfg = TaskSpaceConfig::default();
    while !sim.is_done() {
        let t = sim.time();
        let k = sim.tick();
        sim.step()?;
        let m = sim.sensors();
        // The paper estimator sees the task velocity and F = J⁻ᵀ τ* on the nominal model.
        let ts = task_space(&nominal, &mut data, tcp, &m.q, &m.v, &task_cfg)?;
        let force = ts.j_inv.transpose() * Vector6::from_column_slice(&m.tau);
        let st = [
            est.paper.update(&ts.velocity, &force).update,
            est.payload.update(&m.q, &m.v, &m.tau)?.update,
            est.full.update(&m.q, &m.v, &m.tau)?.update,
        ];
        est.payload_truth.update(&m.q, &m.v, &m.tau)?;
        // Its a-priori task force back to joint torques through Jᵀ (and the filtered force
        // likewise, for the filtered-domain score).
        let f_prior = est.paper.a_priori_force();
        let f_filt = Vector6::from_column_slice(est.paper.filtered_force());
        ts.jacobian.tr_mul_to(f_prior, &mut tau_paper);
        let tau_paper_filt = ts.jacobian.transpose() * f_filt;
        s.updates += 1;
        for (e, u) in st.iter().enumerate() {
            let u: &UpdateStatus = u;
            s.bound[e] += usize::from(u.frozen);
            s.projected[e] += usize::from(u.projected > 0);
        }
        if t > spec.duration / 2.0 {
            for i in 0..n {
                s.meas[i].push(m.tau[i]);
                s.applied[i].push(sim.torque()[i]);
                s.pred[0][i].push(tau_paper[i]);
                s.pred[1][i].push(est.payload.a_priori_torque()[i]);
                s.pred[2][i].push(est.full.a_priori_torque()[i]);
                s.filt[0][i].push(tau_paper_filt[i]);
                s.filt[1][i].push(est.payload.filtered_torque()[i]);
                s.filt[2][i].push(est.full.filtered_torque()[i]);
            }
            // The coupling the per-axis model cannot represent: the off-diagonal part of
            // Λ̂ẍ + μ̂ẋ, with ẍ = Λ̂⁻¹(F − μ̂ẋ − p̂) the acceleration the nominal model reads
            // from the measured force.
            let (l, mu, xd) = (ts.lambda, ts.mu, ts.velocity);
            let acc =
                l.try_inverse().unwrap_or_else(nalgebra::Matrix6::zeros) * (force - mu * xd - ts.p);
            let off_l = l - nalgebra::Matrix6::from_diagonal(&l.diagonal());
            let off_mu = mu - nalgebra::Matrix6::from_diagonal(&mu.diagonal());
            s.coupling.0 += (off_l * acc + off_mu * xd).norm_squared();
            s.coupling.1 += force.norm_squared();
        }
        if k % 20 == 0 {
            s.params[0].push((t, est.paper.parameters().as_slice().to_vec()));
            s.params[1].push((t, est.payload.parameters().as_slice().to_vec()));
            s.params[2].push((t, est.full.parameters().as_slice().to_vec()));
            s.excitation[0].push((t, est.paper.excitation().level()));
            s.excitation[1].push((t, est.payload.excitation().level()));
            s.excitation[2].push((t, est.full.excitation().level()));
            s.mass
                .push((t, est.payload_truth.payload().map_or(0.0, |p| p.mass)));
        }
    }
    let rec = sim.finish();
    if let Some((t, why)) = rec.diverged {
        return Err(Error::Spec(format!(
            "the identification run diverged at {t:.3} s: {why}"
        )));
    }
    Ok(s)
}

fn rae_per_joint(pred: &[Vec<f64>], meas: &[Vec<f64>]) -> Vec<f64> {
    pred.iter()
        .zip(meas)
        .map(|(p, m)| relative_absolute_error(p, m).unwrap_or(f64::NAN))
        .collect()
}

fn convergence(
    history: &[(f64, Vec<f64>)],
    lower: &[f64],
    upper: &[f64],
    duration: f64,
) -> (Vec<(f64, f64)>, f64, Option<f64>) {
    let normalised = history
        .iter()
        .map(|(t, th)| {
            let p = th.len().max(1) as f64;
            let v: f64 = th
                .iter()
                .zip(upper)
                .map(|(x, m)| x / m.abs().max(1e-12))
                .sum();
            (*t, 100.0 * v / p)
        })
        .collect();
    let Some((_, last)) = history.last() else {
        return (normalised, f64::NAN, None);
    };
    let range: Vec<f64> = lower
        .iter()
        .zip(upper)
        .map(|(lo, hi)| (hi - lo).abs().max(1e-12))
        .collect();
    let mut change: f64 = 0.0;
    let mut settle: f64 = 0.0;
    for (t, th) in history {
        for c in 0..th.len() {
            let d = (th[c] - last[c]).abs() / range[c];
            if *t >= 0.8 * duration {
                change = change.max(100.0 * d);
            }
            if d > 0.02 {
                settle = settle.max(*t);
            }
        }
    }
    // Settled only if it happened before the last 20 % (else the end value is not "final").
    let settle_s = (settle < 0.8 * duration).then_some(settle);
    (normalised, change, settle_s)
}

/// Runs one test with fresh estimators; returns its result and the estimators as they end.
pub fn identify(
    setup: &PaperSetup,
    spec: &IdentificationSpec,
) -> Result<(IdentificationResult, Estimators), Error> {
    let mut est = estimators(setup, spec)?;
    let s = drive(setup, spec, &mut est)?;
    let bounds = |e: usize| -> (Vec<f64>, Vec<f64>) {
        let c = match e {
            0 => est.paper.least_squares().config(),
            1 => est.payload.least_squares().config(),
            _ => est.full.least_squares().config(),
        };
        (c.lower.clone(), c.upper.clone())
    };
    let mut scores = Vec::new();
    for e in 0..3 {
        let (lo, hi) = bounds(e);
        let (normalised, final_change_pct, settle_s) =
            convergence(&s.params[e], &lo, &hi, spec.duration);
        scores.push(EstimatorScore {
            rae: rae_per_joint(&s.pred[e], &s.meas),
            rae_filtered: rae_per_joint(&s.pred[e], &s.filt[e]),
            normalised,
            final_change_pct,
            settle_s,
            excitation: s.excitation[e].clone(),
            bound_active_pct: 100.0 * s.bound[e] as f64 / s.updates.max(1) as f64,
            projected_pct: 100.0 * s.projected[e] as f64 / s.updates.max(1) as f64,
        });
    }
    let pl = payload_inertia(spec.payload);
    let none = || Error::Spec("the payload estimator has no payload".into());
    let p = est.payload_truth.payload().ok_or_else(none)?;
    let pn = est.payload.payload().ok_or_else(none)?;
    let at = |frac: f64| {
        s.mass
            .iter()
            .find(|(t, _)| *t >= frac * spec.duration)
            .map_or(0.0, |(_, m)| *m)
    };
    let result = IdentificationResult {
        spec: spec.clone(),
        scores,
        mass_end: p.mass,
        mass_drift: (p.mass - at(0.8)).abs(),
        com_error: (p.com - pl.com).norm(),
        mass_end_nominal: pn.mass,
        com_error_nominal: (pn.com - pl.com).norm(),
        noise_floor: rae_per_joint(&s.applied, &s.meas),
        mass_history: s.mass,
        coupling_share: (s.coupling.0 / s.coupling.1.max(1e-300)).sqrt(),
    };
    Ok((result, est))
}

/// Cross-validation: the estimators of another test, frozen (no adaptation), predict the
/// torques of `spec`'s test; the a-priori RAE per joint per estimator against τ*.
pub fn cross_validate(
    setup: &PaperSetup,
    spec: &IdentificationSpec,
    trained: &Estimators,
) -> Result<Vec<Vec<f64>>, Error> {
    let mut est = trained.clone();
    est.paper.set_adapting(false);
    est.payload.set_adapting(false);
    est.full.set_adapting(false);
    est.payload_truth.set_adapting(false);
    let s = drive(setup, spec, &mut est)?;
    Ok((0..3).map(|e| rae_per_joint(&s.pred[e], &s.meas)).collect())
}

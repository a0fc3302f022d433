//! Pieces the closed-loop scenarios share: the RV-4F set-up, controllers by name, parallel
//! runs with a progress bar, summaries of a record.

use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::{Matrix3, Vector3};
use rac_control::{Law, RobustGains, SuitedSpec};
use rac_dynamics::{Data, TaskSpaceConfig};
use rac_estimation::{PaperEstimatorConfig, PhysicalEstimatorConfig, PhysicalMode};
use rac_kinematics::{Inertia, Model};
use rac_sim::{
    EstimatorChoice, Intruder, PaperCycle, Perturbation, PlantConfig, Record, Scenario,
    SensorConfig, paper_cycle, paper_intruder, perturbed,
};
use rayon::prelude::*;

use super::metrics;

/// The controllers compared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ctl {
    /// Task-space PD with gravity compensation.
    Pd,
    /// Robust adaptive with the paper's per-axis estimator.
    RaPaper,
    /// Robust adaptive with the physical (payload) estimator.
    RaPhysical,
    /// Computed torque with the nominal model.
    Ct,
}

impl Ctl {
    /// Short name.
    pub fn name(self) -> &'static str {
        match self {
            Ctl::Pd => "PD",
            Ctl::RaPaper => "RA (paper est.)",
            Ctl::RaPhysical => "RA (physical est.)",
            Ctl::Ct => "CT",
        }
    }
}

/// Which gains.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    /// Derived for the model (`RobustGains::suited`).
    Suited,
    /// Table 1 exactly.
    Paper,
}

impl Preset {
    /// Name.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Suited => "suited",
            Preset::Paper => "paper (Table 1)",
        }
    }
}

/// The fixed parts of the RV-4F experiment.
pub struct Setup {
    /// True robot.
    pub truth: Model,
    /// The cycle.
    pub cycle: PaperCycle,
}

impl Setup {
    /// Loads `models/rv4f.urdf` and builds the cycle.
    pub fn new() -> anyhow::Result<Self> {
        let truth = Model::from_urdf_path(crate::project_root().join("models/rv4f.urdf"))?;
        let cycle = paper_cycle(&truth, "tcp")?;
        Ok(Self { truth, cycle })
    }
}

/// Everything that varies between runs.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// Controller.
    pub ctl: Ctl,
    /// Gains.
    pub preset: Preset,
    /// Control period (s).
    pub period: f64,
    /// Seed.
    pub seed: u64,
    /// Payload mass (kg) — unknown to the controller.
    pub payload: f64,
    /// Parameter error sizes.
    pub perturbation: Perturbation,
    /// Noise scale (1 = defaults).
    pub noise: f64,
    /// Intruder overlap (m) and hit time (s); `None`: no collision.
    pub collision: Option<(f64, f64)>,
    /// Duration (s).
    pub duration: f64,
}

/// The payload of the runs: a mass 5 cm below the tool point with a small inertia.
pub fn payload(mass: f64) -> Inertia {
    Inertia::new(
        mass,
        Vector3::new(0.0, 0.0, 0.05),
        Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 1.0)) * (2e-3 * mass / 2.0),
    )
}

/// Builds the scenario of a run.
pub fn scenario(setup: &Setup, spec: &RunSpec) -> anyhow::Result<Scenario> {
    let truth = &setup.truth;
    let ctl_model = perturbed(truth, &spec.perturbation, spec.seed.wrapping_mul(7919))?;
    let tcp = ctl_model.frame_id("tcp")?;
    let (suited, _) = RobustGains::suited(
        &ctl_model,
        tcp,
        &setup.cycle.q0,
        &SuitedSpec {
            period: spec.period,
            ..Default::default()
        },
    )?;
    let gains = match spec.preset {
        Preset::Suited => suited.clone(),
        Preset::Paper => RobustGains::paper(),
    };
    let law = match spec.ctl {
        Ctl::Pd => Law::TaskPd {
            gains,
            gravity_compensation: true,
        },
        Ctl::RaPaper | Ctl::RaPhysical => Law::RobustAdaptive(gains),
        Ctl::Ct => {
            let l = suited.lambda_g;
            Law::ComputedTorque {
                kp: l.component_mul(&l),
                kv: l * 2.0,
            }
        }
    };
    let estimator = match spec.ctl {
        Ctl::RaPaper => {
            let mut d = Data::new(&ctl_model);
            let t = rac_dynamics::task_space(
                &ctl_model,
                &mut d,
                tcp,
                &setup.cycle.q0,
                &[0.0; 6],
                &TaskSpaceConfig::default(),
            )?;
            let mut cfg = PaperEstimatorConfig::around(&t.model(), spec.period, 20.0, 60.0);
            cfg.cutoff_hz = 20.0;
            cfg.alpha = 0.4;
            EstimatorChoice::Paper(Box::new(cfg))
        }
        Ctl::RaPhysical => EstimatorChoice::Physical(Box::new(PhysicalEstimatorConfig {
            dt: spec.period,
            cutoff_hz: 20.0,
            alpha: 0.4,
            forgetting: 0.0,
            gamma0: 100.0,
            rho_max: 1e4,
            excitation_window: 1.0,
            mode: PhysicalMode::Payload {
                frame: tcp,
                mass_max: 4.0,
                com_max: 0.15,
            },
            friction: true,
            velocity_filter_hz: Some(100.0),
        })),
        _ => EstimatorChoice::None,
    };
    let intruder: Option<Intruder> = match spec.collision {
        Some((overlap, t_hit)) => {
            let at = setup.cycle.path.sample(t_hit).pose.translation;
            Some(paper_intruder(truth, "tcp", &at, t_hit, overlap)?)
        }
        None => None,
    };
    let base = SensorConfig::default();
    let sensors = SensorConfig {
        torque_noise: base.torque_noise * spec.noise,
        force_noise: base.force_noise * spec.noise,
        counts_per_rev: base.counts_per_rev / spec.noise.max(1e-3),
        ..base
    };
    Ok(Scenario {
        truth: truth.clone(),
        tip: "tcp".into(),
        controller_model: ctl_model,
        law,
        task: TaskSpaceConfig::default(),
        torque_limits: true,
        estimator,
        path: setup.cycle.path.clone(),
        q0: setup.cycle.q0.clone(),
        payload: (spec.payload > 0.0)
            .then(|| (payload(spec.payload), setup.cycle.pick, setup.cycle.release)),
        intruder,
        plant: PlantConfig::default(),
        sensors,
        control_period: spec.period,
        duration: spec.duration,
        seed: spec.seed,
    })
}

/// Runs every spec in parallel with a progress bar; keeps the order.
pub fn run_all(setup: &Setup, specs: &[RunSpec], label: &str) -> anyhow::Result<Vec<Record>> {
    let bar = ProgressBar::new(specs.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} runs ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(label.to_string());
    let out: Vec<anyhow::Result<Record>> = specs
        .par_iter()
        .map(|spec| {
            let sc = scenario(setup, spec)?;
            let r = rac_sim::run(&sc).map_err(anyhow::Error::from);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    out.into_iter().collect()
}

/// The figures of one run.
#[derive(Clone, Debug, Default)]
pub struct Summary {
    /// RMS tool position error (mm).
    pub rms_mm: f64,
    /// Max tool position error (mm).
    pub max_mm: f64,
    /// Max orientation error (deg).
    pub max_deg: f64,
    /// Eq. 29 (%), samples left out.
    pub eq29: (f64, usize),
    /// Eq. 30 (%), samples left out.
    pub eq30: (f64, usize),
    /// Range-normalised tool error (%).
    pub range_norm: f64,
    /// Eq. 31 (%).
    pub eq31: f64,
    /// Peak tool error in the collision window (mm).
    pub peak_after_mm: f64,
    /// Recovery time into the band after the collision (s), `None`: never.
    pub recovery: Option<f64>,
    /// Share of ticks with a saturated joint torque (%).
    pub saturated: f64,
    /// Sign changes of s per second (chattering).
    pub chatter: f64,
    /// Peak contact force (N).
    pub contact_n: f64,
    /// Diverged at (s).
    pub diverged: Option<f64>,
}

/// Band for the recovery time (mm): stated a priori, twice the RV-4F's 0.02 mm repeatability
/// would be too tight for a model with estimated parameters; 1 mm is what a pick-and-place
/// of soft parts tolerates.
pub const RECOVERY_BAND_MM: f64 = 1.0;

/// Floors below which Eq. 29/30 leave a sample out: 0.05 rad for joints, 0.05 (m or rad) for
/// tool pose components.
pub const FLOOR: f64 = 0.05;

/// Summarises a record (`t_hit`: collision time, if any).
pub fn summarise(rec: &Record, efforts: &[f64], t_hit: Option<f64>) -> Summary {
    let n = rec.nv;
    let q_ref = &rec.q_ref[..rec.q.len().min(rec.q_ref.len())];
    let mut s = Summary {
        rms_mm: metrics::rms(&rec.pos_err_mm),
        max_mm: metrics::max(&rec.pos_err_mm),
        max_deg: metrics::max(&rec.rot_err_deg),
        eq29: metrics::relative_error(q_ref, &rec.q, n, FLOOR),
        eq30: metrics::relative_error(&rec.x_ref, &rec.x, 6, FLOOR),
        range_norm: metrics::range_normalised_error(&rec.x_ref, &rec.x, 6),
        eq31: metrics::normalised_control(&rec.tau, efforts),
        saturated: 100.0 * rec.torque_saturated.iter().filter(|m| **m != 0).count() as f64
            / rec.len().max(1) as f64,
        chatter: metrics::sign_changes_per_second(&rec.s, 6, rec.t.last().copied().unwrap_or(1.0)),
        contact_n: metrics::max(&rec.contact_force),
        diverged: rec.diverged.as_ref().map(|(t, _)| *t),
        ..Default::default()
    };
    if let Some(th) = t_hit {
        let window: Vec<f64> = rec
            .t
            .iter()
            .zip(&rec.pos_err_mm)
            .filter(|(t, _)| **t >= th - 0.6 && **t <= th + 1.5)
            .map(|(_, e)| *e)
            .collect();
        s.peak_after_mm = metrics::max(&window);
        let (tw, ew): (Vec<f64>, Vec<f64>) = rec
            .t
            .iter()
            .zip(&rec.pos_err_mm)
            .filter(|(t, _)| **t >= th - 0.6 && **t <= th + 2.5)
            .map(|(t, e)| (*t, *e))
            .unzip();
        s.recovery = metrics::recovery_time(&tw, &ew, th - 0.6, RECOVERY_BAND_MM);
    }
    s
}

/// Effort limits of the model.
pub fn efforts(model: &Model) -> Vec<f64> {
    model.joints().iter().map(|j| j.limits.effort).collect()
}

//! A scenario = plant + sensors + controller (+ estimator) + reference + disturbances +
//! duration + seed. [`run`] simulates it and returns a preallocated time-series [`Record`].

use nalgebra::{DVector, Vector3, Vector6};
use rac_control::{
    ControllerConfig, Law, ModelSource, TaskController, TaskReference, pose_error, so3_log,
};
use rac_dynamics::{TaskSpaceConfig, TaskSpaceModel};
use rac_estimation::{
    PaperEstimator, PaperEstimatorConfig, PhysicalEstimator, PhysicalEstimatorConfig,
};
use rac_kinematics::{Data, FrameId, Inertia, Model, Se3, forward_kinematics_with_velocity};

use crate::Error;
use crate::contact::{CollisionBody, ContactConfig, OtherRobot, contact_forces};
use crate::plant::{Plant, PlantConfig};
use crate::sensors::{SensorConfig, Sensors};
use crate::trajectory::{CartesianPath, JointQuintic, inverse_kinematics};

/// The default control period (s).
pub const DEFAULT_PERIOD: f64 = 1e-3;
/// The RV-4F controller's real-time cycle (s).
pub const RV4F_CYCLE: f64 = 7.1e-3;

/// Which estimator feeds the controller.
#[derive(Clone, Debug)]
pub enum EstimatorChoice {
    /// None: the controller uses its (perturbed) nominal model.
    None,
    /// The paper's per-axis task-space estimator (M̂, Ĉ, Ĝ given directly).
    Paper(Box<PaperEstimatorConfig>),
    /// The physical estimator (payload or all parameters); the controller uses its bodies.
    Physical(Box<PhysicalEstimatorConfig>),
}

/// A second robot moving into the controlled one.
#[derive(Clone, Debug)]
pub struct Intruder {
    /// Its model.
    pub model: Model,
    /// World placement of its base.
    pub world_from_base: Se3,
    /// Its joint-space moves (the last started one applies).
    pub moves: Vec<JointQuintic>,
    /// Contact parameters.
    pub contact: ContactConfig,
    /// Capsule radius for links without collision shapes (m).
    pub capsule_radius: f64,
}

/// Everything a run needs.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The true robot (without payload).
    pub truth: Model,
    /// The tool frame (by name, so that it resolves in every model).
    pub tip: String,
    /// The controller's model (e.g. [`crate::perturbed`]).
    pub controller_model: Model,
    /// The control law.
    pub law: Law,
    /// Task-space singularity handling.
    pub task: TaskSpaceConfig,
    /// Clamp torques to the effort limits.
    pub torque_limits: bool,
    /// The estimator.
    pub estimator: EstimatorChoice,
    /// The tool reference.
    pub path: CartesianPath,
    /// Initial joint configuration (at rest).
    pub q0: Vec<f64>,
    /// Payload `(inertia in the tip frame, pick time, release time)`.
    pub payload: Option<(Inertia, f64, f64)>,
    /// The second robot, if any.
    pub intruder: Option<Intruder>,
    /// Plant settings.
    pub plant: PlantConfig,
    /// Sensor settings.
    pub sensors: SensorConfig,
    /// Control period (s): 1e-3 by default, [`RV4F_CYCLE`] for the RV-4F's own cycle.
    pub control_period: f64,
    /// Duration (s).
    pub duration: f64,
    /// Seed of every random draw of the run.
    pub seed: u64,
}

/// The time series of a run, one row per control tick (columns preallocated).
#[derive(Clone, Debug, Default)]
pub struct Record {
    /// Time (s).
    pub t: Vec<f64>,
    /// True joint positions (nv per row).
    pub q: Vec<f64>,
    /// Measured joint positions.
    pub q_meas: Vec<f64>,
    /// Joint reference (IK of the tool reference).
    pub q_ref: Vec<f64>,
    /// Reference tool pose `[p; rotation vector]` (6 per row).
    pub x_ref: Vec<f64>,
    /// True tool pose `[p; rotation vector]`.
    pub x: Vec<f64>,
    /// Tool position error (mm).
    pub pos_err_mm: Vec<f64>,
    /// Tool orientation error (deg).
    pub rot_err_deg: Vec<f64>,
    /// Applied joint torques (after limits).
    pub tau: Vec<f64>,
    /// Task force `F` (6 per row).
    pub force: Vec<f64>,
    /// Sliding variable `s` (6 per row).
    pub s: Vec<f64>,
    /// Lyapunov function `V`.
    pub lyapunov: Vec<f64>,
    /// Torque-saturated joints (bit mask).
    pub torque_saturated: Vec<u32>,
    /// Robust-term saturated axes (bit mask).
    pub robust_saturated: Vec<u8>,
    /// Estimates (`n_est` per row; empty without estimator).
    pub estimates: Vec<f64>,
    /// Number of estimates per row.
    pub n_est: usize,
    /// Estimator: covariance frozen this tick.
    pub est_frozen: Vec<bool>,
    /// Estimator: excitation level.
    pub excitation: Vec<f64>,
    /// Measured joint torque (nv per row).
    pub tau_meas: Vec<f64>,
    /// Torque predicted by the estimator (nv per row; physical estimator only).
    pub tau_pred: Vec<f64>,
    /// Total contact normal force (N).
    pub contact_force: Vec<f64>,
    /// Largest contact penetration (m).
    pub contact_depth: Vec<f64>,
    /// Load-cell reading at the tool: contact force on the tool body with sensor noise,
    /// `[f; 0]` in world axes (6 per row; Eq. 21's measured force).
    pub load_cell: Vec<f64>,
    /// Smallest singular value of J.
    pub sigma_min: Vec<f64>,
    /// Payload attached.
    pub carrying: Vec<bool>,
    /// Controller errors (bad input → safe torque) this run.
    pub controller_errors: usize,
    /// `Some((t, why))` when the run was stopped as diverged.
    pub diverged: Option<(f64, String)>,
    /// Number of joints.
    pub nv: usize,
}

impl Record {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether empty.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// CSV text: one row per tick.
    pub fn to_csv(&self) -> String {
        let n = self.nv;
        let mut h = vec!["t".to_string()];
        for p in ["q", "q_ref", "tau", "tau_meas"] {
            h.extend((1..=n).map(|i| format!("{p}{i}")));
        }
        for p in ["x_ref", "x", "F", "s", "load_cell"] {
            h.extend(
                ["x", "y", "z", "rx", "ry", "rz"]
                    .iter()
                    .map(|a| format!("{p}_{a}")),
            );
        }
        h.extend(
            [
                "pos_err_mm",
                "rot_err_deg",
                "V",
                "torque_saturated",
                "robust_saturated",
                "contact_force",
                "contact_depth",
                "sigma_min",
                "carrying",
                "excitation",
            ]
            .map(String::from),
        );
        h.extend((0..self.n_est).map(|k| format!("est{k}")));
        let mut out = h.join(",") + "\n";
        for r in 0..self.len() {
            let mut row = vec![format!("{:.6}", self.t[r])];
            for (v, w) in [
                (&self.q, n),
                (&self.q_ref, n),
                (&self.tau, n),
                (&self.tau_meas, n),
                (&self.x_ref, 6),
                (&self.x, 6),
                (&self.force, 6),
                (&self.s, 6),
                (&self.load_cell, 6),
            ] {
                row.extend(v[r * w..(r + 1) * w].iter().map(|x| format!("{x:.6e}")));
            }
            row.push(format!("{:.4}", self.pos_err_mm[r]));
            row.push(format!("{:.4}", self.rot_err_deg[r]));
            row.push(format!("{:.6e}", self.lyapunov[r]));
            row.push(self.torque_saturated[r].to_string());
            row.push(self.robust_saturated[r].to_string());
            row.push(format!("{:.4}", self.contact_force[r]));
            row.push(format!("{:.6e}", self.contact_depth[r]));
            row.push(format!("{:.5}", self.sigma_min[r]));
            row.push(u8::from(self.carrying[r]).to_string());
            row.push(format!(
                "{:.6e}",
                self.excitation.get(r).copied().unwrap_or(0.0)
            ));
            if self.n_est > 0 {
                row.extend(
                    self.estimates[r * self.n_est..(r + 1) * self.n_est]
                        .iter()
                        .map(|x| format!("{x:.6e}")),
                );
            }
            out += &row.join(",");
            out.push('\n');
        }
        out
    }
}

fn pose6(x: &Se3) -> [f64; 6] {
    let r = so3_log(&x.rotation);
    [
        x.translation.x,
        x.translation.y,
        x.translation.z,
        r.x,
        r.y,
        r.z,
    ]
}

/// Joint references along the tool path by IK, warm-started tick to tick; an error when a
/// pose of the path is unreachable.
pub fn joint_reference(
    model: &Model,
    tip: FrameId,
    path: &CartesianPath,
    q0: &[f64],
    period: f64,
    ticks: usize,
) -> Result<Vec<f64>, Error> {
    let mut out = Vec::with_capacity(ticks * model.nv());
    let mut q = q0.to_vec();
    for k in 0..ticks {
        let r = path.sample((k + 1) as f64 * period);
        q = inverse_kinematics(model, tip, &r.pose, &q, 1e-9)?;
        out.extend_from_slice(&q);
    }
    Ok(out)
}

enum Est {
    None,
    Paper(Box<PaperEstimator>),
    Physical(Box<PhysicalEstimator>),
}

/// Simulates the scenario.
pub fn run(sc: &Scenario) -> Result<Record, Error> {
    let n = sc.truth.nv();
    if sc.q0.len() != n || sc.controller_model.nv() != n {
        return Err(Error::Config(
            "q0 and the controller model must match the plant".into(),
        ));
    }
    if !(sc.control_period > 0.0 && sc.duration > 0.0) {
        return Err(Error::Config(
            "control period and duration must be positive".into(),
        ));
    }
    let tip = sc.truth.frame_id(&sc.tip)?;
    let ctl_tip = sc.controller_model.frame_id(&sc.tip)?;
    let loaded = match &sc.payload {
        Some((p, _, _)) => sc.truth.clone().with_payload(tip, p)?,
        None => sc.truth.clone(),
    };
    // The plant step divides the control period exactly (≤ the configured step), so the
    // torque is held for exactly one period and every measurement is taken once per period.
    let substeps = ((sc.control_period / sc.plant.dt).ceil() as usize).max(1);
    let mut plant_cfg = sc.plant.clone();
    plant_cfg.dt = sc.control_period / substeps as f64;
    let mut plant = Plant::new(&sc.truth, &loaded, &sc.q0, plant_cfg)?;
    let mut sensors = Sensors::new(n, sc.sensors.clone(), sc.seed ^ 0x5EED);
    let mut ctl = TaskController::new(
        &sc.controller_model,
        ctl_tip,
        ControllerConfig {
            law: sc.law.clone(),
            task: sc.task,
            torque_limits: sc.torque_limits,
        },
    )?;
    let mut est = match &sc.estimator {
        EstimatorChoice::None => Est::None,
        EstimatorChoice::Paper(c) => Est::Paper(Box::new(PaperEstimator::new(c)?)),
        EstimatorChoice::Physical(c) => {
            Est::Physical(Box::new(PhysicalEstimator::new(&sc.controller_model, c)?))
        }
    };
    let n_est = match &est {
        Est::None => 0,
        Est::Paper(_) => 18,
        Est::Physical(p) => p.parameters().len(),
    };
    let ticks = (sc.duration / sc.control_period).round() as usize;
    let mut rec = Record {
        nv: n,
        n_est,
        ..Default::default()
    };
    let cap = |w: usize| Vec::with_capacity(ticks * w);
    (rec.t, rec.q, rec.q_meas, rec.x_ref, rec.x) = (cap(1), cap(n), cap(n), cap(6), cap(6));
    (rec.pos_err_mm, rec.rot_err_deg, rec.tau, rec.force, rec.s) =
        (cap(1), cap(1), cap(n), cap(6), cap(6));
    (
        rec.lyapunov,
        rec.tau_meas,
        rec.tau_pred,
        rec.contact_force,
        rec.contact_depth,
        rec.sigma_min,
    ) = (cap(1), cap(n), cap(n), cap(1), cap(1), cap(1));
    rec.estimates = cap(n_est);
    rec.load_cell = cap(6);
    rec.q_ref = joint_reference(&sc.truth, tip, &sc.path, &sc.q0, sc.control_period, ticks)?;
    let body = CollisionBody::from_model(
        &sc.truth,
        sc.intruder.as_ref().map_or(0.05, |i| i.capsule_radius),
    );
    let other = sc.intruder.as_ref().map(|i| {
        (
            i,
            CollisionBody::from_model(&i.model, i.capsule_radius),
            Data::new(&i.model),
        )
    });
    let mut other = other;
    let mut kin = Data::new(&sc.truth);
    let (mut qb, mut vb, mut ab) = (vec![0.0; 6], vec![0.0; 6], vec![0.0; 6]);
    let mut tau_pred = DVector::zeros(n);
    let mut tau = DVector::zeros(n);
    for k in 0..ticks {
        let t = k as f64 * sc.control_period;
        if let Some((_, pick, release)) = sc.payload {
            plant.set_carrying(t >= pick && t < release);
        }
        sensors.sample_motion(plant.q.as_slice(), plant.v.as_slice(), sc.control_period);
        let reference: TaskReference = sc.path.sample(t);
        let paper_model: TaskSpaceModel;
        let source = match &est {
            Est::None => ModelSource::Nominal,
            Est::Paper(p) => {
                paper_model = p.model();
                ModelSource::Task(&paper_model)
            }
            Est::Physical(p) => ModelSource::Inertias(p.bodies()),
        };
        match ctl.step(&sensors.q, &sensors.v, &reference, source) {
            Ok(t) => tau.copy_from(t),
            Err(_) => {
                rec.controller_errors += 1;
                tau.copy_from(ctl.torque());
            }
        }
        sensors.sample_torque(tau.as_slice());
        let mut status_frozen = false;
        let mut excitation = 0.0;
        match &mut est {
            Est::None => {}
            Est::Paper(p) => {
                let ts = ctl.task_space();
                let f = ts.j_inv.transpose() * Vector6::from_column_slice(&sensors.tau);
                let s = p.update(&ts.velocity, &f);
                status_frozen = s.update.frozen;
                excitation = s.excitation;
                rec.estimates.extend_from_slice(p.parameters().as_slice());
            }
            Est::Physical(p) => {
                let s = p.update(&sensors.q, &sensors.v, &sensors.tau)?;
                status_frozen = s.update.frozen;
                excitation = s.excitation;
                p.predicted_torque(&mut tau_pred);
                rec.estimates.extend_from_slice(p.parameters().as_slice());
            }
        }
        // Plant substeps with the torque held (zero-order hold).
        let mut report = crate::contact::ContactReport::default();
        let mut blew_up: Option<String> = None;
        for sub in 0..substeps {
            let ts = t + sub as f64 * plant.config().dt;
            match &mut other {
                Some((intr, obody, okin)) => {
                    if let Some(m) = intr
                        .moves
                        .iter()
                        .rev()
                        .find(|m| ts >= m.t0)
                        .or(intr.moves.first())
                    {
                        m.sample(ts, &mut qb, &mut vb, &mut ab);
                    }
                    forward_kinematics_with_velocity(&intr.model, okin, &qb, &vb)?;
                    let o = OtherRobot {
                        model: &intr.model,
                        kin: okin,
                        world_from_base: &intr.world_from_base,
                        body: obody,
                    };
                    let cfg = intr.contact;
                    let mut last = crate::contact::ContactReport::default();
                    let stepped = plant.step(&tau, &mut |model, kin, _q, _v, out| {
                        last = contact_forces(model, kin, &body, &o, &cfg, out);
                    });
                    if let Err(e) = stepped {
                        blew_up = Some(e.to_string());
                        break;
                    }
                    if last.force > report.force {
                        report = last;
                    }
                }
                None => {
                    if let Err(e) = plant.step(&tau, &mut |_, _, _, _, _| {}) {
                        blew_up = Some(e.to_string());
                        break;
                    }
                }
            }
        }
        // A plant that left the finite numbers ends the run as diverged (it is a result, not
        // an error of the harness).
        if let Some(why) = blew_up {
            rec.diverged = Some((t, why));
            break;
        }
        // Record the state reached at the end of the period.
        forward_kinematics_with_velocity(
            plant.model(),
            &mut kin,
            plant.q.as_slice(),
            plant.v.as_slice(),
        )?;
        let x = *kin.world_from_frame(tip);
        let next_ref = sc.path.sample(t + sc.control_period);
        let e = pose_error(&next_ref.pose, &x);
        let d = ctl.diagnostics();
        rec.t.push(t + sc.control_period);
        rec.q.extend_from_slice(plant.q.as_slice());
        rec.q_meas.extend_from_slice(&sensors.q);
        rec.x_ref.extend_from_slice(&pose6(&next_ref.pose));
        rec.x.extend_from_slice(&pose6(&x));
        rec.pos_err_mm
            .push(Vector3::new(e[0], e[1], e[2]).norm() * 1e3);
        rec.rot_err_deg
            .push(Vector3::new(e[3], e[4], e[5]).norm().to_degrees());
        rec.tau.extend_from_slice(tau.as_slice());
        rec.force.extend_from_slice(d.force.as_slice());
        rec.s.extend_from_slice(d.s.as_slice());
        rec.lyapunov.push(d.lyapunov);
        rec.torque_saturated.push(d.torque_saturated);
        rec.robust_saturated.push(d.robust_saturated);
        rec.est_frozen.push(status_frozen);
        rec.excitation.push(excitation);
        rec.tau_meas.extend_from_slice(&sensors.tau);
        rec.tau_pred.extend_from_slice(tau_pred.as_slice());
        rec.contact_force.push(report.force);
        rec.contact_depth.push(report.depth);
        let lc = sensors.sample_force(&Vector6::new(
            report.tool_force.x,
            report.tool_force.y,
            report.tool_force.z,
            0.0,
            0.0,
            0.0,
        ));
        rec.load_cell.extend_from_slice(lc.as_slice());
        rec.sigma_min.push(d.sigma_min);
        rec.carrying.push(plant.carrying());
        // Divergence: far outside the joint ranges or speeds.
        let bad = plant.model().joints().iter().enumerate().find(|(i, j)| {
            let q = plant.q[*i];
            q < j.limits.lower - 0.5
                || q > j.limits.upper + 0.5
                || plant.v[*i].abs() > 3.0 * j.limits.velocity
        });
        if let Some((i, j)) = bad {
            rec.diverged = Some((
                t,
                format!(
                    "joint `{}` at q = {:.3} rad, v = {:.3} rad/s",
                    j.name, plant.q[i], plant.v[i]
                ),
            ));
            break;
        }
    }
    Ok(rec)
}

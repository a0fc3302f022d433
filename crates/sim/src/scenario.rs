//! A scenario = plant + sensors + controller (+ estimator) + reference + disturbances +
//! duration + seed. [`Simulation`] builds everything once and advances the closed loop one
//! control tick per [`Simulation::step`] (Drake's `AdvanceTo`, MuJoCo's `mj_step`, in the
//! Model/Data shape); [`run`] is the loop over `step` and returns the preallocated
//! time-series [`Record`].

use std::fmt::Write as _;

use nalgebra::{DVector, Vector3, Vector6};
use rac_control::{
    ControllerConfig, JointComputedTorque, Law, ModelSource, StateEstimate, TaskController,
    TaskReference, pose_error, rotation_vector_near, so3_log,
};
use rac_dynamics::{TaskSpaceConfig, TaskSpaceModel, task_space};
use rac_estimation::{
    PaperEstimator, PaperEstimatorConfig, PhysicalEstimator, PhysicalEstimatorConfig,
};
use rac_kinematics::{Data, FrameId, Inertia, Model, Se3};

use crate::Error;
use crate::contact::{
    CollisionBody, ContactAnchors, ContactConfig, ContactStage, NEAR_MARGIN, NarrowPhase,
    OtherRobot, PlacedShapes, contact_forces, contact_forces_at, contact_forces_from_anchors,
    contact_pieces, may_touch,
};
use crate::faults::Fault;
use crate::format::push_sci6;
use crate::plant::{Plant, PlantConfig};
use crate::sensors::{SensorConfig, Sensors};
use crate::trajectory::{CartesianPath, FourierTrajectory, IkWorkspace, JointQuintic};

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

/// What the controller tracks, and with which law.
// Built once per run and never moved in a loop: the variants' size difference costs nothing,
// and boxing the law would make every scenario literal noisier.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Tracking {
    /// A tool path, tracked by a task-space law ([`TaskController`]).
    Tool {
        /// The tool reference.
        path: CartesianPath,
        /// The task-space law.
        law: Law,
        /// The state the law acts on (the measured one, or the discrete design's
        /// reconstruction).
        state: StateEstimate,
    },
    /// A joint trajectory (e.g. an exciting one for identification), tracked by joint
    /// computed torque on the controller's model ([`JointComputedTorque`]).
    Joint {
        /// The joint reference.
        trajectory: FourierTrajectory,
        /// Position gain (1/s²).
        kp: f64,
        /// Velocity gain (1/s).
        kd: f64,
    },
}

impl Tracking {
    /// The task-space law, if any.
    pub fn law(&self) -> Option<&Law> {
        match self {
            Tracking::Tool { law, .. } => Some(law),
            Tracking::Joint { .. } => None,
        }
    }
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
    /// The reference and the law that tracks it.
    pub tracking: Tracking,
    /// Task-space singularity handling.
    pub task: TaskSpaceConfig,
    /// Clamp torques to the effort limits.
    pub torque_limits: bool,
    /// The estimator.
    pub estimator: EstimatorChoice,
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
    /// Faults to inject (none in a healthy run).
    pub faults: Vec<Fault>,
    /// The tool path's joint reference, computed ahead ([`JointReference::of`]) and shared by
    /// the runs that follow the same path; `None`: computed at the run's start. Refused
    /// (an error, nothing run) when it belongs to another path, start, period, duration or
    /// robot, or when the scenario tracks a joint trajectory.
    pub joint_reference: Option<JointReference>,
}

impl Scenario {
    /// Number of control ticks of the run: the duration in whole control periods (rounded),
    /// the length of its record and of its joint reference.
    pub fn ticks(&self) -> usize {
        (self.duration / self.control_period).round() as usize
    }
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
    /// The robust term `F_s2 = β(Δ+η) sat(s/Φ)` (6 per row; zeros for laws without it).
    pub robust_force: Vec<f64>,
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
    /// Room for `rows` more rows in every column a tick appends to (`nv` and `n_est` set):
    /// [`Simulation::new`] makes the whole run's room with it, and a fork
    /// ([`Simulation::fork_with_faults`]) the rest of the run's, so that no step allocates.
    fn reserve_rows(&mut self, rows: usize) {
        let (n, n_est) = (self.nv, self.n_est);
        let width = |w: usize| rows * w;
        for (column, w) in [
            (&mut self.t, 1),
            (&mut self.q, n),
            (&mut self.q_meas, n),
            (&mut self.x_ref, 6),
            (&mut self.x, 6),
            (&mut self.pos_err_mm, 1),
            (&mut self.rot_err_deg, 1),
            (&mut self.tau, n),
            (&mut self.force, 6),
            (&mut self.s, 6),
            (&mut self.robust_force, 6),
            (&mut self.lyapunov, 1),
            (&mut self.tau_meas, n),
            (&mut self.tau_pred, n),
            (&mut self.contact_force, 1),
            (&mut self.contact_depth, 1),
            (&mut self.sigma_min, 1),
            (&mut self.excitation, 1),
            (&mut self.estimates, n_est),
            (&mut self.load_cell, 6),
        ] {
            column.reserve_exact(width(w));
        }
        self.torque_saturated.reserve_exact(rows);
        self.robust_saturated.reserve_exact(rows);
        self.est_frozen.reserve_exact(rows);
        self.carrying.reserve_exact(rows);
    }

    /// Whether `other` holds the same numbers bit for bit in every column and the same
    /// counts (a NaN equals the same NaN): the determinism check of a rerun, stricter than
    /// comparing the CSV text (rounded to 7 digits) and without formatting either record.
    pub fn same_bits(&self, other: &Record) -> bool {
        fn bits(a: &[f64], b: &[f64]) -> bool {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        }
        // Every field by name: a column added to the record and not compared here is a
        // compile error.
        let Record {
            t,
            q,
            q_meas,
            q_ref,
            x_ref,
            x,
            pos_err_mm,
            rot_err_deg,
            tau,
            force,
            s,
            robust_force,
            lyapunov,
            torque_saturated,
            robust_saturated,
            estimates,
            n_est,
            est_frozen,
            excitation,
            tau_meas,
            tau_pred,
            contact_force,
            contact_depth,
            load_cell,
            sigma_min,
            carrying,
            controller_errors,
            diverged,
            nv,
        } = self;
        let columns = [
            (t, &other.t),
            (q, &other.q),
            (q_meas, &other.q_meas),
            (q_ref, &other.q_ref),
            (x_ref, &other.x_ref),
            (x, &other.x),
            (pos_err_mm, &other.pos_err_mm),
            (rot_err_deg, &other.rot_err_deg),
            (tau, &other.tau),
            (force, &other.force),
            (s, &other.s),
            (robust_force, &other.robust_force),
            (lyapunov, &other.lyapunov),
            (estimates, &other.estimates),
            (excitation, &other.excitation),
            (tau_meas, &other.tau_meas),
            (tau_pred, &other.tau_pred),
            (contact_force, &other.contact_force),
            (contact_depth, &other.contact_depth),
            (load_cell, &other.load_cell),
            (sigma_min, &other.sigma_min),
        ];
        let same_diverged = match (diverged, &other.diverged) {
            (None, None) => true,
            (Some((t, why)), Some((u, because))) => t.to_bits() == u.to_bits() && why == because,
            _ => false,
        };
        columns.iter().all(|(a, b)| bits(a, b))
            && *torque_saturated == other.torque_saturated
            && *robust_saturated == other.robust_saturated
            && *est_frozen == other.est_frozen
            && *carrying == other.carrying
            && (*n_est, *controller_errors, *nv) == (other.n_est, other.controller_errors, other.nv)
            && same_diverged
    }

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
        // About 13 bytes a value (`-1.234567e-3,`).
        out.reserve(self.len() * h.len() * 13);
        // Written in place (no String per value): a record is tens of thousands of rows.
        // `fmt::Write` into a String cannot fail. The `{:.6e}` columns through
        // `push_sci6` (the same bytes, about a third of the time: `crate::format`).
        let put = |out: &mut String, args: std::fmt::Arguments<'_>| {
            out.push(',');
            let _ = out.write_fmt(args);
        };
        for r in 0..self.len() {
            let _ = write!(out, "{:.6}", self.t[r]);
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
                for &x in &v[r * w..(r + 1) * w] {
                    out.push(',');
                    push_sci6(&mut out, x);
                }
            }
            put(&mut out, format_args!("{:.4}", self.pos_err_mm[r]));
            put(&mut out, format_args!("{:.4}", self.rot_err_deg[r]));
            out.push(',');
            push_sci6(&mut out, self.lyapunov[r]);
            put(&mut out, format_args!("{}", self.torque_saturated[r]));
            put(&mut out, format_args!("{}", self.robust_saturated[r]));
            put(&mut out, format_args!("{:.4}", self.contact_force[r]));
            out.push(',');
            push_sci6(&mut out, self.contact_depth[r]);
            put(&mut out, format_args!("{:.5}", self.sigma_min[r]));
            put(&mut out, format_args!("{}", u8::from(self.carrying[r])));
            out.push(',');
            push_sci6(&mut out, self.excitation.get(r).copied().unwrap_or(0.0));
            if self.n_est > 0 {
                for &x in &self.estimates[r * self.n_est..(r + 1) * self.n_est] {
                    out.push(',');
                    push_sci6(&mut out, x);
                }
            }
            out.push('\n');
        }
        out
    }
}

/// `[p; r]` with `r` the rotation vector of `x` nearest `near` among its equivalent
/// representations (see `rac_control::rotation_vector_near`).
fn pose6(x: &Se3, near: &Vector3<f64>) -> [f64; 6] {
    let r = rotation_vector_near(&x.rotation, near);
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
    let mut ik = IkWorkspace::new(model);
    for k in 0..ticks {
        let r = path.sample((k + 1) as f64 * period);
        ik.solve(model, tip, &r.pose, &mut q, 1e-9)?;
        out.extend_from_slice(&q);
    }
    Ok(out)
}

/// A tool path sampled at a run's control ticks, what every tick of a run reads of it: the
/// controller's reference at the tick, the pose at the end of its period and that pose as
/// the record's row (position and rotation vector, continuous along the path). Computed
/// once per path, period and duration ([`JointReference`] carries it), with the same calls
/// at the same times as a run would make, so a run that reads it records the same bits.
#[derive(Debug)]
struct ToolReference {
    /// `path.sample(t_k)`, `t_k = k·T`.
    at_tick: Vec<TaskReference>,
    /// `path.sample(t_k + T).pose`.
    at_end: Vec<Se3>,
    /// `at_end` as the record's `[p; r]`, `r` nearest the row before's (the principal log at
    /// the first).
    rows: Vec<[f64; 6]>,
}

impl ToolReference {
    fn of(path: &CartesianPath, period: f64, ticks: usize) -> Self {
        let (mut at_tick, mut at_end, mut rows) = (
            Vec::with_capacity(ticks),
            Vec::with_capacity(ticks),
            Vec::with_capacity(ticks),
        );
        let mut near = Vector3::zeros();
        for k in 0..ticks {
            let t = k as f64 * period;
            at_tick.push(path.sample(t));
            let end = path.sample(t + period).pose;
            if k == 0 {
                near = so3_log(&end.rotation);
            }
            let row = pose6(&end, &near);
            near = Vector3::new(row[3], row[4], row[5]);
            at_end.push(end);
            rows.push(row);
        }
        Self {
            at_tick,
            at_end,
            rows,
        }
    }
}

/// The joint reference of a tool path, computed once ([`joint_reference`]) and shared by
/// every run that follows the same path with the same robot kinematics, start, control
/// period and duration: the runs of a Monte Carlo study or of a sweep over controllers. Put
/// it in [`Scenario::joint_reference`] and [`Simulation::new`] copies it instead of solving
/// the IK again (one solve per control tick), after checking that it belongs to the
/// scenario; the record is the same bit for bit. It also carries the tool path sampled at
/// the ticks (the controller's reference, the pose at each period's end and the record's
/// rows of it), which the runs read instead of sampling the path and taking its rotation
/// vectors every tick (2 % of `verify --quick`'s time). Cloning shares both.
#[derive(Clone)]
pub struct JointReference {
    path: CartesianPath,
    q0: Vec<f64>,
    period: f64,
    ticks: usize,
    q: std::sync::Arc<[f64]>,
    /// The path at the ticks (shared like the positions).
    tool: std::sync::Arc<ToolReference>,
}

/// How far (m, rad) a joint reference's tool pose may be from its path's at the rows
/// [`Simulation::new`] checks: the IK converges to 1e-9, another robot's kinematics miss by
/// millimetres.
const REFERENCE_POSE_TOLERANCE: f64 = 1e-6;

impl JointReference {
    /// The reference of `sc`'s tool path on its true robot, at its control ticks.
    pub fn of(sc: &Scenario) -> Result<Self, Error> {
        let Tracking::Tool { path, .. } = &sc.tracking else {
            return Err(Error::Config(
                "a joint reference is the IK of a tool path: this scenario tracks joints".into(),
            ));
        };
        if !(sc.control_period > 0.0
            && sc.control_period.is_finite()
            && sc.duration > 0.0
            && sc.duration.is_finite())
        {
            return Err(Error::Config(
                "control period and duration must be positive".into(),
            ));
        }
        let tip = sc.truth.frame_id(&sc.tip)?;
        let ticks = sc.ticks();
        let q = joint_reference(&sc.truth, tip, path, &sc.q0, sc.control_period, ticks)?;
        Ok(Self {
            path: path.clone(),
            q0: sc.q0.clone(),
            period: sc.control_period,
            ticks,
            q: q.into(),
            tool: ToolReference::of(path, sc.control_period, ticks).into(),
        })
    }

    /// The joint positions, `nv` per control tick (the reference at the end of each period).
    pub fn positions(&self) -> &[f64] {
        &self.q
    }

    /// Number of control ticks.
    pub fn ticks(&self) -> usize {
        self.ticks
    }

    /// Whether this is the joint reference of `sc` (what [`Simulation::new`] checks): the
    /// same tool path, start, control period and number of ticks, and its first, middle
    /// and last rows put `sc`'s true robot's tool where the path does (the kinematics are
    /// the reference's). An error names what differs.
    pub fn belongs_to(&self, sc: &Scenario) -> Result<(), Error> {
        let Tracking::Tool { path, .. } = &sc.tracking else {
            return Err(Error::Config(
                "a joint reference was given, but the scenario tracks a joint trajectory".into(),
            ));
        };
        let tip = sc.truth.frame_id(&sc.tip)?;
        let ticks = sc.ticks();
        self.check(&sc.truth, tip, path, &sc.q0, sc.control_period, ticks)
    }

    fn check(
        &self,
        model: &Model,
        tip: FrameId,
        path: &CartesianPath,
        q0: &[f64],
        period: f64,
        ticks: usize,
    ) -> Result<(), Error> {
        let n = model.nv();
        let why = if self.period.to_bits() != period.to_bits() {
            Some(format!("period {} s, not {period} s", self.period))
        } else if self.ticks != ticks {
            Some(format!("{} ticks, not {ticks}", self.ticks))
        } else if self.q0 != q0 {
            Some("another start q0".into())
        } else if &self.path != path {
            Some("another tool path".into())
        } else if self.q.len() != ticks * n {
            Some(format!("{} joints, not {n}", self.q.len() / ticks.max(1)))
        } else {
            None
        };
        if let Some(why) = why {
            return Err(Error::Config(format!(
                "the scenario's joint reference was computed for {why}"
            )));
        }
        let mut kin = Data::new(model);
        for k in [0, ticks / 2, ticks.saturating_sub(1)]
            .into_iter()
            .take(ticks)
        {
            rac_kinematics::forward_kinematics(model, &mut kin, &self.q[k * n..(k + 1) * n])?;
            let e = pose_error(
                &path.sample((k + 1) as f64 * period).pose,
                kin.world_from_frame(tip),
            );
            // NaN-safe: a NaN deviation is refused too.
            let near = e.norm() <= REFERENCE_POSE_TOLERANCE;
            if !near {
                return Err(Error::Config(format!(
                    "the scenario's joint reference was computed for another robot: tick {k} \
                     puts the tool {:.3e} from the path",
                    e.norm()
                )));
            }
        }
        Ok(())
    }
}

impl std::fmt::Debug for JointReference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JointReference")
            .field("period", &self.period)
            .field("ticks", &self.ticks)
            .field("q0", &self.q0)
            .finish_non_exhaustive()
    }
}

#[derive(Clone)]
enum Est {
    None,
    Paper(Box<PaperEstimator>),
    Physical(Box<PhysicalEstimator>),
}

#[derive(Clone)]
enum Ctl {
    Task(Box<TaskController>),
    Joint(Box<JointComputedTorque>),
}

/// What one [`Simulation::step`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StepStatus {
    /// A tick was simulated and recorded; more remain.
    Running,
    /// The last tick was simulated: the run is complete.
    Finished,
    /// The plant left the physical envelope; the run ends (see [`Record::diverged`]).
    Diverged,
    /// Nothing was done: the run had already ended.
    Done,
}

/// A closed loop built once from a [`Scenario`] and advanced one control tick at a time.
///
/// Everything is allocated in [`Simulation::new`] (the record's columns included), so
/// [`Simulation::step`] does not allocate. Between steps the state can be read: the true
/// plant ([`Simulation::plant`]), the last measurements ([`Simulation::sensors`]), the
/// controller's diagnostics, the estimator's parameters and the record so far. Stepping to
/// the end gives the same record, bit for bit, as [`run`].
pub struct Simulation {
    sc: Scenario,
    tip: FrameId,
    ctl_tip: FrameId,
    substeps: usize,
    ticks: usize,
    k: usize,
    done: bool,
    plant: Plant,
    sensors: Sensors,
    ctl: Ctl,
    est: Est,
    /// Controller-model workspace for the paper estimator under joint tracking.
    ctl_data: rac_dynamics::Data,
    body: CollisionBody,
    other: Option<(CollisionBody, Data, PlacedShapes)>,
    kin: Data,
    qb: Vec<f64>,
    vb: Vec<f64>,
    ab: Vec<f64>,
    /// The second robot's `(q, q̇)` its placements and shapes were last computed at, and
    /// whether they are valid: a robot at rest is placed once, not at every stage.
    placed_state: (Vec<f64>, Vec<f64>),
    placed_valid: bool,
    qd: Vec<f64>,
    vd: Vec<f64>,
    ad: Vec<f64>,
    tau_pred: DVector<f64>,
    tau: DVector<f64>,
    /// The last recorded reference rotation vector (continuity of the record's orientation).
    rv_ref: Vector3<f64>,
    /// The tool path at the ticks (tool tracking): the shared reference's, or this run's.
    tool: Option<std::sync::Arc<ToolReference>>,
    /// The robots were near each other at the last plant step (its steps are refined).
    near: bool,
    /// The contacts of a refined step's first stage, for its later stages.
    anchors: ContactAnchors,
    /// The anchors of a refined step's piece before (swapped with `anchors` a piece).
    anchors_before: ContactAnchors,
    /// parry's scratch for the exact queries.
    narrow: NarrowPhase,
    /// The plant's state before a whole step tried near the other robot (restored when the
    /// step is taken again refined).
    q_save: DVector<f64>,
    v_save: DVector<f64>,
    /// Fault injection: the encoder reading with a glitch, the torque of the previous tick
    /// (held under jitter), the jitter's draws.
    q_glitch: Vec<f64>,
    tau_prev: DVector<f64>,
    fault_rng: rand_chacha::ChaCha8Rng,
    rec: Record,
}

impl std::fmt::Debug for Simulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("tick", &self.k)
            .field("ticks", &self.ticks)
            .field("done", &self.done)
            .finish_non_exhaustive()
    }
}

/// What a physical estimator gives the controller: its bodies, with its friction and
/// wrench estimates when it has them (`ModelSource::Estimated`), else its bodies alone.
pub fn physical_model_source(p: &PhysicalEstimator) -> ModelSource<'_> {
    match p.friction() {
        Some((damping, coulomb)) => ModelSource::Estimated {
            bodies: p.bodies(),
            damping,
            coulomb,
            wrench: p.wrench(),
        },
        None => ModelSource::Inertias(p.bodies()),
    }
}

impl Simulation {
    /// Builds the loop: checks the scenario, computes the joint reference (IK along a tool
    /// path; copied from [`Scenario::joint_reference`] when the scenario carries it),
    /// allocates the plant, sensors, controller, estimator and record.
    pub fn new(sc: &Scenario) -> Result<Self, Error> {
        let n = sc.truth.nv();
        if sc.q0.len() != n || sc.controller_model.nv() != n {
            return Err(Error::Config(
                "q0 and the controller model must match the plant".into(),
            ));
        }
        if !(sc.control_period > 0.0
            && sc.duration > 0.0
            && sc.control_period.is_finite()
            && sc.duration.is_finite())
        {
            return Err(Error::Config(
                "control period and duration must be positive".into(),
            ));
        }
        if !(sc.plant.dt > 0.0 && sc.plant.dt.is_finite()) {
            return Err(Error::Config("the plant step must be positive".into()));
        }
        for f in &sc.faults {
            f.validate(n)?;
        }
        if let Some(intr) = &sc.intruder {
            let nb = intr.model.nv();
            for (i, m) in intr.moves.iter().enumerate() {
                if m.from.len() != nb || m.to.len() != nb {
                    return Err(Error::Config(format!(
                        "intruder move {i}: from/to have {}/{} values, its model has {nb} joints",
                        m.from.len(),
                        m.to.len()
                    )));
                }
                if !(m.from.iter().chain(&m.to).all(|x| x.is_finite())
                    && m.t0.is_finite()
                    && m.t1.is_finite()
                    && m.t1 >= m.t0)
                {
                    return Err(Error::Config(format!(
                        "intruder move {i}: needs finite joint values and t0 <= t1 (finite)"
                    )));
                }
            }
        }
        let tip = sc.truth.frame_id(&sc.tip)?;
        let ctl_tip = sc.controller_model.frame_id(&sc.tip)?;
        let loaded = match &sc.payload {
            Some((p, _, _)) => sc.truth.clone().with_payload(tip, p)?,
            None => sc.truth.clone(),
        };
        // The plant step divides the control period exactly (≤ the configured step), so the
        // torque is held for exactly one period and every measurement is taken once per period.
        // Under tick jitter a period is split at the drawn delay instead ([`Simulation::step`]).
        let substeps = ((sc.control_period / sc.plant.dt).ceil() as usize).max(1);
        let mut plant_cfg = sc.plant.clone();
        plant_cfg.dt = sc.control_period / substeps as f64;
        let plant = Plant::new(&sc.truth, &loaded, &sc.q0, plant_cfg)?;
        let sensors = Sensors::new(n, sc.sensors.clone(), sc.seed ^ 0x5EED);
        let ctl = match &sc.tracking {
            Tracking::Tool { law, state, .. } => Ctl::Task(Box::new(TaskController::new(
                &sc.controller_model,
                ctl_tip,
                ControllerConfig {
                    law: law.clone(),
                    task: sc.task,
                    torque_limits: sc.torque_limits,
                    state: *state,
                },
            )?)),
            Tracking::Joint { trajectory, kp, kd } => {
                if trajectory.centre.len() != n {
                    return Err(Error::Config(format!(
                        "the joint trajectory has {} joints, the plant {n}",
                        trajectory.centre.len()
                    )));
                }
                Ctl::Joint(Box::new(JointComputedTorque::new(
                    &sc.controller_model,
                    *kp,
                    *kd,
                )?))
            }
        };
        let est = match &sc.estimator {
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
        let ticks = sc.ticks();
        let mut rec = Record {
            nv: n,
            n_est,
            ..Default::default()
        };
        rec.reserve_rows(ticks);
        let tool =
            match (&sc.tracking, &sc.joint_reference) {
                (_, Some(r)) => Some(r.tool.clone()),
                (Tracking::Tool { path, .. }, None) => Some(std::sync::Arc::new(
                    ToolReference::of(path, sc.control_period, ticks),
                )),
                (Tracking::Joint { .. }, None) => None,
            };
        rec.q_ref = match (&sc.tracking, &sc.joint_reference) {
            (_, Some(r)) => {
                r.belongs_to(sc)?;
                r.positions().to_vec()
            }
            (Tracking::Tool { path, .. }, None) => {
                joint_reference(&sc.truth, tip, path, &sc.q0, sc.control_period, ticks)?
            }
            (Tracking::Joint { trajectory, .. }, None) => {
                let mut out = Vec::with_capacity(ticks * n);
                let (mut q, mut v, mut a) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
                for k in 0..ticks {
                    trajectory.sample((k + 1) as f64 * sc.control_period, &mut q, &mut v, &mut a);
                    out.extend_from_slice(&q);
                }
                out
            }
        };
        let body = CollisionBody::from_model(
            &sc.truth,
            sc.intruder.as_ref().map_or(0.05, |i| i.capsule_radius),
        );
        let nb = sc.intruder.as_ref().map_or(0, |i| i.model.nv());
        let other = sc.intruder.as_ref().map(|i| {
            let body = CollisionBody::from_model(&i.model, i.capsule_radius);
            let placed = PlacedShapes {
                poses: Vec::with_capacity(body.shapes.len()),
                ..Default::default()
            };
            (body, Data::new(&i.model), placed)
        });
        let anchor_pairs = body.shapes.len() * other.as_ref().map_or(0, |(b, _, _)| b.shapes.len());
        Ok(Self {
            tip,
            ctl_tip,
            substeps,
            ticks,
            k: 0,
            done: ticks == 0,
            plant,
            sensors,
            ctl,
            est,
            ctl_data: rac_dynamics::Data::new(&sc.controller_model),
            body,
            other,
            kin: Data::new(&sc.truth),
            qb: vec![0.0; nb],
            vb: vec![0.0; nb],
            ab: vec![0.0; nb],
            placed_state: (vec![0.0; nb], vec![0.0; nb]),
            placed_valid: false,
            qd: vec![0.0; n],
            vd: vec![0.0; n],
            ad: vec![0.0; n],
            tau_pred: DVector::zeros(n),
            tau: DVector::zeros(n),
            rv_ref: Vector3::zeros(),
            tool,
            near: false,
            anchors: ContactAnchors::with_capacity(anchor_pairs),
            anchors_before: ContactAnchors::with_capacity(anchor_pairs),
            narrow: NarrowPhase::default(),
            q_save: DVector::zeros(n),
            v_save: DVector::zeros(n),
            q_glitch: vec![0.0; n],
            tau_prev: DVector::zeros(n),
            fault_rng: rand::SeedableRng::seed_from_u64(sc.seed ^ 0xFA17),
            rec,
            sc: sc.clone(),
        })
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.sc
    }

    /// Ticks simulated so far.
    pub fn tick(&self) -> usize {
        self.k
    }

    /// Ticks of the whole run (`duration / control_period`, rounded).
    pub fn ticks(&self) -> usize {
        self.ticks
    }

    /// Simulated time (s): the end of the last simulated tick.
    pub fn time(&self) -> f64 {
        self.k as f64 * self.sc.control_period
    }

    /// Whether the run has ended (complete or diverged).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The true plant (state `q`, `v`, payload switch).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The sensors, holding the last tick's measurements (`q`, `v`, `tau`).
    pub fn sensors(&self) -> &Sensors {
        &self.sensors
    }

    /// The task-space controller (its diagnostics, task-space bundle), under tool tracking.
    pub fn controller(&self) -> Option<&TaskController> {
        match &self.ctl {
            Ctl::Task(c) => Some(c),
            Ctl::Joint(_) => None,
        }
    }

    /// The torque applied during the last tick (after limits).
    pub fn torque(&self) -> &DVector<f64> {
        &self.tau
    }

    /// The estimator's current parameters (empty without an estimator).
    pub fn estimates(&self) -> &[f64] {
        match &self.est {
            Est::None => &[],
            Est::Paper(p) => p.parameters().as_slice(),
            Est::Physical(p) => p.parameters().as_slice(),
        }
    }

    /// The physical estimator, if that is the one running.
    pub fn physical_estimator(&self) -> Option<&PhysicalEstimator> {
        match &self.est {
            Est::Physical(p) => Some(p),
            _ => None,
        }
    }

    /// The paper estimator, if that is the one running.
    pub fn paper_estimator(&self) -> Option<&PaperEstimator> {
        match &self.est {
            Est::Paper(p) => Some(p),
            _ => None,
        }
    }

    /// The record so far.
    pub fn record(&self) -> &Record {
        &self.rec
    }

    /// A copy of this simulation from its next tick on, with `faults` in place of its
    /// scenario's: it continues the run of the scenario with `faults`, bit for bit, as long
    /// as no fault of either list has reached a tick simulated already ([`Fault::reached`]),
    /// which is checked. For fault studies: the run without the fault is simulated up to
    /// the fault once, and each faulty run continues from there instead of from the start.
    /// The copy has room for the rest of the run (its record's columns), so its steps do not
    /// allocate either; parry's scratch is fresh (it carries nothing from one query to the
    /// next).
    ///
    /// # Errors
    /// [`Error::Config`] when a fault of either list has reached a simulated tick (naming
    /// it), or when a new fault is invalid for the robot; `self` is unchanged.
    pub fn fork_with_faults(&self, faults: &[Fault]) -> Result<Simulation, Error> {
        let period = self.sc.control_period;
        for f in faults {
            f.validate(self.plant.model().nv())?;
        }
        if let Some(last) = self.k.checked_sub(1)
            && let Some(f) = self
                .sc
                .faults
                .iter()
                .chain(faults)
                .find(|f| f.reached(last, period))
        {
            return Err(Error::Config(format!(
                "cannot fork at tick {} ({} s): the fault {} (from {} s) acted already",
                self.k,
                self.time(),
                f.name(),
                f.start()
            )));
        }
        let mut sc = self.sc.clone();
        sc.faults = faults.to_vec();
        Ok(self.copy_with(sc))
    }

    /// A copy of this simulation from its next tick on, with `payload` (inertia in the tool
    /// frame, pick and release times; `None`: no payload) in place of its scenario's: it
    /// continues the run of the scenario with that payload, bit for bit, as long as neither
    /// payload's pick has been reached at a tick simulated already, which is checked (until
    /// the pick nothing in a run depends on the payload). For studies with and without a
    /// payload: the part before the pick is simulated once. As with [`Self::fork_with_faults`],
    /// the copy's steps do not allocate.
    ///
    /// # Errors
    /// [`Error::Config`] when a simulated tick started at or after either payload's pick time
    /// (or a pick time is NaN); the model's error when the payload's inertia cannot be
    /// attached; `self` is unchanged either way.
    pub fn fork_with_payload(
        &self,
        payload: Option<(Inertia, f64, f64)>,
    ) -> Result<Simulation, Error> {
        let loaded = match &payload {
            Some((p, _, _)) => self.sc.truth.clone().with_payload(self.tip, p)?,
            None => self.sc.truth.clone(),
        };
        if let Some(last) = self.k.checked_sub(1) {
            let t = last as f64 * self.sc.control_period;
            for (p, whose) in [(&self.sc.payload, "the run's"), (&payload, "the new")] {
                // Reached, or a NaN pick (never reached, but nothing to stand behind).
                if let Some((_, pick, _)) = p
                    && (t >= *pick || pick.is_nan())
                {
                    return Err(Error::Config(format!(
                        "cannot fork at tick {} ({} s) with another payload: {whose} payload's pick at {pick} s was reached",
                        self.k,
                        self.time(),
                    )));
                }
            }
        }
        let mut sc = self.sc.clone();
        sc.payload = payload;
        let mut sim = self.copy_with(sc);
        sim.plant.replace_loaded(loaded);
        Ok(sim)
    }

    /// Every field of this simulation copied, with `sc` as its scenario: a fresh parry
    /// scratch and the record's room reserved for the rest of the run.
    fn copy_with(&self, sc: Scenario) -> Simulation {
        Simulation {
            sc,
            tip: self.tip,
            ctl_tip: self.ctl_tip,
            substeps: self.substeps,
            ticks: self.ticks,
            k: self.k,
            done: self.done,
            plant: self.plant.clone(),
            sensors: self.sensors.clone(),
            ctl: self.ctl.clone(),
            est: self.est.clone(),
            ctl_data: self.ctl_data.clone(),
            body: self.body.clone(),
            other: self.other.clone(),
            kin: self.kin.clone(),
            qb: self.qb.clone(),
            vb: self.vb.clone(),
            ab: self.ab.clone(),
            placed_state: self.placed_state.clone(),
            placed_valid: self.placed_valid,
            qd: self.qd.clone(),
            vd: self.vd.clone(),
            ad: self.ad.clone(),
            tau_pred: self.tau_pred.clone(),
            tau: self.tau.clone(),
            rv_ref: self.rv_ref,
            tool: self.tool.clone(),
            near: self.near,
            anchors: self.anchors.copy_with_room(),
            anchors_before: self.anchors_before.copy_with_room(),
            narrow: NarrowPhase::default(),
            q_save: self.q_save.clone(),
            v_save: self.v_save.clone(),
            q_glitch: self.q_glitch.clone(),
            tau_prev: self.tau_prev.clone(),
            fault_rng: self.fault_rng.clone(),
            rec: {
                let mut rec = self.rec.clone();
                rec.reserve_rows(self.ticks.saturating_sub(self.k));
                rec
            },
        }
    }

    /// Ends the run and hands over its record.
    pub fn finish(self) -> Record {
        self.rec
    }

    /// Advances the closed loop by one control tick: sample the sensors, run the controller
    /// and the estimator, hold the torque over the plant substeps (contacts included), record
    /// the state reached at the end of the period. Errors only on a fault of the harness
    /// (a kinematics error); a plant that blows up is [`StepStatus::Diverged`].
    pub fn step(&mut self) -> Result<StepStatus, Error> {
        if self.done {
            return Ok(StepStatus::Done);
        }
        let sc = &self.sc;
        let period = sc.control_period;
        let t = self.k as f64 * period;
        let rec = &mut self.rec;
        let k = self.k;
        let at = |a: f64| crate::faults::reached_at(k, period, a);
        let active =
            |a: f64, ticks: usize| at(a) && (k as f64) < (a / period).round() + ticks as f64;
        let once = |a: f64| active(a, 1);
        let dropped = sc
            .faults
            .iter()
            .any(|f| matches!(*f, Fault::PayloadDrop { at: a } if at(a)));
        if let Some((_, pick, release)) = sc.payload {
            self.plant
                .set_carrying(t >= pick && t < release && !dropped);
        }
        let dropout = sc
            .faults
            .iter()
            .any(|f| matches!(*f, Fault::Dropout { at: a, ticks } if active(a, ticks)));
        let missed = sc
            .faults
            .iter()
            .any(|f| matches!(*f, Fault::MissedTick { at: a } if once(a)));
        if !dropout {
            self.q_glitch.copy_from_slice(self.plant.q.as_slice());
            for f in &sc.faults {
                if let Fault::EncoderGlitch {
                    at: a,
                    ticks,
                    joint,
                    counts,
                } = *f
                    && active(a, ticks)
                {
                    let res = if sc.sensors.counts_per_rev > 0.0 {
                        2.0 * std::f64::consts::PI / sc.sensors.counts_per_rev
                    } else {
                        1e-6
                    };
                    self.q_glitch[joint] += counts * res;
                }
            }
            self.sensors
                .sample_motion(&self.q_glitch, self.plant.v.as_slice(), period);
        }
        self.tau_prev.copy_from(&self.tau);
        match (&mut self.ctl, &sc.tracking) {
            _ if missed => {}
            (Ctl::Task(ctl), Tracking::Tool { path, .. }) => {
                let reference: TaskReference =
                    match self.tool.as_ref().and_then(|r| r.at_tick.get(self.k)) {
                        Some(r) => *r,
                        None => path.sample(t),
                    };
                let paper_model: TaskSpaceModel;
                let source = match &self.est {
                    Est::None => ModelSource::Nominal,
                    Est::Paper(p) => {
                        paper_model = p.model();
                        ModelSource::Task(&paper_model)
                    }
                    Est::Physical(p) => physical_model_source(p),
                };
                match ctl.step(&self.sensors.q, &self.sensors.v, &reference, source) {
                    Ok(t) => self.tau.copy_from(t),
                    Err(_) => {
                        rec.controller_errors += 1;
                        self.tau.copy_from(ctl.torque());
                    }
                }
            }
            (Ctl::Joint(ctl), Tracking::Joint { trajectory, .. }) => {
                trajectory.sample(t, &mut self.qd, &mut self.vd, &mut self.ad);
                match ctl.step(
                    &self.sensors.q,
                    &self.sensors.v,
                    &self.qd,
                    &self.vd,
                    &self.ad,
                ) {
                    Ok(t) => self.tau.copy_from(t),
                    Err(_) => {
                        rec.controller_errors += 1;
                        self.tau.copy_from(ctl.torque());
                    }
                }
            }
            _ => unreachable!("the controller is built from the tracking mode"),
        }
        self.sensors.sample_torque(self.tau.as_slice());
        for f in &sc.faults {
            match *f {
                Fault::TorqueSpike {
                    at: a,
                    joint,
                    value,
                } if once(a) => self.sensors.tau[joint] = value,
                Fault::TorqueNan { at: a, joint } if once(a) => self.sensors.tau[joint] = f64::NAN,
                _ => {}
            }
        }
        let mut status_frozen = false;
        let mut excitation = 0.0;
        match &mut self.est {
            _ if missed => {}
            Est::None => {}
            Est::Paper(p) => {
                let ts = match &self.ctl {
                    Ctl::Task(c) => c.task_space(),
                    Ctl::Joint(_) => {
                        task_space(
                            &sc.controller_model,
                            &mut self.ctl_data,
                            self.ctl_tip,
                            &self.sensors.q,
                            &self.sensors.v,
                            &sc.task,
                        )?;
                        self.ctl_data.task_space()
                    }
                };
                let f = ts.j_inv.transpose() * Vector6::from_column_slice(&self.sensors.tau);
                let s = p.update(&ts.velocity, &f);
                status_frozen = s.update.frozen;
                excitation = s.excitation;
                rec.estimates.extend_from_slice(p.parameters().as_slice());
            }
            Est::Physical(p) => {
                let s = p.update(&self.sensors.q, &self.sensors.v, &self.sensors.tau)?;
                status_frozen = s.update.frozen;
                excitation = s.excitation;
                p.predicted_torque(&mut self.tau_pred);
                rec.estimates.extend_from_slice(p.parameters().as_slice());
            }
        }
        // Plant substeps with the torque held (zero-order hold).
        let mut report = crate::contact::ContactReport::default();
        let mut blew_up: Option<String> = None;
        // Jitter: the new torque takes effect `delay` s into the period. The period is then
        // split there, each part into equal plant steps of at most the configured one (the
        // previous torque held over the first part), so the delay is exact.
        let mut delay = 0.0;
        for f in &sc.faults {
            if let Fault::Jitter { to, fraction, .. } = *f
                && f.reached(k, period)
                && t < to
            {
                let u: f64 = rand::Rng::random_range(&mut self.fault_rng, 0.0..=2.0 * fraction);
                delay = u * period;
            }
        }
        let step_dt = self.plant.config().dt;
        let (held, fresh) = if delay > 0.0 {
            // The number of steps of at most `step_dt` in `span` (a part that is a whole
            // number of steps up to rounding takes that number).
            let steps = |span: f64| {
                if span > 0.0 {
                    ((span / step_dt - 1e-9).ceil() as usize).max(1)
                } else {
                    0
                }
            };
            (steps(delay), steps(period - delay))
        } else {
            (0, self.substeps)
        };
        for sub in 0..held + fresh {
            let (applied, ts, h) = if delay == 0.0 {
                (&self.tau, t + sub as f64 * step_dt, step_dt)
            } else if sub < held {
                let h = delay / held as f64;
                (&self.tau_prev, t + sub as f64 * h, h)
            } else {
                let h = (period - delay) / fresh as f64;
                (&self.tau, t + delay + (sub - held) as f64 * h, h)
            };
            match (&mut self.other, &sc.intruder) {
                (Some((obody, okin, placed)), Some(intr)) => {
                    let (qb, vb, ab) = (&mut self.qb, &mut self.vb, &mut self.ab);
                    let (placed_state, placed_valid) =
                        (&mut self.placed_state, &mut self.placed_valid);
                    // The second robot at time `at`: its placements and shapes (kept from
                    // the last call when its state has not changed, e.g. while at rest).
                    let mut place = |at: f64, okin: &mut Data, placed: &mut PlacedShapes| {
                        if let Some(m) = intr
                            .moves
                            .iter()
                            .rev()
                            .find(|m| at >= m.t0)
                            .or(intr.moves.first())
                        {
                            m.sample(at, qb, vb, ab);
                        }
                        if *placed_valid && placed_state.0 == *qb && placed_state.1 == *vb {
                            return;
                        }
                        rac_kinematics::forward_kinematics_unchecked(&intr.model, okin, qb);
                        rac_kinematics::velocities_unchecked(&intr.model, okin, vb);
                        obody.place_into(okin, &intr.world_from_base, placed);
                        placed_state.0.copy_from_slice(qb);
                        placed_state.1.copy_from_slice(vb);
                        *placed_valid = true;
                    };
                    let cfg = intr.contact;
                    let body = &self.body;
                    let mut last = crate::contact::ContactReport::default();
                    // Near (at the previous step): the whole step is tried first, with an
                    // exact contact query at every stage (parry at the first; at the later
                    // ones the direct side-to-rim solution for a pair that penetrated so at
                    // the first, `ContactStage::Tracking`, parry for every other pair),
                    // and kept when no contact begins or ends within it
                    // (`ContactEvents::smooth`). Else it is taken again from the same state
                    // as RK4 steps of at most CONTACT_STEP, because the penalty force jumps
                    // at the instant a contact begins (k·0 + c·δ̇) and has kinks (the clip at
                    // zero): an integrator across those is first-order. In a refined step
                    // parry runs at the first piece's first stage, and the later pieces'
                    // first stages track its side-to-rim pairs from the piece before
                    // (`ContactStage::Reanchoring`); a piece's last stage (the plant passes
                    // the piece's own `h` as its time) is exact as a whole step's later
                    // stages are, and its two middle stages move its first stage's contacts
                    // with the bodies (`contact_forces_from_anchors`).
                    let dt = h;
                    let tries: &[usize] = if self.near {
                        &[1, contact_pieces(dt)]
                    } else {
                        &[1]
                    };
                    let anchors = &mut self.anchors;
                    let anchors_before = &mut self.anchors_before;
                    let narrow = &mut self.narrow;
                    let mut stepped = Ok(());
                    let mut near = false;
                    for (attempt, &pieces) in tries.iter().enumerate() {
                        let last_try = attempt + 1 == tries.len();
                        // A tried whole step near the other robot: exact contacts at every
                        // stage, the first one recording which pairs are within ANCHOR_MARGIN.
                        let whole = self.near && pieces == 1;
                        if !last_try {
                            self.q_save.copy_from(&self.plant.q);
                            self.v_save.copy_from(&self.plant.v);
                        }
                        let h = dt / pieces as f64;
                        let refined = pieces > 1;
                        let mut events = ContactEvents::default();
                        // The strongest contact of this attempt (the period's report takes the
                        // kept attempt's).
                        let mut strongest = crate::contact::ContactReport::default();
                        // A Rosenbrock–W plant takes its refined steps with RK4
                        // (`CONTACT_STEP`); the other integrators keep their own.
                        let integrator = match self.plant.config().integrator {
                            crate::Integrator::RosenbrockW if refined => crate::Integrator::Rk4,
                            other => other,
                        };
                        for piece in 0..pieces {
                            let t0 = ts + piece as f64 * h;
                            // The piece before's anchors, for this piece's first stage.
                            std::mem::swap(anchors, anchors_before);
                            place(t0, okin, placed);
                            stepped = self.plant.step_with(
                                integrator,
                                h,
                                applied,
                                &mut |model, kin, stage, out| {
                                    if stage == 0.0 {
                                        // Apart by more than NEAR_MARGIN at the start of the
                                        // step: no contact can begin within it; no stage
                                        // needs the other robot.
                                        near =
                                            may_touch(model, kin, body, obody, placed, NEAR_MARGIN);
                                    } else if near {
                                        // The other robot where it is at this stage's time,
                                        // not held at the step's start.
                                        place(t0 + stage, okin, placed);
                                    }
                                    if !near {
                                        // Nothing at this stage, nor (the answer at the
                                        // first) at the step's later ones.
                                        last = crate::contact::ContactReport::default();
                                        return false;
                                    }
                                    let o = OtherRobot {
                                        model: &intr.model,
                                        kin: okin,
                                        world_from_base: &intr.world_from_base,
                                        body: obody,
                                        placed,
                                    };
                                    // Anchors are recorded at the first stage of a tried
                                    // or refined step and read by a refined step's middle
                                    // stages; every other stage asks parry.
                                    let first = stage == 0.0;
                                    last = if refined && stage != h && !first {
                                        contact_forces_from_anchors(
                                            model, kin, body, &o, &cfg, anchors, out,
                                        )
                                    } else if refined || whole {
                                        let anchoring = first;
                                        let stage = match (first, refined && piece > 0) {
                                            (true, true) => ContactStage::Reanchoring {
                                                previous: anchors_before,
                                                next: anchors,
                                            },
                                            (true, false) => ContactStage::Anchoring(anchors),
                                            _ => ContactStage::Tracking(anchors),
                                        };
                                        let r = contact_forces_at(
                                            model, kin, body, &o, &cfg, narrow, stage, out,
                                        );
                                        if anchoring {
                                            events.anchored = anchors.len();
                                        }
                                        r
                                    } else {
                                        contact_forces(model, kin, body, &o, &cfg, narrow, out)
                                    };
                                    events.see(stage, h, &last);
                                    true
                                },
                            );
                            if stepped.is_err() {
                                break;
                            }
                            if last.force > strongest.force {
                                strongest = last;
                            }
                        }
                        // Kept: the last try, or a whole step that began apart by more than
                        // NEAR_MARGIN or in which no contact began or ended.
                        if last_try || (stepped.is_ok() && (!near || events.smooth())) {
                            if strongest.force > report.force {
                                report = strongest;
                            }
                            break;
                        }
                        self.plant.q.copy_from(&self.q_save);
                        self.plant.v.copy_from(&self.v_save);
                    }
                    self.near = near;
                    if let Err(e) = stepped {
                        blew_up = Some(e.to_string());
                        break;
                    }
                }
                _ => {
                    if let Err(e) = self.plant.step_by(h, applied, &mut |_, _, _, _| false) {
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
            self.done = true;
            return Ok(StepStatus::Diverged);
        }
        // Record the state reached at the end of the period: the tool pose (its velocity is
        // not recorded, so the joints' velocities are not computed), placed in the plant's
        // own workspace, where the next period's first plant stage finds those placements.
        let x = self.plant.frame_placement(self.tip)?;
        let next_ref = match &sc.tracking {
            Tracking::Tool { path, .. } => {
                match self.tool.as_ref().and_then(|r| r.at_end.get(self.k)) {
                    Some(pose) => *pose,
                    None => path.sample(t + period).pose,
                }
            }
            Tracking::Joint { .. } => {
                // The tool pose of the joint reference at the end of the period (the
                // kinematics workspace is free again: `x` is a copy).
                let n = sc.truth.nv();
                let q_ref = &rec.q_ref[self.k * n..(self.k + 1) * n];
                rac_kinematics::forward_kinematics(&sc.truth, &mut self.kin, q_ref)?;
                *self.kin.world_from_frame(self.tip)
            }
        };
        let e = pose_error(&next_ref, &x);
        let (force, s, robust, lyapunov, torque_saturated, robust_saturated, sigma_min) =
            match &self.ctl {
                Ctl::Task(c) => {
                    let d = c.diagnostics();
                    (
                        d.force,
                        d.s,
                        d.robust_force,
                        d.lyapunov,
                        d.torque_saturated,
                        d.robust_saturated,
                        d.sigma_min,
                    )
                }
                Ctl::Joint(c) => {
                    let mut mask = 0u32;
                    for (i, j) in sc.controller_model.joints().iter().enumerate().take(32) {
                        if c.torque()[i].abs() >= j.limits.effort {
                            mask |= 1 << i;
                        }
                    }
                    (
                        Vector6::zeros(),
                        Vector6::zeros(),
                        Vector6::zeros(),
                        0.0,
                        mask,
                        0,
                        f64::NAN,
                    )
                }
            };
        rec.t.push(t + period);
        rec.q.extend_from_slice(self.plant.q.as_slice());
        rec.q_meas.extend_from_slice(&self.sensors.q);
        // Orientations as rotation vectors continuous along the reference: the reference's
        // nearest its previous sample (the principal log at the first), the tool's nearest
        // the reference's, so a tool pitch that crosses π does not flip the record.
        let xr = match self.tool.as_ref().and_then(|r| r.rows.get(self.k)) {
            Some(row) => *row,
            None => {
                if self.k == 0 {
                    self.rv_ref = so3_log(&next_ref.rotation);
                }
                pose6(&next_ref, &self.rv_ref)
            }
        };
        self.rv_ref = Vector3::new(xr[3], xr[4], xr[5]);
        rec.x_ref.extend_from_slice(&xr);
        rec.x.extend_from_slice(&pose6(&x, &self.rv_ref));
        rec.pos_err_mm
            .push(Vector3::new(e[0], e[1], e[2]).norm() * 1e3);
        rec.rot_err_deg
            .push(Vector3::new(e[3], e[4], e[5]).norm().to_degrees());
        rec.tau.extend_from_slice(self.tau.as_slice());
        rec.force.extend_from_slice(force.as_slice());
        rec.s.extend_from_slice(s.as_slice());
        rec.robust_force.extend_from_slice(robust.as_slice());
        rec.lyapunov.push(lyapunov);
        rec.torque_saturated.push(torque_saturated);
        rec.robust_saturated.push(robust_saturated);
        rec.est_frozen.push(status_frozen);
        rec.excitation.push(excitation);
        rec.tau_meas.extend_from_slice(&self.sensors.tau);
        rec.tau_pred.extend_from_slice(self.tau_pred.as_slice());
        rec.contact_force.push(report.force);
        rec.contact_depth.push(report.depth);
        let lc = self.sensors.sample_force(&Vector6::new(
            report.tool_force.x,
            report.tool_force.y,
            report.tool_force.z,
            0.0,
            0.0,
            0.0,
        ));
        rec.load_cell.extend_from_slice(lc.as_slice());
        rec.sigma_min.push(sigma_min);
        rec.carrying.push(self.plant.carrying());
        self.k += 1;
        // Divergence: far outside the joint ranges or speeds.
        let plant = &self.plant;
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
            self.done = true;
            return Ok(StepStatus::Diverged);
        }
        if self.k >= self.ticks {
            self.done = true;
            return Ok(StepStatus::Finished);
        }
        Ok(StepStatus::Running)
    }
}

/// What the contacts did over one plant step tried whole near the other robot.
#[derive(Default)]
struct ContactEvents {
    /// Pairs within `ANCHOR_MARGIN` at the first stage.
    anchored: usize,
    /// Pushing pairs (positive force) at the first stage.
    first: usize,
    /// Whether a later stage had another number of pushing pairs, or the last one another
    /// number of touching pairs.
    changed: bool,
}

impl ContactEvents {
    /// Notes the contacts of the stage at `stage` (s into a step of `h`).
    fn see(&mut self, stage: f64, h: f64, r: &crate::contact::ContactReport) {
        if stage == 0.0 {
            self.first = r.pushing;
        } else if r.pushing != self.first || (stage == h && r.pairs != self.first) {
            self.changed = true;
        }
    }
    /// No contact began or ended within the step: every pair within `ANCHOR_MARGIN` at its
    /// start was pushing then, and as many pushed at every stage and touched at its end.
    /// (Counts, not the pairs themselves: one pair ending as another begins within the same
    /// step would pass; the shapes move far less than their sizes in a step. Every stage
    /// queries the contacts exactly, so a contact that begins after the first stage shows at a later
    /// one; one that began and ended between two stages, about 0.27 ms apart, would need the
    /// shapes to close and part again by more than ANCHOR_MARGIN, some 4 m/s.)
    fn smooth(&self) -> bool {
        self.anchored == self.first && !self.changed
    }
}

/// Simulates the scenario: [`Simulation::new`], then [`Simulation::step`] until the run ends.
pub fn run(sc: &Scenario) -> Result<Record, Error> {
    let mut sim = Simulation::new(sc)?;
    while !sim.is_done() {
        sim.step()?;
    }
    Ok(sim.finish())
}

//! The task-space controllers: the paper's robust adaptive law (Eqs. 8–11, 14, 28), task-space
//! PD with the same feedback, and computed torque with a nominal model; plus actuator limits,
//! singularity handling and the safe output on bad measurements.

use nalgebra::{DVector, Matrix6, Vector6};
use rac_dynamics::{
    Data, TaskSpaceConfig, TaskSpaceModel, friction_torque, gravity, task_space, task_space_pair,
    task_space_without_coriolis,
};
use rac_kinematics::{FrameId, Inertia, Model};

use crate::error::Error;
use crate::gains::{FeedbackGain, RobustGains};
use crate::pose::{TaskReference, pose_error};

/// Where `M̂, Ĉ, Ĝ` come from at a tick.
#[derive(Clone, Copy, Debug)]
pub enum ModelSource<'a> {
    /// The controller's own (nominal) model.
    Nominal,
    /// An estimated model given by its body inertias (e.g. the physical estimator's); joint
    /// friction from the controller's model.
    Inertias(&'a [Inertia]),
    /// An estimated model given by its body inertias and joint friction (viscous `damping`
    /// N·m·s/rad and Coulomb `coulomb` N·m per joint, both ≥ 0; e.g. the physical estimator
    /// with friction columns).
    Estimated {
        /// Body inertias, one per joint.
        bodies: &'a [Inertia],
        /// Viscous friction per joint.
        damping: &'a [f64],
        /// Coulomb friction per joint.
        coulomb: &'a [f64],
        /// An estimated external wrench at the controlled frame (world-aligned
        /// `[force; moment]`, the wrench the drives must supply against the environment),
        /// fed forward by the robust adaptive law and by adaptation alone (`Law::RobustAdaptive`,
        /// `Law::Adaptive`; `rac_estimation`'s `WrenchEstimate`) and part of the discrete
        /// design's observer model; `None`: none.
        wrench: Option<&'a Vector6<f64>>,
    },
    /// Task-space terms given directly (e.g. the paper's per-axis estimates). They are the
    /// whole model: no joint friction is added to them.
    Task(&'a TaskSpaceModel),
}

impl<'a> ModelSource<'a> {
    fn bodies(&self) -> Option<&'a [Inertia]> {
        match *self {
            ModelSource::Inertias(b) | ModelSource::Estimated { bodies: b, .. } => Some(b),
            _ => None,
        }
    }
}

/// The control law.
#[derive(Clone, Debug, PartialEq)]
pub enum Law {
    /// `F = M̂ ẍ_eq + Ĉ ẋ_eq + Ĝ + K s + β(Δ+η) sat(s/Φ)` (the paper), with the model terms'
    /// feedback parts (`Λ̂ Λ_g ė`, `μ̂ Λ_g e`) and `K` on the nominal model and only the
    /// feed-forward on an estimate (see `compensation`), plus the joint friction feed-forward
    /// at the desired joint velocity.
    RobustAdaptive(RobustGains),
    /// The paper's law without its robust term: `F = M̂ ẍ_eq + Ĉ ẋ_eq + Ĝ + K s` (only
    /// `lambda_g` and `k` of the gains are used). With an estimated model this is adaptation
    /// alone, the ablation that isolates what the robust term adds.
    Adaptive(RobustGains),
    /// `F = K s` (+ `Ĝ` when `gravity_compensation`), with the same `K`, `Λ_g` as given.
    TaskPd {
        /// The gains (only `lambda_g` and `k` are used).
        gains: RobustGains,
        /// Add the model's task gravity force.
        gravity_compensation: bool,
    },
    /// `F = M̂ (ẍ_d + K_v ė + K_p e) + Ĉ ẋ + Ĝ`.
    ComputedTorque {
        /// Position gains (1/s²).
        kp: Vector6<f64>,
        /// Velocity gains (1/s).
        kv: Vector6<f64>,
    },
}

/// Which joint velocity the law acts on.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum StateEstimate {
    /// The measured `q̇` as given to `step` (e.g. a drive's filtered encoder difference).
    #[default]
    Measured,
    /// The discrete-time design's observer: the controller's model (friction included)
    /// integrated over the last period from the last tick's estimate under the torque held
    /// since, corrected by the measured position, `q̇̂_k = q̇_sim + (q_k − q_sim)/T` (RK4,
    /// steps ≤ [`OBSERVER_STEP`]); then predicted `delay_ticks` periods ahead under the
    /// torque in flight, to the instant the new torque takes effect. With the exact model the
    /// estimate is the true velocity to integration accuracy; a force error ΔF on the model
    /// puts it off by about `(T/2) M̂⁻¹ ΔF`, from the last period only (the correction
    /// forgets older errors); an estimated environment wrench
    /// (`ModelSource::Estimated { wrench: Some(ŵ), .. }`) is part of the model, as `−Jᵀ ŵ` at
    /// the last tick's pose, held over the period. The measured `q̇` is used on the first
    /// tick, after a rejected one and when the result is not finite or not plausible
    /// (`docs/paper.md`, "The discrete design").
    Reconstructed {
        /// Control period T (s).
        period: f64,
        /// Whole periods between the sample and the instant the torque takes effect.
        delay_ticks: usize,
    },
}

/// Settings of a [`TaskController`].
#[derive(Clone, Debug)]
pub struct ControllerConfig {
    /// The law and its gains.
    pub law: Law,
    /// Singularity handling of the task-space transformation.
    pub task: TaskSpaceConfig,
    /// Clamp each joint torque to the model's effort limit.
    pub torque_limits: bool,
    /// The state the law acts on.
    pub state: StateEstimate,
}

/// What one tick computed, besides the torque.
#[derive(Clone, Debug, Default)]
pub struct Diagnostics {
    /// Pose error `e`.
    pub e: Vector6<f64>,
    /// `ė = ẋ_d − ẋ`.
    pub e_dot: Vector6<f64>,
    /// Sliding variable `s = ė + Λ_g e`.
    pub s: Vector6<f64>,
    /// `V = ½ sᵀ M̂ s` (Eq. 6, with the model the law used).
    pub lyapunov: f64,
    /// Task force `F`.
    pub force: Vector6<f64>,
    /// The robust term `F_s2`.
    pub robust_force: Vector6<f64>,
    /// Axes whose robust term is saturated (`|s_k/Φ_k| ≥ 1`), as a bit mask.
    pub robust_saturated: u8,
    /// Joints whose torque was clamped to the effort limit, as a bit mask (first 32).
    pub torque_saturated: u32,
    /// Smallest singular value of `J` (see `TaskSpaceConfig`).
    pub sigma_min: f64,
    /// Whether the damped inverse was used.
    pub damped: bool,
    /// The tick was rejected and the torque is the safe output (gravity hold or zero), not
    /// the law's.
    pub safe_output: bool,
    /// The joint velocity the law acted on: the measured one, or the reconstruction
    /// ([`StateEstimate::Reconstructed`]).
    pub velocity: [f64; 6],
}

/// A task-space controller for one tip frame, with its workspace allocated once.
#[derive(Clone, Debug)]
pub struct TaskController {
    model: Model,
    data: Data,
    /// Workspace of the estimated model (`ModelSource::Inertias`).
    est_data: Data,
    tip: FrameId,
    cfg: ControllerConfig,
    tau: DVector<f64>,
    diag: Diagnostics,
    /// The last configuration that passed the checks (for the gravity hold after a tick
    /// whose `q` cannot be used).
    last_q: Option<[f64; 6]>,
    /// Workspace of the state reconstruction's forward dynamics.
    pred_data: Data,
    /// The measured `q` of the previous tick when that tick was accepted (reconstruction).
    prev_q: Option<[f64; 6]>,
    /// The reconstructed state of this tick.
    rec_q: [f64; 6],
    rec_v: [f64; 6],
    /// The observer's velocity at the previous accepted tick.
    obs_v: [f64; 6],
    /// The joint torque the estimated environment wrench exerts over the last period,
    /// `−Jᵀ ŵ` at the last tick's pose (zero without a wrench estimate): part of the
    /// observer's model.
    obs_ext: [f64; 6],
}

fn check_len(what: &'static str, x: &[f64], n: usize) -> Result<(), Error> {
    if x.len() == n {
        Ok(())
    } else {
        Err(Error::Dimension {
            what,
            expected: n,
            got: x.len(),
        })
    }
}

impl TaskController {
    /// A controller of frame `tip` of `model` (its nominal model, cloned).
    pub fn new(model: &Model, tip: FrameId, cfg: ControllerConfig) -> Result<Self, Error> {
        if model.nv() != 6 {
            return Err(Error::Config(format!(
                "the task-space law needs a 6-dof arm, this one has {}",
                model.nv()
            )));
        }
        let frame = model
            .frames()
            .get(tip.0)
            .ok_or_else(|| Error::Config(format!("no frame #{}", tip.0)))?;
        if frame.parent.is_none() {
            return Err(rac_dynamics::Error::FrameOnBase(frame.name.clone()).into());
        }
        if let Law::RobustAdaptive(g) | Law::Adaptive(g) | Law::TaskPd { gains: g, .. } = &cfg.law {
            g.validate()?;
        }
        cfg.task.validate()?;
        if let StateEstimate::Reconstructed {
            period,
            delay_ticks,
        } = cfg.state
            && !(period.is_finite()
                && period > 0.0
                && delay_ticks <= crate::sampled::MAX_DELAY_TICKS)
        {
            return Err(Error::Config(format!(
                "state reconstruction needs a positive period (got {period} s) and at most {} ticks of delay (got {delay_ticks})",
                crate::sampled::MAX_DELAY_TICKS
            )));
        }
        if let Law::ComputedTorque { kp, kv } = &cfg.law
            && !kp
                .iter()
                .chain(kv.iter())
                .all(|x| x.is_finite() && *x >= 0.0)
        {
            return Err(Error::Config(
                "computed torque: kp and kv must be finite and >= 0".into(),
            ));
        }
        Ok(Self {
            model: model.clone(),
            data: Data::new(model),
            est_data: Data::new(model),
            tip,
            cfg,
            tau: DVector::zeros(6),
            diag: Diagnostics::default(),
            last_q: None,
            pred_data: Data::new(model),
            prev_q: None,
            rec_q: [0.0; 6],
            rec_v: [0.0; 6],
            obs_v: [0.0; 6],
            obs_ext: [0.0; 6],
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The last torque: the law's after an `Ok` tick, the safe torque after a rejected one
    /// ([`Diagnostics::safe_output`] says which).
    pub fn torque(&self) -> &DVector<f64> {
        &self.tau
    }

    /// The last diagnostics.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// The controller's model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The task-space bundle of the last tick (its `J`, `J⁻¹`, `ẋ`, placement…).
    pub fn task_space(&self) -> &rac_dynamics::TaskSpace {
        self.data.task_space()
    }

    /// The safe torque after a rejected tick: the gravity hold at `q` when it can be used,
    /// else at the last configuration that could, else zero. Returns the fallback's name.
    fn hold(&mut self, q: &[f64]) -> &'static str {
        // The next tick cannot difference against this one.
        self.prev_q = None;
        let usable = q.len() == 6 && q.iter().all(|x| x.is_finite()) && self.plausible_q(q);
        let at: Option<[f64; 6]> = if usable {
            let mut a = [0.0; 6];
            a.copy_from_slice(q);
            Some(a)
        } else {
            self.last_q
        };
        self.diag = Diagnostics {
            safe_output: true,
            ..Default::default()
        };
        let held = match at {
            Some(a) => match gravity(&self.model, &mut self.data, &a) {
                Ok(g) if g.iter().all(|x| x.is_finite()) => {
                    self.tau.copy_from(g);
                    true
                }
                _ => false,
            },
            None => false,
        };
        if held {
            if usable {
                "gravity hold"
            } else {
                "gravity hold at the last valid q"
            }
        } else {
            self.tau.as_mut_slice().fill(0.0);
            "zero"
        }
    }

    fn safe_output(&mut self, q: &[f64], what: &'static str) -> Error {
        let fallback = self.hold(q);
        tracing::warn!(what, fallback, "controller input rejected");
        Error::NonFinite { what, fallback }
    }

    /// `q` within 1 rad of every joint's range (unlimited joints: 1e3 rad).
    fn plausible_q(&self, q: &[f64]) -> bool {
        self.model.joints().iter().zip(q).all(|(j, x)| {
            let l = &j.limits;
            if l.lower.is_finite() && l.upper.is_finite() && l.lower < l.upper {
                (l.lower - 1.0..=l.upper + 1.0).contains(x)
            } else {
                x.abs() <= 1e3
            }
        })
    }

    /// `q̇` below 10× every joint's velocity limit (unlimited: 1e3 rad/s).
    fn plausible_v(&self, v: &[f64]) -> bool {
        self.model.joints().iter().zip(v).all(|(j, x)| {
            let vmax = if j.limits.velocity > 0.0 {
                10.0 * j.limits.velocity
            } else {
                1e3
            };
            x.abs() <= vmax
        })
    }

    /// The state the law acts on this tick ([`StateEstimate`]): the measurement, or the
    /// reconstruction when there is an accepted previous tick and its result is finite and
    /// plausible (else the measurement).
    fn state_for_law(&mut self, q: &[f64; 6], v: &[f64]) -> ([f64; 6], [f64; 6]) {
        let mut measured_v = [0.0; 6];
        measured_v.copy_from_slice(v);
        let StateEstimate::Reconstructed {
            period: t,
            delay_ticks,
        } = self.cfg.state
        else {
            return (*q, measured_v);
        };
        let Some(prev) = self.prev_q else {
            self.obs_v = measured_v;
            return (*q, measured_v);
        };
        // Predict: the model from the last tick's state under the torque held since.
        let Some((q_sim, v_sim)) = self.integrate(&prev, &self.obs_v.clone(), t) else {
            return (*q, measured_v);
        };
        // Correct with the measured position: the velocity error that put the prediction
        // off by Δq over the period is Δq/T.
        for i in 0..6 {
            self.rec_v[i] = v_sim[i] + (q[i] - q_sim[i]) / t;
        }
        self.rec_q = *q;
        if delay_ticks > 0 {
            let (q0, v0) = (self.rec_q, self.rec_v);
            match self.integrate(&q0, &v0, delay_ticks as f64 * t) {
                Some((qd, vd)) => (self.rec_q, self.rec_v) = (qd, vd),
                None => return (*q, measured_v),
            }
        }
        let finite = self.rec_q.iter().chain(&self.rec_v).all(|x| x.is_finite());
        if finite && self.plausible_v(&self.rec_v) && self.plausible_q(&self.rec_q) {
            (self.rec_q, self.rec_v)
        } else {
            (*q, measured_v)
        }
    }

    /// The controller's model (with its friction) from `(q, v)` over `span` seconds under
    /// the torque of the last tick, held: RK4 with steps of at most [`OBSERVER_STEP`].
    fn integrate(&mut self, q: &[f64; 6], v: &[f64; 6], span: f64) -> Option<([f64; 6], [f64; 6])> {
        let n = (span / OBSERVER_STEP).ceil().max(1.0) as usize;
        let h = span / n as f64;
        let (mut q, mut v) = (*q, *v);
        for _ in 0..n {
            let k1 = self.model_accel(&q, &v)?;
            let (q2, v2) = (add(&q, &v, 0.5 * h), add(&v, &k1, 0.5 * h));
            let k2 = self.model_accel(&q2, &v2)?;
            let (q3, v3) = (add(&q, &v2, 0.5 * h), add(&v, &k2, 0.5 * h));
            let k3 = self.model_accel(&q3, &v3)?;
            let (q4, v4) = (add(&q, &v3, h), add(&v, &k3, h));
            let k4 = self.model_accel(&q4, &v4)?;
            for i in 0..6 {
                q[i] += h / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
                v[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        Some((q, v))
    }

    /// `q̈ = M̂⁻¹(τ_{k−1} − ĥ(q, v) − τ̂_f(v))` with the controller's model.
    fn model_accel(&mut self, q: &[f64; 6], v: &[f64; 6]) -> Option<[f64; 6]> {
        let mut tau = [0.0; 6];
        for (i, j) in self.model.joints().iter().enumerate() {
            tau[i] = self.tau[i] + self.obs_ext[i] - friction_torque(j.damping, j.friction, v[i]);
        }
        let a = rac_dynamics::aba(&self.model, &mut self.pred_data, q, v, &tau).ok()?;
        let mut out = [0.0; 6];
        out.copy_from_slice(a.as_slice());
        out.iter().all(|x| x.is_finite()).then_some(out)
    }

    /// One control tick from measured `q`, `q̇` (length 6) and the reference. Returns the
    /// joint torque (also in [`TaskController::torque`]).
    pub fn step(
        &mut self,
        q: &[f64],
        v: &[f64],
        reference: &TaskReference,
        source: ModelSource<'_>,
    ) -> Result<&DVector<f64>, Error> {
        for (what, x) in [("q", q), ("v", v)] {
            if let Err(e) = check_len(what, x, 6) {
                let fallback = self.hold(q);
                tracing::warn!(what, fallback, "controller input has the wrong length");
                return Err(e);
            }
        }
        if !q.iter().all(|x| x.is_finite()) {
            return Err(self.safe_output(q, "q"));
        }
        if !v.iter().all(|x| x.is_finite()) {
            return Err(self.safe_output(q, "v"));
        }
        if !reference.is_finite() {
            return Err(self.safe_output(q, "reference"));
        }
        if !self.plausible_q(q) {
            let fallback = self.hold(q);
            return Err(Error::Implausible {
                what: "q (more than 1 rad outside a joint's range)",
                fallback,
            });
        }
        if !self.plausible_v(v) {
            let fallback = self.hold(q);
            return Err(Error::Implausible {
                what: "v (faster than 10x a joint's velocity limit)",
                fallback,
            });
        }
        if let ModelSource::Estimated {
            damping, coulomb, ..
        } = source
            && !(damping.len() == 6
                && coulomb.len() == 6
                && damping
                    .iter()
                    .chain(coulomb)
                    .all(|x| x.is_finite() && *x >= 0.0))
        {
            return Err(self.safe_output(q, "model friction (6 finite values >= 0 each)"));
        }
        if let ModelSource::Estimated {
            wrench: Some(w), ..
        } = source
            && !w.as_slice().iter().all(|x| x.is_finite())
        {
            return Err(self.safe_output(q, "model wrench (6 finite values)"));
        }
        if let Some(b) = source.bodies()
            && !b.iter().all(|i| {
                i.mass.is_finite()
                    && i.mass >= 0.0
                    && i.com.as_slice().iter().all(|x| x.is_finite())
                    && i.rot_inertia.as_slice().iter().all(|x| x.is_finite())
            })
        {
            return Err(self.safe_output(q, "model inertias"));
        }
        let mut measured_q = [0.0; 6];
        measured_q.copy_from_slice(q);
        // The observer's model includes the environment's wrench when there is an estimate
        // of it: the drives push against a contact (`ŵ` is fed forward), and a model
        // without the contact would read that push as acceleration.
        self.obs_ext = [0.0; 6];
        if let (
            ModelSource::Estimated {
                wrench: Some(w), ..
            },
            StateEstimate::Reconstructed { .. },
            Some(_),
        ) = (source, self.cfg.state, self.prev_q)
        {
            let ext = -(self.data.task_space().jacobian.transpose() * w);
            self.obs_ext.copy_from_slice(ext.as_slice());
        }
        let (q_use, v_use) = self.state_for_law(&measured_q, v);
        let (q, v) = (&q_use[..], &v_use[..]);
        // The nominal bundle always: its J, pose and twist, and the nominal Λ̂, μ̂ that
        // shape every feedback term. An estimated model enters only the feedforward.
        // With an estimate, its bundle shares the nominal one's kinematics and J⁻¹.
        let computed = match source.bodies() {
            Some(b) => task_space_pair(
                &self.model,
                b,
                &mut self.data,
                &mut self.est_data,
                self.tip,
                q,
                v,
                &self.cfg.task,
            ),
            // A task-space PD reads no velocity-product term (`K s` and `Ĝ` take `J`, `Λ̂`,
            // `p̂` and `ĝ`): its bundle skips `C`, `J̇` and `μ`, the same numbers otherwise.
            None if matches!(self.cfg.law, Law::TaskPd { .. }) => task_space_without_coriolis(
                &self.model,
                &mut self.data,
                self.tip,
                q,
                v,
                &self.cfg.task,
            )
            .map(|_| ()),
            None => {
                task_space(&self.model, &mut self.data, self.tip, q, v, &self.cfg.task).map(|_| ())
            }
        };
        if let Err(e) = computed {
            self.hold(q);
            return Err(e.into());
        }
        let mut last = [0.0; 6];
        last.copy_from_slice(q);
        self.last_q = Some(last);
        let t = self.data.task_space();
        let nominal = t.model();
        // The law's model, borrowed (a task-space model is 78 numbers: no copy per tick).
        let estimated;
        let m = match source {
            ModelSource::Task(tm) => tm,
            ModelSource::Inertias(_) | ModelSource::Estimated { .. } => {
                estimated = self.est_data.task_space().model();
                &estimated
            }
            ModelSource::Nominal => &nominal,
        };
        let e = pose_error(&reference.pose, &t.placement);
        let xdot = t.velocity;
        let e_dot = reference.twist - xdot;
        let (force, s, robust, robust_sat) = match &self.cfg.law {
            Law::RobustAdaptive(g) => {
                let s = e_dot + g.lambda_g.component_mul(&e);
                let k = feedback(&g.k, &t.lambda);
                let mut robust = Vector6::zeros();
                let mut sat_mask = 0u8;
                for i in 0..6 {
                    let r = s[i] / g.phi[i];
                    if r.abs() >= 1.0 {
                        sat_mask |= 1 << i;
                    }
                    robust[i] = g.beta * (g.delta[i] + g.eta) * crate::sat(r);
                }
                let f =
                    compensation(m, &nominal, reference, &g.lambda_g, &e, &e_dot) + k * s + robust;
                (f, s, robust, sat_mask)
            }
            Law::Adaptive(g) => {
                let s = e_dot + g.lambda_g.component_mul(&e);
                let k = feedback(&g.k, &t.lambda);
                let f = compensation(m, &nominal, reference, &g.lambda_g, &e, &e_dot) + k * s;
                (f, s, Vector6::zeros(), 0)
            }
            Law::TaskPd {
                gains,
                gravity_compensation,
            } => {
                let s = e_dot + gains.lambda_g.component_mul(&e);
                let k = feedback(&gains.k, &t.lambda);
                let mut f = k * s;
                if *gravity_compensation {
                    f += m.p;
                }
                (f, s, Vector6::zeros(), 0)
            }
            Law::ComputedTorque { kp, kv } => {
                let acc = reference.accel + kv.component_mul(&e_dot) + kp.component_mul(&e);
                let f = m.lambda * acc + m.mu * xdot + m.p;
                (f, e_dot, Vector6::zeros(), 0)
            }
        };
        // The estimated external wrench, fed forward like the model's `Ĝ` (the paper's
        // law has it inside `Ĝ`: its per-axis `G_k` absorbs a constant task force).
        let mut force = force;
        if let ModelSource::Estimated {
            wrench: Some(w), ..
        } = source
            && matches!(self.cfg.law, Law::RobustAdaptive(_) | Law::Adaptive(_))
        {
            force += w;
        }
        let (sigma, damped) = (t.sigma_min, t.damped);
        let lyapunov = 0.5 * s.dot(&(m.lambda * s));
        // Gravity in joint space: `τ = Jᵀ(F − p̂) + ĝ(q)`. Equal to `Jᵀ F` wherever `J` is
        // invertible (`p̂ = J⁻ᵀ ĝ`); at and near singularities, where the damped inverse
        // makes `Jᵀ p̂ ≠ ĝ`, it keeps a resting arm on pure gravity compensation. With the
        // paper's task-space estimates (`ModelSource::Task`) there is no joint-space `ĝ`:
        // `τ = Jᵀ F`.
        let gravity_in_law = !matches!(
            self.cfg.law,
            Law::TaskPd {
                gravity_compensation: false,
                ..
            }
        );
        if gravity_in_law && !matches!(source, ModelSource::Task(_)) {
            let f_no_g = force - m.p;
            t.jacobian.tr_mul_to(&f_no_g, &mut self.tau);
            self.tau += match source.bodies() {
                Some(_) => self.est_data.gravity(),
                None => self.data.gravity(),
            };
        } else {
            t.jacobian.tr_mul_to(&force, &mut self.tau);
        }
        // Friction feedforward of the model-based laws, at the desired joint velocity
        // `q̇_d = J⁻¹ ẋ_d` (no measured velocity: the steep Coulomb slope would feed the
        // velocity noise back): `τ += b q̇_d + F tanh(q̇_d / v_s)`.
        let model_based = matches!(
            self.cfg.law,
            Law::RobustAdaptive(_) | Law::Adaptive(_) | Law::ComputedTorque { .. }
        );
        if model_based && !matches!(source, ModelSource::Task(_)) {
            let qd = t.j_inv * reference.twist;
            for (i, j) in self.model.joints().iter().enumerate() {
                let (b, f) = match source {
                    ModelSource::Estimated {
                        damping, coulomb, ..
                    } => (damping[i], coulomb[i]),
                    _ => (j.damping, j.friction),
                };
                self.tau[i] += friction_torque(b, f, qd[i]);
            }
        }
        let mut torque_sat = 0u32;
        if self.cfg.torque_limits {
            for (i, j) in self.model.joints().iter().enumerate() {
                let lim = j.limits.effort;
                if self.tau[i].abs() > lim {
                    self.tau[i] = self.tau[i].clamp(-lim, lim);
                    if i < 32 {
                        torque_sat |= 1 << i;
                    }
                }
            }
        }
        self.diag = Diagnostics {
            e,
            e_dot,
            s,
            lyapunov,
            force,
            robust_force: robust,
            robust_saturated: robust_sat,
            torque_saturated: torque_sat,
            sigma_min: sigma,
            damped,
            safe_output: false,
            velocity: v_use,
        };
        if !self.tau.as_slice().iter().all(|x| x.is_finite()) {
            return Err(self.safe_output(q, "computed torque"));
        }
        self.prev_q = Some(measured_q);
        self.obs_v = v_use;
        Ok(&self.tau)
    }
}

/// `x + h·d`, componentwise.
fn add(x: &[f64; 6], d: &[f64; 6], h: f64) -> [f64; 6] {
    std::array::from_fn(|i| x[i] + h * d[i])
}

/// Longest step (s) of the discrete design's observer when it integrates the controller's
/// model over a period (RK4: the controller's smooth Coulomb friction is stiff, and RK4 is
/// stable for it at this step; rac-sim's plant takes 1 ms Rosenbrock–W steps instead).
pub const OBSERVER_STEP: f64 = 5e-4;

/// The model terms of the law, `M̂ ẍ_eq + Ĉ ẋ_eq + Ĝ` with `ẍ_eq = ẍ_d + Λ_g ė`,
/// `ẋ_eq = ẋ_d + Λ_g e`, split by what they are: the feedforward `M̂ ẍ_d + Ĉ ẋ_d + Ĝ`
/// with the law's model `m` (the estimate when there is one), and the feedback parts
/// `Λ̂ Λ_g ė + μ̂ Λ_g e` with the nominal model. The same as the paper's terms when `m` is
/// the nominal model; with an estimate, the loop's gains stay the ones the design derived
/// (an estimate that triples a wrist inertia, or the paper's diagonal per-axis inertia on a
/// coupled arm, would otherwise move a mode of the sampled loop past its stability limit;
/// `docs/paper.md`, "Feedback through the nominal model").
fn compensation(
    m: &TaskSpaceModel,
    nominal: &TaskSpaceModel,
    reference: &TaskReference,
    lambda_g: &Vector6<f64>,
    e: &Vector6<f64>,
    e_dot: &Vector6<f64>,
) -> Vector6<f64> {
    m.lambda * reference.accel
        + m.mu * reference.twist
        + m.p
        + nominal.lambda * lambda_g.component_mul(e_dot)
        + nominal.mu * lambda_g.component_mul(e)
}

/// `K` as a matrix: diagonal, or `ω·Λ` (inertia-shaped).
fn feedback(k: &FeedbackGain, lambda: &Matrix6<f64>) -> Matrix6<f64> {
    match k {
        FeedbackGain::Diagonal(d) => Matrix6::from_diagonal(d),
        FeedbackGain::InertiaShaped { omega } => lambda * *omega,
        FeedbackGain::InertiaShapedPlusDiagonal { omega, diagonal } => {
            lambda * *omega + Matrix6::from_diagonal(diagonal)
        }
    }
}

/// Joint-space PD `τ = K_p (q_d − q) + K_d (q̇_d − q̇)` (+ `g(q)`), with the same actuator
/// limits and safe output as [`TaskController`].
#[derive(Clone, Debug)]
pub struct JointPd {
    model: Model,
    data: Data,
    kp: Vec<f64>,
    kd: Vec<f64>,
    gravity_compensation: bool,
    tau: DVector<f64>,
}

impl JointPd {
    /// A joint PD with gains `kp`, `kd` (length nv, ≥ 0).
    pub fn new(
        model: &Model,
        kp: &[f64],
        kd: &[f64],
        gravity_compensation: bool,
    ) -> Result<Self, Error> {
        check_len("kp", kp, model.nv())?;
        check_len("kd", kd, model.nv())?;
        if kp.iter().chain(kd).any(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err(Error::Config(
                "joint PD gains must be finite and >= 0".into(),
            ));
        }
        Ok(Self {
            model: model.clone(),
            data: Data::new(model),
            kp: kp.to_vec(),
            kd: kd.to_vec(),
            gravity_compensation,
            tau: DVector::zeros(model.nv()),
        })
    }

    /// One tick.
    pub fn step(
        &mut self,
        q: &[f64],
        v: &[f64],
        q_d: &[f64],
        v_d: &[f64],
    ) -> Result<&DVector<f64>, Error> {
        let n = self.model.nv();
        let inputs = [("q", q), ("v", v), ("q_d", q_d), ("v_d", v_d)];
        check_joint_inputs(
            &inputs,
            n,
            (&self.model, &mut self.data, &mut self.tau),
            "joint PD input",
        )?;
        if self.gravity_compensation {
            let g = gravity(&self.model, &mut self.data, q)?;
            self.tau.copy_from(g);
        } else {
            self.tau.as_mut_slice().fill(0.0);
        }
        for i in 0..n {
            self.tau[i] += self.kp[i] * (q_d[i] - q[i]) + self.kd[i] * (v_d[i] - v[i]);
            let lim = self.model.joints()[i].limits.effort;
            self.tau[i] = self.tau[i].clamp(-lim, lim);
        }
        Ok(&self.tau)
    }
}

/// Joint-space computed torque on the controller's model,
/// `τ = M̂(q)(q̈_d + K_d (q̇_d − q̇) + K_p (q_d − q)) + ĉ(q, q̇) + ĝ(q)` (one RNEA), clamped to the
/// effort limits; the tracking controller of identification runs (exciting trajectories).
#[derive(Clone, Debug)]
pub struct JointComputedTorque {
    model: Model,
    data: Data,
    kp: f64,
    kd: f64,
    acc: Vec<f64>,
    tau: DVector<f64>,
}

impl JointComputedTorque {
    /// A controller with position gain `kp` (1/s²) and velocity gain `kd` (1/s), both ≥ 0.
    pub fn new(model: &Model, kp: f64, kd: f64) -> Result<Self, Error> {
        if !(kp.is_finite() && kp >= 0.0 && kd.is_finite() && kd >= 0.0) {
            return Err(Error::Config(format!(
                "joint computed torque: kp = {kp}, kd = {kd} must be finite and >= 0"
            )));
        }
        Ok(Self {
            model: model.clone(),
            data: Data::new(model),
            kp,
            kd,
            acc: vec![0.0; model.nv()],
            tau: DVector::zeros(model.nv()),
        })
    }

    /// The last torque.
    pub fn torque(&self) -> &DVector<f64> {
        &self.tau
    }

    /// One tick from measured `q`, `q̇` and the reference `(q_d, q̇_d, q̈_d)` (length nv each).
    /// On a non-finite input the output is the gravity hold (or zero) and an error.
    pub fn step(
        &mut self,
        q: &[f64],
        v: &[f64],
        q_d: &[f64],
        v_d: &[f64],
        a_d: &[f64],
    ) -> Result<&DVector<f64>, Error> {
        let n = self.model.nv();
        let inputs = [("q", q), ("v", v), ("q_d", q_d), ("v_d", v_d), ("a_d", a_d)];
        check_joint_inputs(
            &inputs,
            n,
            (&self.model, &mut self.data, &mut self.tau),
            "joint computed-torque input",
        )?;
        for i in 0..n {
            self.acc[i] = a_d[i] + self.kd * (v_d[i] - v[i]) + self.kp * (q_d[i] - q[i]);
        }
        // Finite inputs far beyond physics make RNEA's result non-finite: that is a rejected
        // tick too, answered with the safe output rather than the previous tick's torque.
        match rac_dynamics::rnea(&self.model, &mut self.data, q, v, &self.acc) {
            Ok(tau) => self.tau.copy_from(tau),
            Err(_) => {
                return Err(joint_safe_output(
                    &self.model,
                    &mut self.data,
                    q,
                    &mut self.tau,
                    "computed torque",
                ));
            }
        }
        for (i, j) in self.model.joints().iter().enumerate() {
            let lim = j.limits.effort;
            self.tau[i] = self.tau[i].clamp(-lim, lim);
        }
        Ok(&self.tau)
    }
}

/// The joint controllers' input checks: a wrong length is an error; a non-finite entry an
/// error with the safe output (gravity hold at `inputs[0]`, the measured `q`) in `tau`.
fn check_joint_inputs(
    inputs: &[(&'static str, &[f64])],
    n: usize,
    (model, data, tau): (&Model, &mut Data, &mut DVector<f64>),
    what: &'static str,
) -> Result<(), Error> {
    for (name, x) in inputs {
        check_len(name, x, n)?;
    }
    if inputs.iter().all(|(_, x)| x.iter().all(|v| v.is_finite())) {
        Ok(())
    } else {
        Err(joint_safe_output(model, data, inputs[0].1, tau, what))
    }
}

/// The joint controllers' safe output on a non-finite input: the gravity hold when `q` is
/// finite, else zero; the error says which.
fn joint_safe_output(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    tau: &mut DVector<f64>,
    what: &'static str,
) -> Error {
    tau.as_mut_slice().fill(0.0);
    let mut fallback = "zero";
    if q.iter().all(|x| x.is_finite())
        && let Ok(g) = gravity(model, data, q)
    {
        tau.copy_from(g);
        fallback = "gravity hold";
    }
    Error::NonFinite { what, fallback }
}

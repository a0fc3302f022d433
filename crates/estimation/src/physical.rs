//! The physically grounded estimator: `τ = Y(q, q̇, q̈) π` with rac-dynamics' regressor, on
//! pre-filtered signals, for all inertial parameters or for an unknown payload's ten.
//!
//! Signals: `q`, `q̇` and `τ` each pass through the same [`PreFilter`]; `q̈` is the filtered
//! derivative of `q̇`. The regressor is evaluated at the filtered state. (Filtering both sides
//! of a regression that is nonlinear in `q, q̇` is exact only in the limit of slow motion
//! compared with the filter; at 20 Hz on arm motions the error is small and it is the price of
//! never differentiating noisy signals twice.)
//!
//! Physical consistency: the least-squares box keeps each mass within `[0, m_max]` and the
//! other parameters within their boxes; the inertias handed to the controller
//! ([`PhysicalEstimator::bodies`]) are additionally projected onto physical ones (mass ≥ 0,
//! rotational inertia about the COM positive semi-definite and satisfying the triangle
//! inequality).

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Matrix6xX, Vector3, Vector6};
use rac_dynamics::{Data, body_torque_regressor, inertial_parameters, joint_torque_regressor};
use rac_kinematics::{FrameId, Inertia, Model};

use crate::eigen3::symmetric_eigen3;
use crate::error::{Error, all_finite, non_negative};
use crate::excitation::ExcitationMonitor;
use crate::filter::PreFilter;
use crate::least_squares::{LeastSquares, LeastSquaresConfig, UpdateStatus};
use crate::paper::EstimatorStatus;

/// Which parameters are unknown.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PhysicalMode {
    /// All 10·nv inertial parameters.
    Full {
        /// Each parameter may range over `nominal ± spread·(|nominal| + scale)` with `scale`
        /// 4 kg, 0.4 kg·m, 0.05 kg·m² by kind (room for a 4 kg payload 10 cm off any body);
        /// masses stay ≥ 0.
        spread: f64,
    },
    /// Only a payload rigidly attached to `frame` (ten parameters in that frame's joint
    /// frame); the rest of the model is the nominal one.
    Payload {
        /// The frame it is attached to.
        frame: FrameId,
        /// Largest payload mass (kg).
        mass_max: f64,
        /// Largest distance of its COM from the joint origin, per axis (m).
        com_max: f64,
    },
}

/// Settings of the [`PhysicalEstimator`].
#[derive(Clone, Debug)]
pub struct PhysicalEstimatorConfig {
    /// Sample period (s).
    pub dt: f64,
    /// Pre-filter cut-off (Hz).
    pub cutoff_hz: f64,
    /// Normalisation α.
    pub alpha: f64,
    /// Forgetting rate (1/s).
    pub forgetting: f64,
    /// Initial covariance.
    pub gamma0: f64,
    /// Covariance bound ρ_m.
    pub rho_max: f64,
    /// Excitation window (s).
    pub excitation_window: f64,
    /// Which parameters.
    pub mode: PhysicalMode,
    /// Also estimate joint friction, starting from the nominal model's: per joint a viscous
    /// `b_i ∈ [0, 50]` N·m·s/rad and a
    /// Coulomb `F_i ∈ [0, 30]` N·m with regressor columns `q̇_i` and `tanh(q̇_i / 0.02)`
    /// (the plant's smooth Coulomb law). Without them, friction is read as payload.
    pub friction: bool,
    /// Cut-off (Hz) of a first-order low-pass the velocity measurement has already been
    /// through (a drive's velocity estimate from encoder differences, e.g. rac-sim's 100 Hz).
    /// `q` and `τ` then pass through the same low-pass before the pre-filter, so that every
    /// signal of the regression carries the same delay. `None`: velocities are unfiltered.
    pub velocity_filter_hz: Option<f64>,
    /// Also estimate an external wrench at a frame (a contact, a push): see
    /// [`WrenchEstimate`]. `None`: every torque the model does not explain is read as
    /// payload (or friction).
    pub wrench: Option<WrenchEstimate>,
}

/// An external wrench `w` at `frame` (world-aligned `[force; moment]`, the frame Jacobian's
/// convention), estimated beside the parameters: the paper's per-axis constant force `G_k`
/// (Eq. 32) on the physical model, on its own time scale.
///
/// With `τ = Y π + Jᵀ(q) w` (`w` is the wrench the drives must supply against the
/// environment: minus the wrench the environment exerts on the robot), each sample's residual `r = τ_f − Y π̂` — the a-priori prediction error on
/// the pre-filtered signals — is read as a wrench, `w_r = (J Jᵀ + ε I)⁻¹ J r` (`ε` = 1e-9
/// of `tr(J Jᵀ)`: the least-squares wrench, defined at singular poses too), and
/// `ŵ ← ŵ + T/(τ_w + T)·(w_r − ŵ)`, each component clamped to ± its bound. The
/// least squares then regress on `τ_f − Jᵀ ŵ`, so that a contact is not learnt as payload.
/// Since the residual is already low-passed by the pre-filter, `ŵ` follows a step in the
/// external force with the pre-filter's lag plus `τ_w`: a disturbance observer on the
/// motor torques and the measured motion (no force sensor).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WrenchEstimate {
    /// The frame the wrench acts at.
    pub frame: FrameId,
    /// Time constant τ_w (s) of the estimate's smoothing; 0: the residual itself.
    pub time_constant: f64,
    /// Bound on each force component (N).
    pub max_force: f64,
    /// Bound on each moment component (N·m).
    pub max_moment: f64,
}

/// Joint-space least squares on the inertial parameters.
#[derive(Clone, Debug)]
pub struct PhysicalEstimator {
    nominal: Model,
    data: Data,
    q_filter: PreFilter,
    v_filter: PreFilter,
    tau_filter: PreFilter,
    ls: LeastSquares,
    monitor: ExcitationMonitor,
    gamma_t: DMatrix<f64>,
    target: Vec<f64>,
    q_f: Vec<f64>,
    v_f: Vec<f64>,
    a_f: Vec<f64>,
    bodies: Vec<Inertia>,
    payload_joint: Option<usize>,
    frame_placement: rac_kinematics::Se3,
    n_inertial: usize,
    com_limit: f64,
    /// Delay-matching filters for q and τ (see `velocity_filter_hz`).
    lag: Option<(PreFilter, PreFilter)>,
    /// The a-priori prediction of the last sample (parameters before its update).
    prior: DVector<f64>,
    /// Whether updates change the parameters (`false`: prediction only).
    adapting: bool,
    /// The external wrench estimate, when configured.
    wrench: Option<WrenchState>,
}

/// The state of a [`WrenchEstimate`].
#[derive(Clone, Debug)]
struct WrenchState {
    cfg: WrenchEstimate,
    /// `T/(τ_w + T)`.
    gain: f64,
    /// `J(q_f)` at the frame, 6 × nv.
    jacobian: Matrix6xX<f64>,
    /// `ŵ`.
    estimate: Vector6<f64>,
}

/// Projects ten parameters onto a physical rigid body whose COM lies within `com_limit` of
/// the origin per axis. (A small mass with a non-zero first moment would otherwise put the
/// COM arbitrarily far away and, through the parallel-axis term, create a huge inertia.)
pub fn physical_inertia(p: &[f64], com_limit: f64) -> Inertia {
    let mass = p[0].max(0.0);
    if mass < 1e-6 {
        return Inertia::zero();
    }
    let com = (Vector3::new(p[1], p[2], p[3]) / mass).map(|c| c.clamp(-com_limit, com_limit));
    let io = Matrix3::new(p[4], p[5], p[7], p[5], p[6], p[8], p[7], p[8], p[9]);
    let ic = io - (Matrix3::identity() * com.norm_squared() - com * com.transpose()) * mass;
    let (moments, axes) = symmetric_eigen3(&ic);
    let mut d = moments.map(|x| x.max(0.0));
    for k in 0..3 {
        let others = d[(k + 1) % 3] + d[(k + 2) % 3];
        if d[k] > others {
            d[k] = others;
        }
    }
    // `V D Vᵀ` as `ic + Σₖ (Dₖ − λₖ) vₖ vₖᵀ` over the moments the projection moved: the
    // same matrix, with a physical `ic` given back exactly and the others changed only along
    // the axes whose moments changed.
    let mut projected = ic;
    for k in 0..3 {
        let change = d[k] - moments[k];
        if change != 0.0 {
            let axis = axes.column(k);
            projected += axis * axis.transpose() * change;
        }
    }
    Inertia::new(mass, com, projected)
}

impl WrenchState {
    /// Moves `ŵ` towards the wrench that explains the a-priori error `τ_f − prior`; returns
    /// the change of `ŵ`.
    fn absorb(&mut self, tau_f: &[f64], prior: &DVector<f64>) -> Vector6<f64> {
        let j = &self.jacobian;
        let mut jjt = Matrix6::<f64>::zeros();
        let mut je = Vector6::<f64>::zeros();
        for c in 0..j.ncols() {
            let col = j.column(c);
            let e = tau_f[c] - prior[c];
            je += col * e;
            for a in 0..6 {
                for b in 0..6 {
                    jjt[(a, b)] += col[a] * col[b];
                }
            }
        }
        let eps = 1e-9 * jjt.trace().max(f64::MIN_POSITIVE);
        for a in 0..6 {
            jjt[(a, a)] += eps;
        }
        let Some(chol) = jjt.cholesky() else {
            return Vector6::zeros();
        };
        let innovation = chol.solve(&je);
        if !innovation.iter().all(|x| x.is_finite()) {
            return Vector6::zeros();
        }
        let before = self.estimate;
        for (i, x) in self.estimate.iter_mut().enumerate() {
            let bound = if i < 3 {
                self.cfg.max_force
            } else {
                self.cfg.max_moment
            };
            *x = (*x + self.gain * innovation[i]).clamp(-bound, bound);
        }
        self.estimate - before
    }
}

impl PhysicalEstimator {
    /// Builds the estimator for `nominal` (cloned; all buffers allocated here).
    pub fn new(nominal: &Model, cfg: &PhysicalEstimatorConfig) -> Result<Self, Error> {
        let n = nominal.nv();
        let (p, lower, upper, initial, payload_joint, frame_placement) = match cfg.mode {
            PhysicalMode::Full { spread } => {
                let pi = inertial_parameters(nominal);
                let scale = [4.0, 0.4, 0.4, 0.4, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05];
                let half: Vec<f64> = pi
                    .iter()
                    .enumerate()
                    .map(|(i, x)| spread * (x.abs() + scale[i % 10]))
                    .collect();
                let lower = pi
                    .iter()
                    .zip(&half)
                    .enumerate()
                    .map(|(i, (x, h))| if i % 10 == 0 { (x - h).max(0.0) } else { x - h })
                    .collect();
                let upper = pi.iter().zip(&half).map(|(x, h)| x + h).collect();
                (
                    10 * n,
                    lower,
                    upper,
                    pi.iter().copied().collect(),
                    None,
                    rac_kinematics::Se3::identity(),
                )
            }
            PhysicalMode::Payload {
                frame,
                mass_max,
                com_max,
            } => {
                let f = nominal
                    .frames()
                    .get(frame.0)
                    .ok_or_else(|| rac_kinematics::Error::UnknownFrame(format!("#{}", frame.0)))
                    .map_err(rac_dynamics::Error::from)?;
                let j = f
                    .parent
                    .ok_or_else(|| rac_dynamics::Error::FrameOnBase(f.name.clone()))?;
                // Bounds in the joint frame: mass, first moment m·c within m_max·com_max,
                // rotational inertia about the origin of a body of that size.
                let h = mass_max * com_max;
                // About the joint origin: the COM term m·|c|² plus a compact body's own
                // inertia (radius of gyration ≤ 0.1 m).
                let i_max = mass_max * (2.0 * com_max * com_max + 0.01);
                let lower = vec![0.0, -h, -h, -h, 0.0, -i_max, 0.0, -i_max, -i_max, 0.0];
                let upper = vec![mass_max, h, h, h, i_max, i_max, i_max, i_max, i_max, i_max];
                (
                    10,
                    lower,
                    upper,
                    vec![0.0; 10],
                    Some(j.0),
                    f.joint_from_frame,
                )
            }
        };
        let (mut lower, mut upper, mut initial): (Vec<f64>, Vec<f64>, Vec<f64>) =
            (lower, upper, initial);
        let n_inertial = p;
        let p = if cfg.friction {
            lower.extend(std::iter::repeat_n(0.0, 2 * n));
            upper.extend(std::iter::repeat_n(50.0, n));
            upper.extend(std::iter::repeat_n(30.0, n));
            // Start from the nominal model's friction (URDF `<dynamics>`), within the bounds.
            initial.extend(nominal.joints().iter().map(|j| j.damping.clamp(0.0, 50.0)));
            initial.extend(nominal.joints().iter().map(|j| j.friction.clamp(0.0, 30.0)));
            p + 2 * n
        } else {
            p
        };
        let ls = LeastSquares::new(LeastSquaresConfig {
            dt: cfg.dt,
            alpha: cfg.alpha,
            forgetting: cfg.forgetting,
            gamma0: cfg.gamma0,
            rho_max: cfg.rho_max,
            reset_below: None,
            lower,
            upper,
            initial,
        })?;
        let com_limit = match cfg.mode {
            PhysicalMode::Payload { com_max, .. } => com_max,
            PhysicalMode::Full { .. } => 1.0,
        };
        let lag = match cfg.velocity_filter_hz {
            Some(hz) => Some((
                PreFilter::new(n, hz, cfg.dt)?,
                PreFilter::new(n, hz, cfg.dt)?,
            )),
            None => None,
        };
        let wrench = match cfg.wrench {
            None => None,
            Some(w) => {
                nominal
                    .frames()
                    .get(w.frame.0)
                    .ok_or_else(|| rac_kinematics::Error::UnknownFrame(format!("#{}", w.frame.0)))
                    .map_err(rac_dynamics::Error::from)?;
                non_negative("wrench.time_constant", w.time_constant)?;
                non_negative("wrench.max_force", w.max_force)?;
                non_negative("wrench.max_moment", w.max_moment)?;
                Some(WrenchState {
                    cfg: w,
                    gain: cfg.dt / (w.time_constant + cfg.dt),
                    jacobian: Matrix6xX::zeros(n),
                    estimate: Vector6::zeros(),
                })
            }
        };
        Ok(Self {
            wrench,
            lag,
            n_inertial,
            com_limit,
            nominal: nominal.clone(),
            data: Data::new(nominal),
            q_filter: PreFilter::new(n, cfg.cutoff_hz, cfg.dt)?,
            v_filter: PreFilter::new(n, cfg.cutoff_hz, cfg.dt)?,
            tau_filter: PreFilter::new(n, cfg.cutoff_hz, cfg.dt)?,
            ls,
            monitor: ExcitationMonitor::new(p, cfg.excitation_window, cfg.dt)?,
            gamma_t: DMatrix::zeros(p, n),
            target: vec![0.0; n],
            q_f: vec![0.0; n],
            v_f: vec![0.0; n],
            a_f: vec![0.0; n],
            prior: DVector::zeros(n),
            adapting: true,
            bodies: nominal.body_inertias().to_vec(),
            payload_joint,
            frame_placement,
        })
    }

    /// One update from measured `q`, `q̇` and joint torques `τ` (length nv each).
    pub fn update(&mut self, q: &[f64], v: &[f64], tau: &[f64]) -> Result<EstimatorStatus, Error> {
        let n = self.nominal.nv();
        for (what, x) in [("q", q), ("v", v), ("tau", tau)] {
            if x.len() != n {
                return Err(Error::Dimension {
                    what,
                    expected: n,
                    got: x.len(),
                });
            }
        }
        let finite = all_finite(q) && all_finite(v) && all_finite(tau);
        if !finite || !self.plausible(q, v, tau) {
            // Checked before any filter sees the sample: a rejected sample changes nothing.
            let mut s = EstimatorStatus {
                excitation: self.monitor.level(),
                ..Default::default()
            };
            s.update.rejected = true;
            s.update.implausible = finite;
            if finite {
                tracing::warn!("physical estimator: implausible sample rejected");
            }
            return Ok(s);
        }
        match &mut self.lag {
            Some((lq, lt)) => {
                // The sensor's velocity is a backward difference (half a sample late) through
                // a first-order low-pass: delay q and τ alike.
                lq.step(q);
                lt.step(tau);
                self.q_filter.step(lq.value());
                self.tau_filter.step(lt.value());
            }
            None => {
                self.q_filter.step(q);
                self.tau_filter.step(tau);
            }
        }
        self.v_filter.step(v);
        self.q_f.copy_from_slice(self.q_filter.value());
        self.v_f.copy_from_slice(self.v_filter.value());
        self.a_f.copy_from_slice(self.v_filter.derivative());
        let tau_f = self.tau_filter.value();
        match self.payload_joint {
            None => {
                let y = joint_torque_regressor(
                    &self.nominal,
                    &mut self.data,
                    &self.q_f,
                    &self.v_f,
                    &self.a_f,
                )?;
                for r in 0..n {
                    for c in 0..10 * n {
                        self.gamma_t[(c, r)] = y[(r, c)];
                    }
                    self.target[r] = tau_f[r] - self.nominal.joints()[r].armature * self.a_f[r];
                }
            }
            Some(j) => {
                // The payload's columns and the known robot's torque from one set of passes.
                let y = body_torque_regressor(
                    &self.nominal,
                    &mut self.data,
                    &self.q_f,
                    &self.v_f,
                    &self.a_f,
                    rac_kinematics::JointId(j),
                )?;
                for r in 0..n {
                    for c in 0..10 {
                        self.gamma_t[(c, r)] = y[(r, c)];
                    }
                }
                let tau_nom = self.data.tau();
                for r in 0..n {
                    self.target[r] = tau_f[r] - tau_nom[r];
                }
            }
        }
        if self.gamma_t.nrows() > self.n_inertial {
            let k0 = self.n_inertial;
            for r in 0..n {
                self.gamma_t[(k0 + r, r)] = self.v_f[r];
                self.gamma_t[(k0 + n + r, r)] =
                    rac_dynamics::smooth_sign(self.v_f[r] / rac_dynamics::COULOMB_SPEED);
            }
        }
        self.monitor.update(&self.gamma_t);
        if let Some(w) = &mut self.wrench {
            // The regressor placed the joints at q_f but not the frames: place them (FK
            // again, the frames' only source).
            rac_kinematics::forward_kinematics_unchecked(
                &self.nominal,
                &mut self.data.kin,
                &self.q_f,
            );
            rac_kinematics::frame_jacobian_unchecked(
                &self.nominal,
                &self.data.kin,
                w.cfg.frame,
                &mut w.jacobian,
            );
            // The parameters regress on what the wrench estimate does not explain.
            for r in 0..n {
                self.target[r] -= w.jacobian.column(r).dot(&w.estimate);
            }
        }
        // A-priori: the parameters (and wrench) estimated up to the previous sample predict
        // this one.
        self.predict_into_prior();
        if !self.adapting {
            return Ok(EstimatorStatus {
                update: UpdateStatus::default(),
                excitation: self.monitor.level(),
            });
        }
        let wrench_before = self.wrench.as_ref().map(|w| w.estimate);
        if let Some(w) = &mut self.wrench {
            let change = w.absorb(self.tau_filter.value(), &self.prior);
            for r in 0..n {
                self.target[r] -= w.jacobian.column(r).dot(&change);
            }
        }
        let update = self.ls.update(&self.gamma_t, &self.target)?;
        if let (true, Some(w), Some(before)) = (update.rejected, &mut self.wrench, wrench_before) {
            // The parameters kept their values: so does the wrench estimate.
            w.estimate = before;
        }
        self.refresh_bodies();
        Ok(EstimatorStatus {
            update,
            excitation: self.monitor.level(),
        })
    }

    /// Whether a finite sample can be a measurement of this robot: every joint within 1 rad
    /// of its range, slower than 10× its velocity limit, with a torque below 1.5× its effort
    /// limit (a drive cannot apply more than its limit; the margin covers sensor noise and
    /// the limit stops; unlimited joints: 1e3 rad, 1e3 rad/s, 1e6 N·m). Beyond, it is a
    /// fault (a glitch, a spike, an overflow upstream) and would only poison the filters.
    fn plausible(&self, q: &[f64], v: &[f64], tau: &[f64]) -> bool {
        self.nominal.joints().iter().enumerate().all(|(i, j)| {
            let l = &j.limits;
            let (lo, hi) = if l.lower.is_finite() && l.upper.is_finite() && l.lower < l.upper {
                (l.lower - 1.0, l.upper + 1.0)
            } else {
                (-1e3, 1e3)
            };
            let vmax = if l.velocity > 0.0 {
                10.0 * l.velocity
            } else {
                1e3
            };
            let tmax = if l.effort > 0.0 { 1.5 * l.effort } else { 1e6 };
            (lo..=hi).contains(&q[i]) && v[i].abs() <= vmax && tau[i].abs() <= tmax
        })
    }

    fn predict_into_prior(&mut self) {
        let mut prior = std::mem::take(&mut self.prior);
        self.predicted_torque(&mut prior);
        self.prior = prior;
    }

    /// The **a-priori** torque prediction of the last sample (length nv): the parameters
    /// estimated up to the sample before predict it (Eq. 33's `τ_est`, Table 2), on the
    /// pre-filtered regression — so it predicts the pre-filtered torque; see
    /// [`PhysicalEstimator::filtered_torque`].
    pub fn a_priori_torque(&self) -> &DVector<f64> {
        &self.prior
    }

    /// Turns adaptation on or off. Off, [`PhysicalEstimator::update`] still filters, regresses
    /// and predicts ([`PhysicalEstimator::a_priori_torque`]) but leaves the parameters as they
    /// are — parameters frozen at the end of one test predict another (cross-validation).
    pub fn set_adapting(&mut self, on: bool) {
        self.adapting = on;
    }

    fn refresh_bodies(&mut self) {
        let th = self.ls.estimate();
        let mut p = [0.0; 10];
        match self.payload_joint {
            None => {
                for (i, b) in self.bodies.iter_mut().enumerate() {
                    p.copy_from_slice(&th.as_slice()[10 * i..10 * i + 10]);
                    *b = physical_inertia(&p, self.com_limit);
                }
            }
            Some(j) => {
                p.copy_from_slice(&th.as_slice()[..10]);
                self.bodies[j] =
                    self.nominal.body_inertias()[j].add(&physical_inertia(&p, self.com_limit));
            }
        }
    }

    /// The estimated bodies (projected onto physical ones), for
    /// `rac_dynamics::task_space_with_inertias`.
    pub fn bodies(&self) -> &[Inertia] {
        &self.bodies
    }

    /// The payload estimate expressed in its frame (payload mode), or `None`.
    pub fn payload(&self) -> Option<Inertia> {
        self.payload_joint?;
        let mut p = [0.0; 10];
        p.copy_from_slice(&self.ls.estimate().as_slice()[..10]);
        Some(physical_inertia(&p, self.com_limit).transformed(&self.frame_placement.inverse()))
    }

    /// The joint friction estimates `(viscous b_i, Coulomb F_i)`, each of length nv, when the
    /// estimator estimates friction (`PhysicalEstimatorConfig::friction`).
    pub fn friction(&self) -> Option<(&[f64], &[f64])> {
        let n = self.nominal.nv();
        let th = self.ls.estimate().as_slice();
        let k0 = self.n_inertial;
        (th.len() == k0 + 2 * n).then(|| (&th[k0..k0 + n], &th[k0 + n..]))
    }

    /// The external wrench estimate `ŵ` (world-aligned `[force; moment]` at the
    /// [`WrenchEstimate`]'s frame: the wrench the drives supply against the environment),
    /// when the estimator has one.
    pub fn wrench(&self) -> Option<&Vector6<f64>> {
        self.wrench.as_ref().map(|w| &w.estimate)
    }

    /// The raw parameter estimates.
    pub fn parameters(&self) -> &DVector<f64> {
        self.ls.estimate()
    }

    /// Predicted joint torques `Y π̂ (+ armature q̈)` at the last filtered state (length nv).
    pub fn predicted_torque(&self, out: &mut DVector<f64>) {
        let n = self.nominal.nv();
        let th = self.ls.estimate();
        for r in 0..n {
            let mut s = 0.0;
            for c in 0..self.gamma_t.nrows() {
                s += self.gamma_t[(c, r)] * th[c];
            }
            out[r] = s + self.target_offset(r);
        }
    }

    fn target_offset(&self, r: usize) -> f64 {
        // τ_f − target = the part of τ not explained by the estimated parameters.
        self.tau_filter.value()[r] - self.target[r]
    }

    /// The filtered torque the last update regressed on (length nv).
    pub fn filtered_torque(&self) -> &[f64] {
        self.tau_filter.value()
    }

    /// The underlying least-squares estimator.
    pub fn least_squares(&self) -> &LeastSquares {
        &self.ls
    }

    /// The status of the last update is in its return value; this is the excitation monitor.
    pub fn excitation(&self) -> &ExcitationMonitor {
        &self.monitor
    }

    /// An update status for a sample the caller chose to skip.
    pub fn skipped() -> UpdateStatus {
        UpdateStatus {
            rejected: true,
            ..Default::default()
        }
    }
}

/// Eq. 33 as `docs/paper.md` reads it: `RAE = Σ|τ_est − τ*| / Σ|τ* − mean(τ*)|`, `None` when
/// the measured signal is constant (or the lengths differ or are zero).
pub fn relative_absolute_error(estimated: &[f64], measured: &[f64]) -> Option<f64> {
    if estimated.len() != measured.len() || measured.is_empty() {
        return None;
    }
    let mean = measured.iter().sum::<f64>() / measured.len() as f64;
    let den: f64 = measured.iter().map(|m| (m - mean).abs()).sum();
    let num: f64 = estimated
        .iter()
        .zip(measured)
        .map(|(e, m)| (e - m).abs())
        .sum();
    (den > 0.0 && den.is_finite()).then(|| num / den)
}

//! The true robot: its own model (with or without the payload), friction, joint-limit stops,
//! contact forces, integrated with ABA by a Rosenbrock–W method (the default), RK4 or
//! semi-implicit Euler.
//!
//! Friction per joint: `τ_f = −(b q̇ + F_c tanh(q̇ / v_s))` with the URDF `<dynamics damping
//! friction>` values and `v_s` = 0.02 rad/s (a smooth Coulomb law: continuous, so the
//! integrator needs no event handling; it dissipates power for every `q̇ ≠ 0`). Joint limits:
//! outside `[lower, upper]` a spring–damper `τ = −k_l δ − d_l q̇` (k_l = 2e4 N·m/rad,
//! d_l = 200 N·m·s/rad) pushes back — the state is never clamped.
//!
//! **Why a linearly implicit integrator.** The smooth Coulomb law is steep at rest: its slope
//! `F_c / v_s` is 40–400 N·m·s/rad on the RV-4F, and `M⁻¹ D` has eigenvalues up to about
//! 3600 /s. RK4 is stable for `h λ < 2.79` only, so it needs steps under 0.77 ms, and at
//! 0.5 ms (`h λ = 1.8`) it damps that mode wrongly by a factor of almost two per step.
//! [`Integrator::RosenbrockW`] (ROS34PW2) treats the passive torques' Jacobian implicitly:
//! with `y = (q, q̇)`, `f = (q̇, a)` and `J = [[0, I], [−M⁻¹K, −M⁻¹D]]` (`D = ∂(−τ_f)/∂q̇`
//! per joint, the limit stops' `K` and `d_l` when beyond a limit), each stage solves
//! `(I − γhJ) u = r`, which is `(M + γh D + γ²h² K) z = M r_v − γh K r_q` for a 6-vector: one
//! CRBA and one `LᵀDL` factorisation per step (`M = M(qₙ)`, the step's start) and four
//! solves. A W-method keeps its order (3) with this approximate Jacobian (the inertial,
//! Coriolis, gravity and contact terms are left out of `J`, and the time dependence of the
//! contact forces with it); `crates/sim/tests/sim.rs` measures the order and the stability.
//! Four stages are the least a W-method of order 3 needs: with three, the order conditions
//! for an arbitrary Jacobian leave `bᵀΓΓ𝟙 = γ²/2 ≠ 0` (ROS3Pw, three stages, is third
//! order only with the exact Jacobian and measured second order with this one:
//! `docs/perf.md`).
//!
//! **Two of the four stages without ABA.** A stage needs only `M(qₙ) a` of its acceleration
//! `a = M(qᵢ)⁻¹ (τ − h(qᵢ, q̇ᵢ) + Jᵀf)`. The first two stages take `a` from ABA; the last two
//! predict it as `z`, on the line through the first two stages' accelerations at the stage's
//! time, and correct the prediction with the residual of the dynamics, one RNEA:
//! `M(qₙ) z + (τ − RNEA(qᵢ, q̇ᵢ, z))` (friction, limit stops and contact forces included), which
//! is `M(qₙ) a` up to `(M(qᵢ) − M(qₙ))(a − z)`, the product of an O(h) change of the mass matrix
//! and an O(h²) error of the line: an O(h³) error of the stage's derivative, within the
//! method's order. An RNEA on the stage's placements costs about 60 % of an ABA. Predicting
//! the second stage too (from the first alone, an O(h) line) brings the order down to about
//! 2.3, measured; the method as it is keeps the all-ABA errors to three digits
//! (`the_rosenbrock_plant_is_third_order_and_stable_where_rk4_is_not`: 3.476e-8 against
//! 3.474e-8 at 1 ms with a mild friction, 5.553e-6 both with the plant's own).

use nalgebra::DVector;
use rac_dynamics::{Data, aba_with_external_forces_from_placements, energy};
use rac_kinematics::{Force, Model, Se3};

use crate::Error;

/// External forces on the bodies, evaluated at the integrator stages from the model, its
/// kinematics (placements of joints and frames, and velocities, at the stage state) and the
/// stage's time since the start of the step (s: 0, dt/2, dt/2, dt for RK4; 0, 0.872 dt,
/// 0.732 dt, dt for the Rosenbrock–W method, so `dt` last for both; 0 for Euler); written
/// into the per-joint spatial forces (joint frames, pre-zeroed).
///
/// What it returns at a step's first stage says whether the step's later stages may have
/// forces: `false` (the simulator's answer while the robots are farther apart than a step can
/// close) and the later stages have none and are not asked, and the plant computes for them
/// only what the dynamics read — the joints' placements, not the frames' or the velocities.
/// The answer at a later stage is not read.
pub type ExternalForces<'a> =
    dyn FnMut(&Model, &rac_kinematics::Data, f64, &mut [Force]) -> bool + 'a;

/// Integration scheme of the plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Classical fourth-order Runge–Kutta.
    Rk4,
    /// Semi-implicit (symplectic) Euler: `v += a dt; q += v dt`.
    SemiImplicitEuler,
    /// The four-stage, third-order, L-stable Rosenbrock–W method ROS34PW2 (Rang and
    /// Angermann 2005) with the passive torques' Jacobian: friction's slope `D = ∂τ_f/∂q̇`
    /// and the limit stops' stiffness and damping, through `M + γh D + γ²h² K` (module doc).
    /// A W-method keeps its order with an approximate Jacobian (here: no inertial, Coriolis,
    /// gravity or contact terms), and it is stable at steps where RK4 is not.
    RosenbrockW,
}

/// Friction and limit-stop settings.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantConfig {
    /// Integration step (s); default 1 ms (one per 1 ms control period; the simulator
    /// divides the control period into equal steps of at most this).
    pub dt: f64,
    /// Scheme.
    pub integrator: Integrator,
    /// Apply the URDF friction (viscous + smooth Coulomb).
    pub friction: bool,
    /// Coulomb smoothing speed `v_s` (rad/s).
    pub coulomb_speed: f64,
    /// Limit-stop stiffness (N·m/rad).
    pub limit_stiffness: f64,
    /// Limit-stop damping (N·m·s/rad).
    pub limit_damping: f64,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            integrator: Integrator::RosenbrockW,
            friction: true,
            coulomb_speed: rac_dynamics::COULOMB_SPEED,
            limit_stiffness: 2e4,
            limit_damping: 200.0,
        }
    }
}

/// The simulated robot.
#[derive(Clone, Debug)]
pub struct Plant {
    unloaded: Model,
    loaded: Model,
    carrying: bool,
    data: Data,
    cfg: PlantConfig,
    /// Joint positions.
    pub q: DVector<f64>,
    /// Joint velocities.
    pub v: DVector<f64>,
    k: [DVector<f64>; 8],
    tmp_q: DVector<f64>,
    tmp_v: DVector<f64>,
    tau_total: DVector<f64>,
    forces: Vec<Force>,
    /// Rosenbrock: the diagonal `γh D + γ²h² K` and the stiffness `K` of the step.
    shift: Vec<f64>,
    stiffness: Vec<f64>,
    acc: DVector<f64>,
    /// Rosenbrock: the accelerations of the first two stages (ABA), the later stages'
    /// predicted accelerations and their dynamics residuals.
    exact: [DVector<f64>; 2],
    z: DVector<f64>,
    resid: DVector<f64>,
    /// The state `data`'s kinematics were placed at by [`Plant::frame_placement`] (joints
    /// and frames), and whether the payload was attached then: the next step's first stage,
    /// at the same state of the same model, reuses them. `None` once anything else used
    /// `data` or a step began.
    placed: Option<bool>,
    placed_q: DVector<f64>,
}

/// `out = M x` column by column: `out = M₀ x₀`, then `out += M_j x_j` in column order, the
/// operations (and so the numbers) of nalgebra's `mul_to`, whose general product for dynamic
/// sizes costs about 500 instructions a call on a 6 × 6 matrix. Six and seven joints (the
/// arms rac ships) take fixed-size arrays the compiler unrolls.
fn mass_times(m: &nalgebra::DMatrix<f64>, x: &DVector<f64>, out: &mut DVector<f64>) {
    let (m, x, o) = (m.as_slice(), x.as_slice(), out.as_mut_slice());
    let done = match o.len() {
        6 => mass_times_fixed::<6>(m, x, o),
        7 => mass_times_fixed::<7>(m, x, o),
        _ => false,
    };
    if !done {
        let n = o.len();
        for (j, (col, xj)) in m.chunks_exact(n.max(1)).zip(x).enumerate() {
            for (oi, mij) in o.iter_mut().zip(col) {
                *oi = if j == 0 { mij * xj } else { *oi + mij * xj };
            }
        }
    }
}

/// [`mass_times`] for `N` joints; `false` (nothing written) when the lengths are not `N`
/// and `N × N`.
#[inline]
fn mass_times_fixed<const N: usize>(m: &[f64], x: &[f64], o: &mut [f64]) -> bool {
    let (cols, _) = m.as_chunks::<N>();
    let (Some(cols), Ok(x), Ok(o)) = (
        cols.get(..N),
        <&[f64; N]>::try_from(x),
        <&mut [f64; N]>::try_from(o),
    ) else {
        return false;
    };
    let mut acc = [0.0; N];
    for (j, (col, xj)) in cols.iter().zip(x).enumerate() {
        for r in 0..N {
            acc[r] = if j == 0 {
                col[r] * xj
            } else {
                acc[r] + col[r] * xj
            };
        }
    }
    *o = acc;
    true
}

/// `y += a x` on the first `n` entries: nalgebra's `y.axpy(a, x, 1.0)` (`a x + 1·y`, the same numbers)
/// as a plain loop over the slices. nalgebra's strided loop is generic, so it compiles into
/// this crate with its per-entry index arithmetic, which the test profile (`cargo xtask
/// verify`'s) checks for overflow: the plant's stage loop ran 28 % slower for it there.
#[inline(always)]
fn add_scaled(y: &mut DVector<f64>, a: f64, x: &DVector<f64>, n: usize) {
    for (y, x) in y.as_mut_slice()[..n].iter_mut().zip(&x.as_slice()[..n]) {
        *y += a * x;
    }
}

/// `y = x` on the first `n` entries, as a slice copy: nalgebra's generic `copy_from` has
/// the same overflow-checked index arithmetic in the test profile as its `axpy`.
#[inline(always)]
fn copy_into(y: &mut DVector<f64>, x: &DVector<f64>, n: usize) {
    y.as_mut_slice()[..n].copy_from_slice(&x.as_slice()[..n]);
}

/// Stages of [`Integrator::RosenbrockW`].
const STAGES: usize = 4;

/// A Rosenbrock–W tableau in the transformed variables `uᵢ = Σⱼ Γᵢⱼ kⱼ`: `a = α Γ⁻¹`,
/// `c = diag(1/γ) − Γ⁻¹` (strictly lower), `mᵀ = bᵀ Γ⁻¹`, and the stage times `αᵢ = Σⱼ αᵢⱼ`.
struct Tableau {
    gamma: f64,
    alpha: [f64; STAGES],
    a: [[f64; STAGES]; STAGES],
    c: [[f64; STAGES]; STAGES],
    m: [f64; STAGES],
}

impl Tableau {
    /// The transformed tableau of `(α, Γ, b)` (`Γ` lower triangular with `γ` on its diagonal).
    fn transformed(
        alpha: [[f64; STAGES]; STAGES],
        gamma: [[f64; STAGES]; STAGES],
        b: [f64; STAGES],
    ) -> Self {
        // Γ⁻¹ by forward substitution, column by column.
        let mut inv = [[0.0; STAGES]; STAGES];
        for col in 0..STAGES {
            for i in 0..STAGES {
                let mut x = if i == col { 1.0 } else { 0.0 };
                for (j, row) in inv.iter().enumerate().take(i) {
                    x -= gamma[i][j] * row[col];
                }
                inv[i][col] = x / gamma[i][i];
            }
        }
        let mut a = [[0.0; STAGES]; STAGES];
        let mut c = [[0.0; STAGES]; STAGES];
        let mut m = [0.0; STAGES];
        let mut times = [0.0; STAGES];
        for i in 0..STAGES {
            for j in 0..STAGES {
                a[i][j] = (0..STAGES).map(|k| alpha[i][k] * inv[k][j]).sum();
                if j < i {
                    c[i][j] = -inv[i][j];
                }
            }
            m[i] = (0..STAGES).map(|k| b[k] * inv[k][i]).sum();
            times[i] = alpha[i].iter().sum();
        }
        Self {
            gamma: gamma[0][0],
            alpha: times,
            a,
            c,
            m,
        }
    }
}

/// ROS34PW2 (Rang and Angermann, BIT 45, 2005): order 3 for any Jacobian, L-stable,
/// stiffly accurate. The published 17-digit coefficients, rounded to 16. Its last stage's
/// time is `α₄ = 0 + 0 + 1`, exactly the step's end, which the simulator's contact handling
/// reads as the step's last stage (`stage == dt`).
#[allow(clippy::excessive_precision)]
static ROS34PW2: std::sync::LazyLock<Tableau> = std::sync::LazyLock::new(|| {
    let g = 4.358_665_215_084_590e-1;
    Tableau::transformed(
        [
            [0.0; 4],
            [8.717_330_430_169_180e-1, 0.0, 0.0, 0.0],
            [
                8.445_706_001_536_942e-1,
                -1.129_906_423_648_418e-1,
                0.0,
                0.0,
            ],
            [0.0, 0.0, 1.0, 0.0],
        ],
        [
            [g, 0.0, 0.0, 0.0],
            [-8.717_330_430_169_180e-1, g, 0.0, 0.0],
            [-9.033_805_701_304_408e-1, 5.418_067_238_809_533e-2, g, 0.0],
            [
                2.421_238_070_609_535e-1,
                -1.223_250_583_904_515,
                5.452_602_553_351_021e-1,
                g,
            ],
        ],
        [
            2.421_238_070_609_535e-1,
            -1.223_250_583_904_515,
            1.545_260_255_335_102,
            g,
        ],
    )
});

impl Plant {
    /// A plant of `model` (the truth) that may carry `loaded` (the same robot with the
    /// payload attached), starting at rest at `q0`.
    pub fn new(model: &Model, loaded: &Model, q0: &[f64], cfg: PlantConfig) -> Result<Self, Error> {
        if loaded.nv() != model.nv() || q0.len() != model.nv() {
            return Err(Error::Config(
                "plant models and q0 must have the same size".into(),
            ));
        }
        if !(cfg.dt > 0.0 && cfg.dt.is_finite()) {
            return Err(Error::Config(format!(
                "plant step {} must be positive",
                cfg.dt
            )));
        }
        let n = model.nv();
        let z = || DVector::zeros(n);
        Ok(Self {
            unloaded: model.clone(),
            loaded: loaded.clone(),
            carrying: false,
            data: Data::new(model),
            cfg,
            q: DVector::from_column_slice(q0),
            v: z(),
            k: [z(), z(), z(), z(), z(), z(), z(), z()],
            tmp_q: z(),
            tmp_v: z(),
            tau_total: z(),
            forces: vec![Force::zero(); n],
            shift: vec![0.0; n],
            stiffness: vec![0.0; n],
            acc: z(),
            exact: [z(), z()],
            z: z(),
            resid: z(),
            placed: None,
            placed_q: z(),
        })
    }

    /// The model currently being simulated.
    pub fn model(&self) -> &Model {
        if self.carrying {
            &self.loaded
        } else {
            &self.unloaded
        }
    }

    /// Attach (`true`) or release (`false`) the payload.
    pub fn set_carrying(&mut self, carrying: bool) {
        self.carrying = carrying;
    }

    /// The robot with the payload attached replaced by `loaded` (the same robot with another
    /// payload; the caller keeps the joint count). For a forked simulation.
    pub(crate) fn replace_loaded(&mut self, loaded: Model) {
        debug_assert_eq!(loaded.nv(), self.unloaded.nv());
        self.loaded = loaded;
        self.placed = None;
    }

    /// The world placement of frame `frame` of the model simulated now at the plant's state
    /// `q` (its forward kinematics, joints and frames). The next step's first stage, at the
    /// same state, takes its placements from here instead of computing them again (the same
    /// numbers: the same model at the same `q`, compared bit for bit).
    ///
    /// # Errors
    /// A non-finite `q` or a frame not in the model (kinematics errors); nothing is kept then.
    pub fn frame_placement(&mut self, frame: rac_kinematics::FrameId) -> Result<Se3, Error> {
        self.placed = None;
        let model = if self.carrying {
            &self.loaded
        } else {
            &self.unloaded
        };
        rac_kinematics::check_frame(model, frame)?;
        rac_kinematics::forward_kinematics(model, &mut self.data.kin, self.q.as_slice())?;
        copy_into(&mut self.placed_q, &self.q, self.q.len());
        self.placed = Some(self.carrying);
        Ok(*self.data.kin.world_from_frame(frame))
    }

    /// Whether the payload is attached.
    pub fn carrying(&self) -> bool {
        self.carrying
    }

    /// The configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }

    /// Friction and limit-stop torques at `(q, q̇)` of the `n` joints into `out` (added).
    #[inline(always)]
    fn passive_torque(
        model: &Model,
        cfg: &PlantConfig,
        q: &DVector<f64>,
        v: &DVector<f64>,
        out: &mut DVector<f64>,
        n: usize,
    ) {
        let (joints, q, v) = (&model.joints()[..n], &q.as_slice()[..n], &v.as_slice()[..n]);
        let out = &mut out.as_mut_slice()[..n];
        for (i, j) in joints.iter().enumerate() {
            let mut t = 0.0;
            if cfg.friction {
                t -= j.damping * v[i]
                    + j.friction * rac_dynamics::smooth_sign(v[i] / cfg.coulomb_speed);
            }
            let (lo, hi) = (j.limits.lower, j.limits.upper);
            if q[i] < lo {
                t += cfg.limit_stiffness * (lo - q[i]) - cfg.limit_damping * v[i].min(0.0);
            } else if q[i] > hi {
                t -= cfg.limit_stiffness * (q[i] - hi) + cfg.limit_damping * v[i].max(0.0);
            }
            out[i] += t;
        }
    }

    /// The passive torques' Jacobian at `(q, q̇)`, negated: damping `D = −∂τ/∂q̇` and
    /// stiffness `K = −∂τ/∂q` per joint (both diagonal, both non-negative), `n` joints.
    #[inline(always)]
    fn passive_jacobian(
        model: &Model,
        cfg: &PlantConfig,
        q: &DVector<f64>,
        v: &DVector<f64>,
        damping: &mut [f64],
        stiffness: &mut [f64],
        n: usize,
    ) {
        let (joints, q, v) = (&model.joints()[..n], &q.as_slice()[..n], &v.as_slice()[..n]);
        let (damping, stiffness) = (&mut damping[..n], &mut stiffness[..n]);
        for (i, j) in joints.iter().enumerate() {
            let mut d = 0.0;
            let mut k = 0.0;
            if cfg.friction {
                let c = (v[i] / cfg.coulomb_speed).cosh();
                d += j.damping + j.friction / (cfg.coulomb_speed * c * c);
            }
            let (lo, hi) = (j.limits.lower, j.limits.upper);
            if q[i] < lo {
                k += cfg.limit_stiffness;
                if v[i] < 0.0 {
                    d += cfg.limit_damping;
                }
            } else if q[i] > hi {
                k += cfg.limit_stiffness;
                if v[i] > 0.0 {
                    d += cfg.limit_damping;
                }
            }
            damping[i] = d;
            stiffness[i] = k;
        }
    }

    /// Advances one step with actuator torque `tau` held and external forces from
    /// `fext(model, data, q, v, out)` evaluated at every stage (joint-frame forces).
    pub fn step(&mut self, tau: &DVector<f64>, fext: &mut ExternalForces<'_>) -> Result<(), Error> {
        self.step_by(self.cfg.dt, tau, fext)
    }

    /// [`Plant::step`] over `dt` instead of the configured step (the simulator refines the
    /// step while the robots are in contact); `dt` must be positive and finite.
    pub fn step_by(
        &mut self,
        dt: f64,
        tau: &DVector<f64>,
        fext: &mut ExternalForces<'_>,
    ) -> Result<(), Error> {
        self.step_with(self.cfg.integrator, dt, tau, fext)
    }

    /// [`Plant::step_by`] with `integrator` instead of the configured one (the simulator
    /// takes the refined steps near a contact with RK4: see [`crate::CONTACT_STEP`]).
    ///
    /// # Errors
    /// [`Error::Config`] for a step that is not positive and finite or a torque that is not
    /// one finite value a joint, with the plant left as it was; [`Error::Diverged`] when the
    /// state the step reached is not finite.
    pub fn step_with(
        &mut self,
        integrator: Integrator,
        dt: f64,
        tau: &DVector<f64>,
        fext: &mut ExternalForces<'_>,
    ) -> Result<(), Error> {
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(Error::Config(format!("plant step {dt} must be positive")));
        }
        let n = self.q.len();
        if tau.len() != n {
            return Err(Error::Config(format!(
                "plant torque has {} entries for {n} joints",
                tau.len()
            )));
        }
        if let Some(i) = tau.iter().position(|t| !t.is_finite()) {
            return Err(Error::Config(format!(
                "plant torque of joint {i} is {}, not finite",
                tau[i]
            )));
        }
        // The arms rac ships with the joint count a constant, so that the stages' vector
        // operations unroll (no loop and no `memcpy` call for six numbers); any other the
        // same body.
        match n {
            6 => self.step_sized(6, integrator, dt, tau, fext),
            7 => self.step_sized(7, integrator, dt, tau, fext),
            n => self.step_sized(n, integrator, dt, tau, fext),
        }
    }

    /// [`Plant::step_with`] on `n` joints (the state's length), after its checks.
    #[inline(always)]
    fn step_sized(
        &mut self,
        n: usize,
        integrator: Integrator,
        dt: f64,
        tau: &DVector<f64>,
        fext: &mut ExternalForces<'_>,
    ) -> Result<(), Error> {
        let model = if self.carrying {
            &self.loaded
        } else {
            &self.unloaded
        };
        // The first stage, at `q`, may take its placements from `frame_placement` (every
        // integrator's first stage is at the step's start, `self.q`).
        let placed = self.placed == Some(self.carrying)
            && self
                .placed_q
                .iter()
                .zip(self.q.iter())
                .all(|(a, b)| a.to_bits() == b.to_bits());
        self.placed = None;
        let forces = &mut self.forces;
        // Whether this step's later stages may have external forces (the callback's answer
        // at the first stage).
        let mut later_forces = true;
        let mut accel = |data: &mut Data,
                         stage_time: f64,
                         q: &DVector<f64>,
                         v: &DVector<f64>,
                         z: Option<&DVector<f64>>,
                         tau_total: &mut DVector<f64>,
                         out: &mut DVector<f64>|
         -> Result<(), Error> {
            copy_into(tau_total, tau, n);
            Self::passive_torque(model, &self.cfg, q, v, tau_total, n);
            for f in forces.iter_mut() {
                *f = Force::zero();
            }
            // Every integrator's first stage is at the step's start, and only there.
            let first = stage_time == 0.0;
            if first || later_forces {
                if !(first && placed) {
                    rac_kinematics::forward_kinematics_unchecked(
                        model,
                        &mut data.kin,
                        q.as_slice(),
                    );
                }
                rac_kinematics::velocities_unchecked(model, &mut data.kin, v.as_slice());
                let later = fext(model, &data.kin, stage_time, forces);
                if first {
                    later_forces = later;
                }
            } else {
                // No external force at this stage: the joints' placements are all ABA and
                // RNEA read (no frames, no velocities).
                rac_kinematics::joint_placements_unchecked(model, &mut data.kin, q.as_slice());
            }
            // The placements just computed for the contact forces serve ABA too.
            match z {
                None => {
                    let a = aba_with_external_forces_from_placements(
                        model,
                        data,
                        v.as_slice(),
                        tau_total.as_slice(),
                        forces,
                    )?;
                    copy_into(out, a, n);
                }
                Some(z) => {
                    // The dynamics' residual τ − (M z + h − Jᵀ f) at the predicted z.
                    let t = rac_dynamics::rnea_with_external_forces_from_placements(
                        model,
                        data,
                        v.as_slice(),
                        z.as_slice(),
                        forces,
                    )?;
                    for ((o, total), t) in out
                        .as_mut_slice()
                        .iter_mut()
                        .zip(tau_total.as_slice())
                        .zip(t.as_slice())
                    {
                        *o = total - t;
                    }
                }
            }
            Ok(())
        };
        match integrator {
            Integrator::SemiImplicitEuler => {
                let [a, ..] = &mut self.k;
                accel(
                    &mut self.data,
                    0.0,
                    &self.q,
                    &self.v,
                    None,
                    &mut self.tau_total,
                    a,
                )?;
                add_scaled(&mut self.v, dt, a, n);
                add_scaled(&mut self.q, dt, &self.v, n);
            }
            Integrator::RosenbrockW => {
                // y = (q, v), f = (v, a), J = [[0, I], [−M⁻¹K, −M⁻¹D]] (module doc). In the
                // transformed variables (Hairer–Wanner IV.7), stage i solves
                // (1/(γh) − J) uᵢ = f(yₙ + Σ aᵢⱼ uⱼ) + Σ (cᵢⱼ/h) uⱼ, and yₙ₊₁ = yₙ + Σ mⱼ uⱼ.
                // (1/(γh) − J)(uq, uv) = (rq, rv) is uq = γh (rq + uv) with
                // (M + γh D + γ²h² K) z = M rv − γh K rq and uv = γh z.
                let tab = &*ROS34PW2;
                let gh = tab.gamma * dt;
                // The first stage at yₙ places the joints; its placements, world axes and body
                // inertias serve the CRBA.
                accel(
                    &mut self.data,
                    0.0,
                    &self.q,
                    &self.v,
                    None,
                    &mut self.tau_total,
                    &mut self.acc,
                )?;
                rac_dynamics::crba_after_aba(model, &mut self.data)?;
                Self::passive_jacobian(
                    model,
                    &self.cfg,
                    &self.q,
                    &self.v,
                    &mut self.shift,
                    &mut self.stiffness,
                    n,
                );
                for (s, k) in self.shift[..n].iter_mut().zip(&self.stiffness[..n]) {
                    *s = gh * *s + gh * gh * k;
                }
                rac_dynamics::factorize_mass_matrix_plus_diagonal(
                    model,
                    &mut self.data,
                    &self.shift,
                )?;
                let (uq, uv) = self.k.split_at_mut(STAGES);
                // Stages 1 and 2 by ABA; stages 3 and 4 from a predicted acceleration `z`
                // (module doc): `M(qₙ) f ≈ M(qₙ) z + (τ − RNEA(q, q̇, z))`, to O(h³).
                for i in 0..STAGES {
                    copy_into(&mut self.tmp_q, &self.q, n);
                    copy_into(&mut self.tmp_v, &self.v, n);
                    for j in 0..i {
                        add_scaled(&mut self.tmp_q, tab.a[i][j], &uq[j], n);
                        add_scaled(&mut self.tmp_v, tab.a[i][j], &uv[j], n);
                    }
                    let predicted = i >= 2;
                    if !predicted {
                        if i > 0 {
                            accel(
                                &mut self.data,
                                tab.alpha[i] * dt,
                                &self.tmp_q,
                                &self.tmp_v,
                                None,
                                &mut self.tau_total,
                                &mut self.acc,
                            )?;
                        }
                        copy_into(&mut self.exact[i], &self.acc, n);
                    } else {
                        // z: the line through the first two stages' accelerations, at this
                        // stage's time.
                        let [a0, a1] = &self.exact;
                        let w = tab.alpha[i] / tab.alpha[1];
                        let (a0, a1) = (&a0.as_slice()[..n], &a1.as_slice()[..n]);
                        for ((z, x0), x1) in self.z.as_mut_slice()[..n].iter_mut().zip(a0).zip(a1) {
                            *z = x0 + w * (x1 - x0);
                        }
                        accel(
                            &mut self.data,
                            tab.alpha[i] * dt,
                            &self.tmp_q,
                            &self.tmp_v,
                            Some(&self.z),
                            &mut self.tau_total,
                            &mut self.resid,
                        )?;
                        copy_into(&mut self.acc, &self.z, n);
                    }
                    // The residual (rq, rv) in (tmp_v, acc).
                    for j in 0..i {
                        add_scaled(&mut self.tmp_v, tab.c[i][j] / dt, &uq[j], n);
                        add_scaled(&mut self.acc, tab.c[i][j] / dt, &uv[j], n);
                    }
                    let (kq, kv) = (&mut uq[i], &mut uv[i]);
                    mass_times(self.data.mass_matrix(), &self.acc, kv);
                    if predicted {
                        let r = &self.resid.as_slice()[..n];
                        for (x, r) in kv.as_mut_slice()[..n].iter_mut().zip(r) {
                            *x += r;
                        }
                    }
                    let (r, stiffness) = (&self.tmp_v.as_slice()[..n], &self.stiffness[..n]);
                    for ((x, k), r) in kv.as_mut_slice()[..n].iter_mut().zip(stiffness).zip(r) {
                        *x -= gh * k * r;
                    }
                    rac_dynamics::solve_mass_matrix(model, &self.data, kv)?;
                    // uv = γh z, uq = γh (rq + uv), entry by entry.
                    for ((q, v), r) in kq.as_mut_slice()[..n]
                        .iter_mut()
                        .zip(&mut kv.as_mut_slice()[..n])
                        .zip(&self.tmp_v.as_slice()[..n])
                    {
                        *v *= gh;
                        *q = (r + *v) * gh;
                    }
                }
                for j in 0..STAGES {
                    add_scaled(&mut self.q, tab.m[j], &uq[j], n);
                    add_scaled(&mut self.v, tab.m[j], &uv[j], n);
                }
            }
            Integrator::Rk4 => {
                let [a1, a2, a3, a4, v2, v3, v4, _] = &mut self.k;
                accel(
                    &mut self.data,
                    0.0,
                    &self.q,
                    &self.v,
                    None,
                    &mut self.tau_total,
                    a1,
                )?;
                // stage 2
                copy_into(&mut self.tmp_q, &self.q, n);
                add_scaled(&mut self.tmp_q, dt / 2.0, &self.v, n);
                copy_into(v2, &self.v, n);
                add_scaled(v2, dt / 2.0, a1, n);
                accel(
                    &mut self.data,
                    dt / 2.0,
                    &self.tmp_q,
                    v2,
                    None,
                    &mut self.tau_total,
                    a2,
                )?;
                // stage 3
                copy_into(&mut self.tmp_q, &self.q, n);
                add_scaled(&mut self.tmp_q, dt / 2.0, v2, n);
                copy_into(v3, &self.v, n);
                add_scaled(v3, dt / 2.0, a2, n);
                accel(
                    &mut self.data,
                    dt / 2.0,
                    &self.tmp_q,
                    v3,
                    None,
                    &mut self.tau_total,
                    a3,
                )?;
                // stage 4
                copy_into(&mut self.tmp_q, &self.q, n);
                add_scaled(&mut self.tmp_q, dt, v3, n);
                copy_into(v4, &self.v, n);
                add_scaled(v4, dt, a3, n);
                accel(
                    &mut self.data,
                    dt,
                    &self.tmp_q,
                    v4,
                    None,
                    &mut self.tau_total,
                    a4,
                )?;
                // q += dt/6 (v + 2 v2 + 2 v3 + v4), v += dt/6 (a1 + 2 a2 + 2 a3 + a4)
                copy_into(&mut self.tmp_v, &self.v, n);
                add_scaled(&mut self.tmp_v, 2.0, v2, n);
                add_scaled(&mut self.tmp_v, 2.0, v3, n);
                add_scaled(&mut self.tmp_v, 1.0, v4, n);
                add_scaled(&mut self.q, dt / 6.0, &self.tmp_v, n);
                copy_into(&mut self.tmp_v, a1, n);
                add_scaled(&mut self.tmp_v, 2.0, a2, n);
                add_scaled(&mut self.tmp_v, 2.0, a3, n);
                add_scaled(&mut self.tmp_v, 1.0, a4, n);
                add_scaled(&mut self.v, dt / 6.0, &self.tmp_v, n);
            }
        }
        if !self
            .q
            .as_slice()
            .iter()
            .chain(self.v.as_slice())
            .all(|x| x.is_finite())
        {
            return Err(Error::Diverged("plant state is not finite".into()));
        }
        Ok(())
    }

    /// Kinetic + potential energy of the current state.
    pub fn energy(&mut self) -> Result<f64, Error> {
        self.placed = None;
        let model = if self.carrying {
            &self.loaded
        } else {
            &self.unloaded
        };
        let (t, v) = energy(model, &mut self.data, self.q.as_slice(), self.v.as_slice())?;
        Ok(t + v)
    }
}

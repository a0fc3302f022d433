//! The true robot: its own model (with or without the payload), friction, joint-limit stops,
//! contact forces, integrated by RK4 or semi-implicit Euler with ABA.
//!
//! Friction per joint: `τ_f = −(b q̇ + F_c tanh(q̇ / v_s))` with the URDF `<dynamics damping
//! friction>` values and `v_s` = 0.02 rad/s (a smooth Coulomb law: continuous, so the
//! integrator needs no event handling; it dissipates power for every `q̇ ≠ 0`). Joint limits:
//! outside `[lower, upper]` a spring–damper `τ = −k_l δ − d_l q̇` (k_l = 2e4 N·m/rad,
//! d_l = 200 N·m·s/rad) pushes back — the state is never clamped.

use nalgebra::DVector;
use rac_dynamics::{Data, aba_with_external_forces_from_placements, energy};
use rac_kinematics::{Force, Model};

use crate::Error;

/// External forces on the bodies, evaluated at every integrator stage from the model, its
/// kinematics (placements and velocities at the stage state) and the stage's time since the
/// start of the step (s: 0, dt/2, dt/2, dt for RK4; 0 for Euler, always 0 first); written
/// into the per-joint spatial forces (joint frames, pre-zeroed).
pub type ExternalForces<'a> = dyn FnMut(&Model, &rac_kinematics::Data, f64, &mut [Force]) + 'a;

/// Integration scheme of the plant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Classical fourth-order Runge–Kutta.
    Rk4,
    /// Semi-implicit (symplectic) Euler: `v += a dt; q += v dt`.
    SemiImplicitEuler,
}

/// Friction and limit-stop settings.
#[derive(Clone, Debug, PartialEq)]
pub struct PlantConfig {
    /// Integration step (s); default 0.5 ms (two per 1 ms control period).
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
            dt: 5e-4,
            integrator: Integrator::Rk4,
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
}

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

    /// Whether the payload is attached.
    pub fn carrying(&self) -> bool {
        self.carrying
    }

    /// The configuration.
    pub fn config(&self) -> &PlantConfig {
        &self.cfg
    }

    /// Friction and limit-stop torques at `(q, q̇)` into `out` (added).
    fn passive_torque(
        model: &Model,
        cfg: &PlantConfig,
        q: &DVector<f64>,
        v: &DVector<f64>,
        out: &mut DVector<f64>,
    ) {
        for (i, j) in model.joints().iter().enumerate() {
            let mut t = 0.0;
            if cfg.friction {
                t -= j.damping * v[i] + j.friction * (v[i] / cfg.coulomb_speed).tanh();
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
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(Error::Config(format!("plant step {dt} must be positive")));
        }
        let model = if self.carrying {
            &self.loaded
        } else {
            &self.unloaded
        };
        let forces = &mut self.forces;
        let mut accel = |data: &mut Data,
                         stage_time: f64,
                         q: &DVector<f64>,
                         v: &DVector<f64>,
                         tau_total: &mut DVector<f64>,
                         out: &mut DVector<f64>|
         -> Result<(), Error> {
            tau_total.copy_from(tau);
            Self::passive_torque(model, &self.cfg, q, v, tau_total);
            rac_kinematics::forward_kinematics_unchecked(model, &mut data.kin, q.as_slice());
            rac_kinematics::velocities_unchecked(model, &mut data.kin, v.as_slice());
            for f in forces.iter_mut() {
                *f = Force::zero();
            }
            fext(model, &data.kin, stage_time, forces);
            // The placements just computed for the contact forces serve ABA too.
            let a = aba_with_external_forces_from_placements(
                model,
                data,
                v.as_slice(),
                tau_total.as_slice(),
                forces,
            )?;
            out.copy_from(a);
            Ok(())
        };
        match self.cfg.integrator {
            Integrator::SemiImplicitEuler => {
                let [a, ..] = &mut self.k;
                accel(
                    &mut self.data,
                    0.0,
                    &self.q,
                    &self.v,
                    &mut self.tau_total,
                    a,
                )?;
                self.v.axpy(dt, a, 1.0);
                self.q.axpy(dt, &self.v, 1.0);
            }
            Integrator::Rk4 => {
                let [a1, a2, a3, a4, v2, v3, v4, _] = &mut self.k;
                accel(
                    &mut self.data,
                    0.0,
                    &self.q,
                    &self.v,
                    &mut self.tau_total,
                    a1,
                )?;
                // stage 2
                self.tmp_q.copy_from(&self.q);
                self.tmp_q.axpy(dt / 2.0, &self.v, 1.0);
                v2.copy_from(&self.v);
                v2.axpy(dt / 2.0, a1, 1.0);
                accel(
                    &mut self.data,
                    dt / 2.0,
                    &self.tmp_q,
                    v2,
                    &mut self.tau_total,
                    a2,
                )?;
                // stage 3
                self.tmp_q.copy_from(&self.q);
                self.tmp_q.axpy(dt / 2.0, v2, 1.0);
                v3.copy_from(&self.v);
                v3.axpy(dt / 2.0, a2, 1.0);
                accel(
                    &mut self.data,
                    dt / 2.0,
                    &self.tmp_q,
                    v3,
                    &mut self.tau_total,
                    a3,
                )?;
                // stage 4
                self.tmp_q.copy_from(&self.q);
                self.tmp_q.axpy(dt, v3, 1.0);
                v4.copy_from(&self.v);
                v4.axpy(dt, a3, 1.0);
                accel(&mut self.data, dt, &self.tmp_q, v4, &mut self.tau_total, a4)?;
                // q += dt/6 (v + 2 v2 + 2 v3 + v4), v += dt/6 (a1 + 2 a2 + 2 a3 + a4)
                self.tmp_v.copy_from(&self.v);
                self.tmp_v.axpy(2.0, v2, 1.0);
                self.tmp_v.axpy(2.0, v3, 1.0);
                self.tmp_v.axpy(1.0, v4, 1.0);
                self.q.axpy(dt / 6.0, &self.tmp_v, 1.0);
                self.tmp_v.copy_from(a1);
                self.tmp_v.axpy(2.0, a2, 1.0);
                self.tmp_v.axpy(2.0, a3, 1.0);
                self.tmp_v.axpy(1.0, a4, 1.0);
                self.v.axpy(dt / 6.0, &self.tmp_v, 1.0);
            }
        }
        if !self.q.iter().chain(self.v.iter()).all(|x| x.is_finite()) {
            return Err(Error::Diverged("plant state is not finite".into()));
        }
        Ok(())
    }

    /// Kinetic + potential energy of the current state.
    pub fn energy(&mut self) -> Result<f64, Error> {
        let model = if self.carrying {
            &self.loaded
        } else {
            &self.unloaded
        };
        let (t, v) = energy(model, &mut self.data, self.q.as_slice(), self.v.as_slice())?;
        Ok(t + v)
    }
}

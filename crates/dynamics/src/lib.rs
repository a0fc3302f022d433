//! # rac-dynamics
//!
//! Rigid-body dynamics of a [`rac_kinematics::Model`] in joint space and in the task space of
//! a frame: recursive Newton–Euler ([`rnea`]), gravity and nonlinear effects, the mass
//! matrix ([`crba`]) with a tree-sparse factorisation and `M⁻¹`, the Christoffel-consistent
//! Coriolis matrix ([`coriolis_matrix`]), forward dynamics ([`aba`]), the inertial-parameter
//! regressor ([`joint_torque_regressor`]) and the task-space bundle ([`task_space`]; with
//! an estimated model beside the nominal one, [`task_space_pair`] shares the kinematics;
//! for a law without velocity products, [`task_space_without_coriolis`] skips `C`, `J̇`, `μ`).
//!
//! Every algorithm is a free function on `&Model` and a `&mut Data` allocated once by
//! [`Data::new`]; none allocates. The checked entry points reject wrong lengths and NaN.
//!
//! ```
//! use rac_dynamics::{Data, Model, aba, crba, rnea};
//!
//! let model = Model::from_urdf_str(r#"<robot name="pendulum">
//!   <link name="base"/>
//!   <link name="bob"><inertial><origin xyz="0 0 -1"/><mass value="2"/>
//!     <inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>
//!   <joint name="hinge" type="continuous"><parent link="base"/><child link="bob"/>
//!     <axis xyz="0 1 0"/></joint></robot>"#)?;
//! let mut data = Data::new(&model);
//! let q = [0.3];
//! // A point mass 2 kg at 1 m: M = 2, g(q) = m g l sin q.
//! assert!((crba(&model, &mut data, &q)?[(0, 0)] - 2.0).abs() < 1e-12);
//! let tau = rnea(&model, &mut data, &q, &[0.0], &[0.0])?[0];
//! assert!((tau - 2.0 * 9.81 * 0.3_f64.sin()).abs() < 1e-12);
//! let ddq = aba(&model, &mut data, &q, &[0.0], &[0.0])?[0];
//! assert!((ddq + 9.81 * 0.3_f64.sin()).abs() < 1e-12);
//! # Ok::<(), rac_dynamics::Error>(())
//! ```
//!
//! ## Conventions
//! Spatial vectors `[linear; angular]`; task space is world-aligned at the frame origin
//! (`docs/conventions.md`, `docs/paper.md`). Armature (reflected rotor inertia) enters `M`, RNEA and ABA, not the
//! regressor. External forces are per body, in joint frames.
//!
//! ## Limitations
//! Fixed-base trees with one-dof joints. Joint friction and damping are plant effects
//! (rac-sim), not part of these algorithms.

mod aba;
mod coriolis;
mod crba;
mod data;
mod error;
mod inertia;
mod pair;
mod regressor;
mod rnea;
mod task;
mod task_types;

pub use aba::{aba, aba_with_external_forces, aba_with_external_forces_from_placements};
pub use coriolis::coriolis_matrix;
pub use crba::{
    crba, crba_after_aba, crba_from_placements, factorize_mass_matrix,
    factorize_mass_matrix_plus_diagonal, mass_matrix_inverse, solve_mass_matrix,
};
pub use data::Data;
pub use error::Error;
pub use regressor::{
    body_regressor, body_torque_regressor, inertial_parameters, joint_torque_regressor,
    model_with_parameters,
};
pub use rnea::{
    energy, gravity, nonlinear_effects, rnea, rnea_with_external_forces,
    rnea_with_external_forces_from_placements, world_force_in_joint_frame,
};
pub use task::{
    TaskSpaceConfig, task_space, task_space_pair, task_space_with_inertias,
    task_space_without_coriolis,
};
pub use task_types::{TaskSpace, TaskSpaceModel};
// What this API mentions from rac-kinematics and nalgebra, so a user of this crate alone
// names them from here (the kinematics workspace, a name this crate's `Data` takes, is
// `kinematics::Data`).
pub use rac_kinematics::{
    self as kinematics, Force, FrameId, Inertia, Model, Motion, Se3, nalgebra,
};

/// Smoothing speed `v_s` (rad/s) of the stack's Coulomb friction model
/// `τ_f = b q̇ + F tanh(q̇ / v_s)` (viscous `b`, Coulomb `F`: a joint's URDF `<dynamics
/// damping friction>`): the controllers' friction feedforward, the physical estimator's
/// friction columns and rac-sim's default plant use it.
pub const COULOMB_SPEED: f64 = 0.02;

/// The friction torque `b q̇ + F tanh(q̇ / v_s)` of one joint ([`COULOMB_SPEED`]).
#[inline]
pub fn friction_torque(damping: f64, coulomb: f64, qdot: f64) -> f64 {
    damping * qdot + coulomb * smooth_sign(qdot / COULOMB_SPEED)
}

/// `tanh x`, the smooth Coulomb law's sign, as `(1 − e)/(1 + e)` with `e = exp(−2|x|)`: one
/// `exp` and a division, where the standard library's `tanh` (an `expm1`, a division and
/// their branches) costs about twice as much, and the plant evaluates it for every joint at
/// every integrator stage. Within 3 units in the last place of `f64::tanh` for `|x| ≥
/// 0.55` (`e ≤ 1/3`: nothing cancels); nearer zero `1 − e` cancels, and the error is
/// absolute, within 4e-16 — a friction torque off by 4e-16 of the Coulomb level, below the
/// rounding of the torques it is added to. Odd; NaN stays NaN, ±∞ gives ±1.
#[inline]
pub fn smooth_sign(x: f64) -> f64 {
    let e = (-2.0 * x.abs()).exp();
    ((1.0 - e) / (1.0 + e)).copysign(x)
}

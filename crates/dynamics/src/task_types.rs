//! The task-space types: the model terms `(Λ, μ, p)` a controller needs and the bundle of one
//! frame at one state. Defined apart from the algorithms of `task.rs`, so that `Data` (which
//! holds a `TaskSpace`) and `task.rs` (which fills it) do not import each other.

use nalgebra::{Matrix6, Matrix6xX, Vector6};
use rac_kinematics::Se3;

/// Task-space model terms `(Λ, μ, p)`: what a controller needs of a model, whatever it came
/// from (the exact model through [`crate::task_space`], an estimated one through
/// [`crate::task_space_with_inertias`], or the paper's per-axis estimates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskSpaceModel {
    /// Task inertia `M̂` (the paper's `M(x)`).
    pub lambda: Matrix6<f64>,
    /// Task Coriolis matrix `Ĉ`.
    pub mu: Matrix6<f64>,
    /// Task gravity force `Ĝ`.
    pub p: Vector6<f64>,
}

impl TaskSpaceModel {
    /// All zeros (no model compensation).
    pub fn zero() -> Self {
        Self {
            lambda: Matrix6::zeros(),
            mu: Matrix6::zeros(),
            p: Vector6::zeros(),
        }
    }
}

/// The task-space bundle of one frame at one state (all world-aligned, `[linear; angular]`).
#[derive(Clone, Debug)]
pub struct TaskSpace {
    /// World placement of the frame.
    pub placement: Se3,
    /// Frame velocity `ẋ = J q̇`.
    pub velocity: Vector6<f64>,
    /// Frame Jacobian (6 × nv).
    pub jacobian: Matrix6xX<f64>,
    /// Its time derivative `J̇` (6 × nv).
    pub jacobian_dot: Matrix6xX<f64>,
    /// Classical acceleration bias `J̇ q̇`.
    pub bias_acceleration: Vector6<f64>,
    /// Task inertia `Λ` (`J⁻ᵀ M J⁻¹`, or `(J M⁻¹ Jᵀ)⁻¹` when nv ≠ 6; damped near singularities).
    pub lambda: Matrix6<f64>,
    /// Task Coriolis matrix `μ = J⁻ᵀ (C − M J⁻¹ J̇) J⁻¹` (nv = 6 only, else zero).
    pub mu: Matrix6<f64>,
    /// Task gravity force `p = J⁻ᵀ g` (nv = 6 only, else zero).
    pub p: Vector6<f64>,
    /// `J⁻¹` (nv = 6 only; the damped inverse when [`TaskSpace::damped`]).
    pub j_inv: Matrix6<f64>,
    /// Smallest singular value of `J` (exact or lower bound, see [`TaskSpaceConfig`](crate::TaskSpaceConfig)).
    pub sigma_min: f64,
    /// Whether `sigma_min` is exact.
    pub sigma_min_exact: bool,
    /// Whether the damped inverse was used.
    pub damped: bool,
    /// The damping `λ` used (0 when not damped).
    pub damping: f64,
    /// Whether nv = 6 (then `μ`, `p`, `J⁻¹` are meaningful).
    pub square: bool,
    /// Whether the velocity-product terms were computed: `J̇`, `J̇ q̇`, `μ` (and the joint
    /// space `C` in the `Data`). False after
    /// [`task_space_without_coriolis`](crate::task_space_without_coriolis), which leaves them
    /// zero, and before any bundle was computed.
    pub coriolis: bool,
}

impl TaskSpace {
    /// The model terms `(Λ, μ, p)`.
    pub fn model(&self) -> TaskSpaceModel {
        TaskSpaceModel {
            lambda: self.lambda,
            mu: self.mu,
            p: self.p,
        }
    }

    /// Everything but `(Λ, μ, p)` from `o`, a bundle of the same frame and state (same
    /// nv): the kinematic part and the Jacobian's inverse, which do not depend on inertias.
    pub(crate) fn copy_kinematics_from(&mut self, o: &TaskSpace) {
        self.placement = o.placement;
        self.velocity = o.velocity;
        self.jacobian
            .as_mut_slice()
            .copy_from_slice(o.jacobian.as_slice());
        self.jacobian_dot
            .as_mut_slice()
            .copy_from_slice(o.jacobian_dot.as_slice());
        self.bias_acceleration = o.bias_acceleration;
        self.j_inv = o.j_inv;
        self.sigma_min = o.sigma_min;
        self.sigma_min_exact = o.sigma_min_exact;
        self.damped = o.damped;
        self.damping = o.damping;
        self.square = o.square;
        self.coriolis = o.coriolis;
    }

    pub(crate) fn new(n: usize) -> Self {
        Self {
            placement: Se3::identity(),
            velocity: Vector6::zeros(),
            jacobian: Matrix6xX::zeros(n),
            jacobian_dot: Matrix6xX::zeros(n),
            bias_acceleration: Vector6::zeros(),
            lambda: Matrix6::zeros(),
            mu: Matrix6::zeros(),
            p: Vector6::zeros(),
            j_inv: Matrix6::zeros(),
            sigma_min: 0.0,
            sigma_min_exact: false,
            damped: false,
            damping: 0.0,
            square: n == 6,
            coriolis: false,
        }
    }
}

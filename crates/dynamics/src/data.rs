//! The dynamics workspace, allocated once per model.

use nalgebra::{DMatrix, DVector, Matrix6, SMatrix, Vector6};
use rac_kinematics::{Force, Model, Motion};

use crate::inertia::{CoriolisBlock, Lanes, OriginInertia};
use crate::task_types::TaskSpace;

/// Everything the dynamics algorithms compute, preallocated by [`Data::new`].
///
/// Results are read through the accessors ([`Data::tau`], [`Data::mass_matrix`], …); each
/// is valid after the algorithm that fills it.
#[derive(Clone, Debug)]
pub struct Data {
    /// The kinematic workspace (placements, axes, velocities) the algorithms fill too.
    pub kin: rac_kinematics::Data,
    pub(crate) v: Vec<Motion>,
    pub(crate) a: Vec<Motion>,
    pub(crate) f: Vec<Force>,
    pub(crate) psi: Vec<Vector6<f64>>,
    pub(crate) psi_dot: Vec<Vector6<f64>>,
    pub(crate) ov: Vec<Motion>,
    pub(crate) oa: Vec<Vector6<f64>>,
    pub(crate) ycrb: Vec<OriginInertia>,
    /// CRBA's world body inertias and composites in the lanes its composite pass computes in.
    pub(crate) ycrb_lanes: Vec<Lanes>,
    pub(crate) ic: Vec<Matrix6<f64>>,
    pub(crate) bc: Vec<CoriolisBlock>,
    pub(crate) pa: Vec<Vector6<f64>>,
    pub(crate) u: Vec<Vector6<f64>>,
    /// ABA: the reciprocal of each joint's articulated pivot `1 / (ψᵀ I_A ψ + armature)`.
    pub(crate) d: Vec<f64>,
    pub(crate) uu: Vec<f64>,
    pub(crate) c_bias: Vec<Vector6<f64>>,
    pub(crate) body_regressor: Vec<SMatrix<f64, 6, 10>>,
    pub(crate) zeros: DVector<f64>,
    pub(crate) mass_c: Vec<f64>,
    pub(crate) h_c: Vec<nalgebra::Vector3<f64>>,
    pub(crate) tau: DVector<f64>,
    pub(crate) g: DVector<f64>,
    pub(crate) nle: DVector<f64>,
    pub(crate) ddq: DVector<f64>,
    pub(crate) m: DMatrix<f64>,
    pub(crate) c: DMatrix<f64>,
    pub(crate) ltdl: DMatrix<f64>,
    pub(crate) d_inv: Vec<f64>,
    pub(crate) minv: DMatrix<f64>,
    /// One column of `M⁻¹` while [`crate::mass_matrix_inverse`] forms it.
    pub(crate) minv_col: Vec<f64>,
    pub(crate) regressor: DMatrix<f64>,
    pub(crate) body_columns: DMatrix<f64>,
    pub(crate) factorized: bool,
    pub(crate) minv_jt: DMatrix<f64>,
    pub(crate) task: TaskSpace,
}

impl Data {
    /// Checks that this workspace was built for `model`: the checked entry points call it,
    /// so a `Data` of another model is an error, not a panic.
    pub fn check(&self, model: &Model) -> Result<(), crate::Error> {
        self.kin.check(model)?;
        if self.v.len() != model.nv() {
            return Err(rac_kinematics::Error::DataMismatch {
                data_joints: self.v.len(),
                data_frames: 0,
                model_joints: model.nv(),
                model_frames: model.frames().len(),
            }
            .into());
        }
        Ok(())
    }

    /// Allocates every buffer for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.nv();
        Self {
            kin: rac_kinematics::Data::new(model),
            v: vec![Motion::zero(); n],
            a: vec![Motion::zero(); n],
            f: vec![Force::zero(); n],
            psi: vec![Vector6::zeros(); n],
            psi_dot: vec![Vector6::zeros(); n],
            ov: vec![Motion::zero(); n],
            oa: vec![Vector6::zeros(); n],
            ycrb: vec![OriginInertia::zero(); n],
            ycrb_lanes: vec![Lanes::zero(); n],
            ic: vec![Matrix6::zeros(); n],
            bc: vec![CoriolisBlock::default(); n],
            pa: vec![Vector6::zeros(); n],
            u: vec![Vector6::zeros(); n],
            d: vec![0.0; n],
            uu: vec![0.0; n],
            c_bias: vec![Vector6::zeros(); n],
            body_regressor: vec![SMatrix::zeros(); n],
            zeros: DVector::zeros(n),
            mass_c: vec![0.0; n],
            h_c: vec![nalgebra::Vector3::zeros(); n],
            tau: DVector::zeros(n),
            g: DVector::zeros(n),
            nle: DVector::zeros(n),
            ddq: DVector::zeros(n),
            m: DMatrix::zeros(n, n),
            c: DMatrix::zeros(n, n),
            ltdl: DMatrix::zeros(n, n),
            d_inv: vec![0.0; n],
            minv: DMatrix::zeros(n, n),
            minv_col: vec![0.0; n],
            regressor: DMatrix::zeros(n, 10 * n),
            body_columns: DMatrix::zeros(n, 10),
            factorized: false,
            minv_jt: DMatrix::zeros(n, 6),
            task: TaskSpace::new(n),
        }
    }

    /// Joint torques from the last [`crate::rnea`] or [`crate::body_torque_regressor`]
    /// (length nv).
    pub fn tau(&self) -> &DVector<f64> {
        &self.tau
    }

    /// Generalized gravity `g(q)` from the last [`crate::gravity`] or combined pass.
    pub fn gravity(&self) -> &DVector<f64> {
        &self.g
    }

    /// Nonlinear effects `C q̇ + g` from the last [`crate::nonlinear_effects`].
    pub fn nonlinear_effects(&self) -> &DVector<f64> {
        &self.nle
    }

    /// Joint accelerations from the last [`crate::aba`].
    pub fn ddq(&self) -> &DVector<f64> {
        &self.ddq
    }

    /// The full symmetric mass matrix (armature included) from the last [`crate::crba`].
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.m
    }

    /// The Coriolis matrix from the last [`crate::coriolis_matrix`].
    pub fn coriolis(&self) -> &DMatrix<f64> {
        &self.c
    }

    /// `M⁻¹` from the last [`crate::mass_matrix_inverse`].
    pub fn mass_matrix_inverse(&self) -> &DMatrix<f64> {
        &self.minv
    }

    /// The joint torque regressor from the last [`crate::joint_torque_regressor`]
    /// (nv × 10·nv).
    pub fn regressor(&self) -> &DMatrix<f64> {
        &self.regressor
    }

    /// One body's regressor columns (nv × 10) from the last [`crate::body_torque_regressor`].
    pub fn body_torque_regressor(&self) -> &DMatrix<f64> {
        &self.body_columns
    }

    /// The last task-space bundle.
    pub fn task_space(&self) -> &TaskSpace {
        &self.task
    }
}

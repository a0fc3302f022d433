//! References: quintic time scaling, Cartesian straight-line paths with a fixed tool
//! orientation through waypoints (the paper's pick-and-place), joint-space quintic moves, a
//! finite-Fourier-series exciting trajectory, and damped least-squares inverse kinematics.

use nalgebra::{DVector, Matrix6, Matrix6xX, MatrixXx6, Vector3, Vector6};
use rac_control::{TaskReference, pose_error};
use rac_kinematics::{Data, FrameId, Model, Se3, forward_kinematics, frame_jacobian};

use crate::Error;

/// Quintic (minimum-jerk) scaling `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` of `τ ∈ [0, 1]`: `(s, ṡ, s̈)`
/// per unit τ. Zero velocity and acceleration at both ends, so paths are C².
pub fn quintic(tau: f64) -> (f64, f64, f64) {
    let t = tau.clamp(0.0, 1.0);
    let (t2, t3) = (t * t, t * t * t);
    (
        10.0 * t3 - 15.0 * t3 * t + 6.0 * t3 * t2,
        30.0 * t2 - 60.0 * t3 + 30.0 * t2 * t2,
        60.0 * t - 180.0 * t2 + 120.0 * t3,
    )
}

/// One leg of a Cartesian path: move (or hold, when the points coincide) in `duration`.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// End point of the tool (world).
    pub to: Vector3<f64>,
    /// Duration (s).
    pub duration: f64,
    /// A label (`lift`, `hold`, …) for reports.
    pub label: &'static str,
}

/// Straight lines between waypoints with quintic timing and a fixed tool orientation.
#[derive(Clone, Debug, PartialEq)]
pub struct CartesianPath {
    /// Start point.
    pub start: Vector3<f64>,
    /// Tool orientation, constant.
    pub rotation: nalgebra::Matrix3<f64>,
    /// The legs, in order.
    pub segments: Vec<Segment>,
}

impl CartesianPath {
    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        self.segments.iter().map(|s| s.duration).sum()
    }

    /// The leg active at `t` and its start time.
    pub fn segment_at(&self, t: f64) -> Option<(usize, f64)> {
        let mut t0 = 0.0;
        for (i, s) in self.segments.iter().enumerate() {
            if t < t0 + s.duration {
                return Some((i, t0));
            }
            t0 += s.duration;
        }
        None
    }

    /// The reference at time `t` (held at the end after the last leg).
    pub fn sample(&self, t: f64) -> TaskReference {
        let mut from = self.start;
        let mut t0 = 0.0;
        for s in &self.segments {
            if t < t0 + s.duration {
                let (p, pd, pdd) = quintic((t - t0) / s.duration);
                let d = s.to - from;
                let pos = from + d * p;
                let vel = d * (pd / s.duration);
                let acc = d * (pdd / (s.duration * s.duration));
                return TaskReference {
                    pose: Se3::new(self.rotation, pos),
                    twist: Vector6::new(vel.x, vel.y, vel.z, 0.0, 0.0, 0.0),
                    accel: Vector6::new(acc.x, acc.y, acc.z, 0.0, 0.0, 0.0),
                };
            }
            from = s.to;
            t0 += s.duration;
        }
        TaskReference::hold(Se3::new(self.rotation, from))
    }
}

/// A joint-space quintic move from `from` to `to` between `t0` and `t1`, held outside.
#[derive(Clone, Debug, PartialEq)]
pub struct JointQuintic {
    /// Start configuration.
    pub from: Vec<f64>,
    /// End configuration.
    pub to: Vec<f64>,
    /// Start time (s).
    pub t0: f64,
    /// End time (s).
    pub t1: f64,
}

impl JointQuintic {
    /// `(q, q̇, q̈)` at `t` into the given buffers.
    pub fn sample(&self, t: f64, q: &mut [f64], v: &mut [f64], a: &mut [f64]) {
        let d = (self.t1 - self.t0).max(f64::MIN_POSITIVE);
        let (s, sd, sdd) = quintic((t - self.t0) / d);
        let inside = t > self.t0 && t < self.t1;
        for i in 0..self.from.len() {
            let dq = self.to[i] - self.from[i];
            q[i] = self.from[i] + dq * s;
            v[i] = if inside { dq * sd / d } else { 0.0 };
            a[i] = if inside { dq * sdd / (d * d) } else { 0.0 };
        }
    }
}

/// A finite Fourier series per joint, `q_i(t) = c_i + Σ_k (a_ik sin(kωt) + b_ik cos(kωt))/(kω)`
/// — the usual exciting trajectory for identification.
#[derive(Clone, Debug, PartialEq)]
pub struct FourierTrajectory {
    /// Fundamental angular frequency ω (rad/s).
    pub omega: f64,
    /// Offsets `c_i`.
    pub centre: Vec<f64>,
    /// `a_ik` (joint × harmonic).
    pub sin: Vec<Vec<f64>>,
    /// `b_ik`.
    pub cos: Vec<Vec<f64>>,
}

impl FourierTrajectory {
    /// A trajectory around `centre` with `harmonics` harmonics of period `period`, its
    /// coefficients scaled so that every joint stays within `range[i]` of the centre and
    /// under `speed[i]` (coefficients from a fixed deterministic pattern).
    pub fn exciting(
        centre: &[f64],
        range: &[f64],
        speed: &[f64],
        period: f64,
        harmonics: usize,
    ) -> Self {
        Self::exciting_variant(centre, range, speed, period, harmonics, 0)
    }

    /// As [`FourierTrajectory::exciting`], with the coefficient pattern shifted by `variant`:
    /// another trajectory within the same bounds (variant 0 is `exciting`'s), for testing a
    /// model identified on one trajectory on another.
    pub fn exciting_variant(
        centre: &[f64],
        range: &[f64],
        speed: &[f64],
        period: f64,
        harmonics: usize,
        variant: u32,
    ) -> Self {
        let n = centre.len();
        let omega = 2.0 * std::f64::consts::PI / period;
        let mut sin = vec![vec![0.0; harmonics]; n];
        let mut cos = vec![vec![0.0; harmonics]; n];
        for i in 0..n {
            for k in 0..harmonics {
                let phase = (i * 7 + k * 3 + variant as usize * 5) as f64 * 0.7;
                sin[i][k] = phase.sin();
                cos[i][k] = (1.3 * phase).cos();
            }
            // Bounds: |q − c| ≤ Σ (|a|+|b|)/(kω), |q̇| ≤ Σ (|a|+|b|).
            let amp: f64 = (0..harmonics)
                .map(|k| (sin[i][k].abs() + cos[i][k].abs()) / ((k + 1) as f64 * omega))
                .sum();
            let vel: f64 = (0..harmonics)
                .map(|k| sin[i][k].abs() + cos[i][k].abs())
                .sum();
            let scale = (range[i] / amp.max(1e-12)).min(speed[i] / vel.max(1e-12));
            for k in 0..harmonics {
                sin[i][k] *= scale;
                cos[i][k] *= scale;
            }
        }
        // Remove the cosine terms' offset at t = 0 so q(0) = centre.
        let mut c = centre.to_vec();
        for i in 0..n {
            for k in 0..harmonics {
                c[i] -= cos[i][k] / ((k + 1) as f64 * omega);
            }
        }
        Self {
            omega,
            centre: c,
            sin,
            cos,
        }
    }

    /// `(q, q̇, q̈)` at `t`.
    pub fn sample(&self, t: f64, q: &mut [f64], v: &mut [f64], a: &mut [f64]) {
        for i in 0..self.centre.len() {
            let (mut qi, mut vi, mut ai) = (self.centre[i], 0.0, 0.0);
            for k in 0..self.sin[i].len() {
                let w = (k + 1) as f64 * self.omega;
                let (s, c) = (w * t).sin_cos();
                qi += (self.sin[i][k] * s + self.cos[i][k] * c) / w;
                vi += self.sin[i][k] * c - self.cos[i][k] * s;
                ai += -w * (self.sin[i][k] * s + self.cos[i][k] * c);
            }
            q[i] = qi;
            v[i] = vi;
            a[i] = ai;
        }
    }
}

/// Damped least-squares inverse kinematics of frame `tip` to `target`, from `seed`.
/// Errors when the pose is not reached within `tol` (m / rad) in 200 iterations; joint
/// limits are respected by clamping.
pub fn inverse_kinematics(
    model: &Model,
    tip: FrameId,
    target: &Se3,
    seed: &[f64],
    tol: f64,
) -> Result<Vec<f64>, Error> {
    let mut q = seed.to_vec();
    let mut ws = IkWorkspace::new(model);
    ws.solve(model, tip, target, &mut q, tol)?;
    Ok(q)
}

/// The buffers of [`inverse_kinematics`], kept for a sequence of solves (a joint reference
/// solves once per tick of a path): the same iteration, no allocation per solve.
pub(crate) struct IkWorkspace {
    data: Data,
    j: Matrix6xX<f64>,
    jt: MatrixXx6<f64>,
    dq: DVector<f64>,
}

impl IkWorkspace {
    pub(crate) fn new(model: &Model) -> Self {
        Self {
            data: Data::new(model),
            j: Matrix6xX::zeros(model.nv()),
            jt: MatrixXx6::zeros(model.nv()),
            dq: DVector::zeros(model.nv()),
        }
    }

    /// [`inverse_kinematics`] from `q` in place; on an error `q` holds the last iterate.
    pub(crate) fn solve(
        &mut self,
        model: &Model,
        tip: FrameId,
        target: &Se3,
        q: &mut [f64],
        tol: f64,
    ) -> Result<(), Error> {
        let lambda2 = 1e-4;
        let mut err = f64::INFINITY;
        for _ in 0..200 {
            forward_kinematics(model, &mut self.data, q)?;
            let e = pose_error(target, self.data.world_from_frame(tip));
            err = e.norm();
            if err < tol {
                return Ok(());
            }
            frame_jacobian(model, &self.data, tip, &mut self.j)?;
            self.j.transpose_to(&mut self.jt);
            let jjt = &self.j * &self.jt + Matrix6::identity() * lambda2;
            let Some(chol) = jjt.cholesky() else { break };
            self.jt.mul_to(&chol.solve(&e), &mut self.dq);
            for (i, joint) in model.joints().iter().enumerate() {
                q[i] = (q[i] + self.dq[i]).clamp(joint.limits.lower, joint.limits.upper);
            }
        }
        Err(Error::Unreachable { error: err })
    }
}

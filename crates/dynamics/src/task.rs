//! Task-space (operational-space) dynamics of a frame: `Λ ẍ + μ ẋ + p = F`, `τ = Jᵀ F`,
//! with a damped inverse near singularities (`docs/paper.md`).

use nalgebra::{Matrix6, Vector6};
use rac_kinematics::{
    FrameId, Model, check_vector, forward_kinematics_unchecked,
    frame_jacobian_time_variation_unchecked, frame_jacobian_unchecked, velocities_unchecked,
};

use crate::coriolis::{
    mass_coriolis_gravity_one_body, mass_coriolis_gravity_passes, mass_coriolis_gravity_sweep,
    mass_gravity_sweep,
};
use crate::crba::{factorize_mass_matrix, solve_column, world_axes_and_inertias};
use crate::data::Data;
use crate::error::Error;
use crate::inertia::OriginInertia;
use crate::task_types::TaskSpace;
use wide::{f64x2, f64x4};

/// How the task-space transformation treats (near-)singular Jacobians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskSpaceConfig {
    /// Below this smallest singular value of `J` the inverse is damped (default 0.02; `J`
    /// mixes m/rad and rad/rad rows, so this is a length scale of about 2 cm).
    pub singular_threshold: f64,
    /// Largest damping `λ` of the damped least-squares inverse, reached at σ = 0
    /// (default 0.05).
    pub max_damping: f64,
    /// Compute the exact smallest singular value (eigenvalues of `J Jᵀ`, ≈1.5 µs) instead
    /// of the cheap lower bound `1/‖J⁻¹‖_F` (within a factor √6 of the true value and
    /// exact in the limit of one vanishing singular value). Default false.
    pub exact_singular_values: bool,
}

impl TaskSpaceConfig {
    /// Checks the fields: a finite threshold ≥ 0, and a finite damping > 0 whenever the
    /// threshold is > 0 (a zero damping would make the damped inverse singular exactly
    /// where it is needed).
    pub fn validate(&self) -> Result<(), Error> {
        if !(self.singular_threshold.is_finite() && self.singular_threshold >= 0.0) {
            return Err(Error::Config {
                field: "singular_threshold",
                value: self.singular_threshold,
                reason: "must be finite and >= 0",
            });
        }
        if !(self.max_damping.is_finite()
            && (self.max_damping > 0.0 || self.singular_threshold == 0.0))
        {
            return Err(Error::Config {
                field: "max_damping",
                value: self.max_damping,
                reason: "must be finite and > 0 (or singular_threshold 0: no damping)",
            });
        }
        Ok(())
    }
}

impl Default for TaskSpaceConfig {
    fn default() -> Self {
        Self {
            singular_threshold: 0.02,
            max_damping: 0.05,
            exact_singular_values: false,
        }
    }
}

fn damping(sigma: f64, cfg: &TaskSpaceConfig) -> f64 {
    if sigma >= cfg.singular_threshold {
        0.0
    } else {
        let r = (sigma / cfg.singular_threshold).clamp(0.0, 1.0);
        cfg.max_damping * (1.0 - r * r).sqrt()
    }
}

/// Computes, for frame `frame` at `(q, q̇)`: FK, the frame Jacobian and `J̇`, `M`, `C`, `g`,
/// and the task-space `Λ`, `μ`, `p`, `J⁻¹` with the singular-value margin. Never returns
/// NaN for finite inputs: below the threshold the inverse is damped and flagged.
pub fn task_space<'d>(
    model: &Model,
    data: &'d mut Data,
    frame: FrameId,
    q: &[f64],
    v: &[f64],
    cfg: &TaskSpaceConfig,
) -> Result<&'d TaskSpace, Error> {
    task_space_with_inertias(model, model.body_inertias(), data, frame, q, v, cfg)
}

/// [`task_space`] with the body inertias replaced by `bodies` (one per joint, in joint
/// frames: e.g. an estimated model), without building a new [`Model`]. Armature is the
/// model's. `bodies` is not checked for physical consistency (project it first).
pub fn task_space_with_inertias<'d>(
    model: &Model,
    bodies: &[rac_kinematics::Inertia],
    data: &'d mut Data,
    frame: FrameId,
    q: &[f64],
    v: &[f64],
    cfg: &TaskSpaceConfig,
) -> Result<&'d TaskSpace, Error> {
    bundle(model, bodies, data, frame, q, v, cfg, true)
}

/// [`task_space`] without the velocity-product terms: FK, the frame Jacobian, `ẋ = J q̇`,
/// `M`, `g`, `Λ`, `p`, `J⁻¹` and the singular-value margin, the same numbers bit for bit,
/// but no `C`, `J̇`, `J̇ q̇` or `μ` — which are left zero, with [`TaskSpace::coriolis`] false
/// (and `Data::coriolis` zero). For a law that needs none of them (a task-space PD with
/// gravity compensation), whose simulated paper cycle this makes 12 % faster (`docs/perf.md`).
pub fn task_space_without_coriolis<'d>(
    model: &Model,
    data: &'d mut Data,
    frame: FrameId,
    q: &[f64],
    v: &[f64],
    cfg: &TaskSpaceConfig,
) -> Result<&'d TaskSpace, Error> {
    bundle(model, model.body_inertias(), data, frame, q, v, cfg, false)
}

/// The bundle with (`coriolis`) or without the velocity-product terms.
#[allow(clippy::too_many_arguments)]
fn bundle<'d>(
    model: &Model,
    bodies: &[rac_kinematics::Inertia],
    data: &'d mut Data,
    frame: FrameId,
    q: &[f64],
    v: &[f64],
    cfg: &TaskSpaceConfig,
    coriolis: bool,
) -> Result<&'d TaskSpace, Error> {
    cfg.validate()?;
    check_bodies(model, bodies)?;
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    rac_kinematics::check_frame(model, frame)?;
    check_vector("v", v, model.nv())?;
    let f = model
        .frames()
        .get(frame.0)
        .ok_or_else(|| rac_kinematics::Error::UnknownFrame(format!("#{}", frame.0)))?;
    if f.parent.is_none() {
        return Err(Error::FrameOnBase(f.name.clone()));
    }
    forward_kinematics_unchecked(model, &mut data.kin, q);
    if coriolis {
        velocities_unchecked(model, &mut data.kin, v);
        mass_coriolis_gravity_passes(model, bodies, data, v);
    } else {
        world_axes_and_inertias(model, bodies, data);
        mass_gravity_sweep(model, data);
    }
    let t = &mut data.task;
    t.placement = *data.kin.world_from_frame(frame);
    frame_jacobian_unchecked(model, &data.kin, frame, &mut t.jacobian);
    // ẋ = J q̇ and the bias J̇ q̇ from the two Jacobians just formed (the bias as a product:
    // kinematics' own frame_acceleration_bias would walk the chain's cross products again).
    t.velocity = Vector6::zeros();
    t.bias_acceleration = Vector6::zeros();
    if coriolis {
        frame_jacobian_time_variation_unchecked(model, &data.kin, frame, &mut t.jacobian_dot);
        for (k, vk) in v.iter().enumerate() {
            t.velocity += t.jacobian.column(k) * *vk;
            t.bias_acceleration += t.jacobian_dot.column(k) * *vk;
        }
    } else {
        t.jacobian_dot.fill(0.0);
        for (k, vk) in v.iter().enumerate() {
            t.velocity += t.jacobian.column(k) * *vk;
        }
    }
    t.coriolis = coriolis;
    if model.nv() == 6 {
        square_inverse(&mut data.task, cfg);
        square_task_space(data, coriolis);
    } else {
        redundant_task_space(model, data, cfg)?;
    }
    finite_task_space(&data.task)?;
    Ok(&data.task)
}

/// [`task_space`] into `nominal` and [`task_space_with_inertias`] with `bodies` into
/// `estimated`, for the same frame and state, sharing everything that does not depend on
/// the inertias: the second bundle reuses the first's kinematics, axes, Jacobians and (for
/// a 6-joint arm) the Jacobian's inverse, and computes only its `M`, `C`, `g` and the
/// task-space reduction. A controller whose feedback uses the nominal model and whose
/// feed-forward uses an estimate needs exactly this pair. `estimated`'s kinematic workspace
/// (`estimated.kin`) is not touched. Errors are the two calls' errors; `estimated` is
/// checked before anything runs, and `nominal` is filled even when the estimated reduction
/// then fails.
///
/// `M`, `C` and `g` are linear in the inertias, so when `bodies` differs from the model's
/// own in one body only (a payload estimate) they are the nominal ones plus that body's
/// share (`mass_coriolis_gravity_one_body`): equal to the separate call to rounding
/// (`tests/tests/dynamics_identities.rs` holds them to 1e-12 of their scale), and a
/// quarter of the separate sweep's work. With no body different they are the nominal ones,
/// and with two or more the separate sweep runs: both equal the separate call bit for bit.
#[allow(clippy::too_many_arguments)]
pub fn task_space_pair(
    model: &Model,
    bodies: &[rac_kinematics::Inertia],
    nominal: &mut Data,
    estimated: &mut Data,
    frame: FrameId,
    q: &[f64],
    v: &[f64],
    cfg: &TaskSpaceConfig,
) -> Result<(), Error> {
    check_bodies(model, bodies)?;
    estimated.check(model)?;
    task_space(model, nominal, frame, q, v, cfg)?;
    estimated.psi.copy_from_slice(&nominal.psi);
    let own = model.body_inertias();
    let mut changed = (0..bodies.len()).filter(|&i| bodies[i] != own[i]);
    match (changed.next(), changed.next()) {
        (None, _) => {
            estimated.m.copy_from(&nominal.m);
            estimated.c.copy_from(&nominal.c);
            estimated.g.copy_from(&nominal.g);
            estimated.factorized = false;
        }
        (Some(k), None) => {
            let x = nominal.kin.world_from_joint(k);
            let dy = OriginInertia::from_body(&bodies[k], x)
                .minus(&OriginInertia::from_body(&own[k], x));
            mass_coriolis_gravity_one_body(model, nominal, estimated, k, &dy);
        }
        _ => {
            for (i, (y, b)) in estimated.ycrb.iter_mut().zip(bodies).enumerate() {
                *y = OriginInertia::from_body(b, nominal.kin.world_from_joint(i));
            }
            mass_coriolis_gravity_sweep(model, estimated, v);
        }
    }
    estimated.task.copy_kinematics_from(&nominal.task);
    if model.nv() == 6 {
        square_task_space(estimated, true);
    } else {
        redundant_task_space(model, estimated, cfg)?;
    }
    finite_task_space(&estimated.task)
}

/// One body inertia per joint.
fn check_bodies(model: &Model, bodies: &[rac_kinematics::Inertia]) -> Result<(), Error> {
    if bodies.len() == model.nv() {
        Ok(())
    } else {
        Err(rac_kinematics::Error::DimensionMismatch {
            what: "bodies",
            expected: model.nv(),
            got: bodies.len(),
        }
        .into())
    }
}

fn finite_task_space(t: &TaskSpace) -> Result<(), Error> {
    crate::error::finite_result("task space (Λ)", t.lambda.as_slice())?;
    crate::error::finite_result("task space (μ)", t.mu.as_slice())?;
    crate::error::finite_result("task space (p)", t.p.as_slice())?;
    Ok(())
}

/// `J⁻¹` of a square Jacobian (damped below the threshold) and the singular-value margin,
/// into `t`.
fn square_inverse(t: &mut TaskSpace, cfg: &TaskSpaceConfig) {
    let j = Matrix6::from_fn(|r, c| t.jacobian[(r, c)]);
    let inv = inverse6(&j).filter(|i| crate::error::all_finite(i.as_slice()));
    let sigma = if cfg.exact_singular_values {
        nalgebra::SymmetricEigen::new(j * j.transpose())
            .eigenvalues
            .min()
            .max(0.0)
            .sqrt()
    } else {
        inv.map_or(0.0, |i| 1.0 / i.norm())
    };
    let lambda = damping(sigma, cfg);
    let j_inv = match inv {
        Some(i) if lambda == 0.0 => i,
        _ => {
            let lambda = if lambda == 0.0 {
                cfg.max_damping
            } else {
                lambda
            };
            let a = j * j.transpose() + Matrix6::identity() * (lambda * lambda);
            // SPD for λ > 0, so Cholesky succeeds; fall back to zero (no task-space motion).
            let a_inv = a
                .cholesky()
                .map(|c| c.inverse())
                .unwrap_or_else(Matrix6::zeros);
            t.damping = lambda;
            j.transpose() * a_inv
        }
    };
    t.damped = lambda > 0.0 || inv.is_none();
    if !t.damped {
        t.damping = 0.0;
    }
    t.sigma_min = sigma;
    t.sigma_min_exact = cfg.exact_singular_values;
    t.j_inv = j_inv;
    t.square = true;
}

/// `a⁻¹` by Gauss–Jordan elimination with partial pivoting (the row of the largest entry in
/// the column as pivot, as nalgebra's LU), on rows held as fixed arrays so the row updates
/// are straight-line vector code; `None` when a pivot is zero or not finite. The same
/// arithmetic cost as an LU and its inverse, without nalgebra's generic, run-time-sized
/// loops (a tenth of the paper control tick went to them).
fn inverse6(a: &Matrix6<f64>) -> Option<Matrix6<f64>> {
    // Row r of `[a | 1]`: a's row in lanes 0..6, the identity's in 6..12.
    let mut rows: [[f64; 12]; 6] = std::array::from_fn(|r| {
        std::array::from_fn(|k| match k {
            0..6 => a[(r, k)],
            _ if k - 6 == r => 1.0,
            _ => 0.0,
        })
    });
    for c in 0..6 {
        let mut p = c;
        for r in c + 1..6 {
            if rows[r][c].abs() > rows[p][c].abs() {
                p = r;
            }
        }
        let pivot = rows[p][c];
        if !(pivot != 0.0 && pivot.is_finite()) {
            return None;
        }
        rows.swap(c, p);
        let inv = 1.0 / pivot;
        let pivot_row: [f64; 12] = std::array::from_fn(|k| rows[c][k] * inv);
        for (r, row) in rows.iter_mut().enumerate() {
            if r == c {
                *row = pivot_row;
            } else {
                let f = row[c];
                for (x, y) in row.iter_mut().zip(&pivot_row) {
                    *x -= f * y;
                }
            }
        }
    }
    Some(Matrix6::from_fn(|r, k| rows[r][k + 6]))
}

/// `Λ = J⁻ᵀ M J⁻¹`, `μ = J⁻ᵀ (C − M J⁻¹ J̇) J⁻¹` (zero without `coriolis`), `p = J⁻ᵀ g` from
/// the `J⁻¹` in `data.task`.
fn square_task_space(data: &mut Data, coriolis: bool) {
    let t = &mut data.task;
    let m = Matrix6::from_fn(|r, c| data.m[(r, c)]);
    let g = Vector6::from_fn(|r, _| data.g[r]);
    let j_inv = t.j_inv;
    let jit = j_inv.transpose();
    let m_jinv = mul6(&m, &j_inv);
    t.lambda = mul6(&jit, &m_jinv);
    t.mu = if coriolis {
        let jd = Matrix6::from_fn(|r, c| t.jacobian_dot[(r, c)]);
        let cm = Matrix6::from_fn(|r, c| data.c[(r, c)]);
        mul6(&mul6(&jit, &(cm - mul6(&m_jinv, &jd))), &j_inv)
    } else {
        Matrix6::zeros()
    };
    t.p = jit * g;
}

/// `a b` for 6×6 matrices, each column of the product as `Σ_k a_k b_kj` over `a`'s columns
/// held in a four-lane and a two-lane register: nalgebra's product's sums in its order (the
/// same numbers bit for bit, a unit test holds it), about a quarter faster.
fn mul6(a: &Matrix6<f64>, b: &Matrix6<f64>) -> Matrix6<f64> {
    let s = a.as_slice();
    let cols: [(f64x4, f64x2); 6] = std::array::from_fn(|k| {
        let c = &s[6 * k..6 * k + 6];
        (
            f64x4::from([c[0], c[1], c[2], c[3]]),
            f64x2::from([c[4], c[5]]),
        )
    });
    let mut out = Matrix6::zeros();
    for (j, o) in out.as_mut_slice().chunks_exact_mut(6).enumerate() {
        let e = |k: usize| b[(k, j)];
        let (mut hi, mut lo) = (
            cols[0].0 * f64x4::splat(e(0)),
            cols[0].1 * f64x2::splat(e(0)),
        );
        for (k, (ch, cl)) in cols.iter().enumerate().skip(1) {
            hi += *ch * f64x4::splat(e(k));
            lo += *cl * f64x2::splat(e(k));
        }
        o[..4].copy_from_slice(&hi.to_array());
        o[4..].copy_from_slice(&lo.to_array());
    }
    out
}

fn redundant_task_space(
    model: &Model,
    data: &mut Data,
    cfg: &TaskSpaceConfig,
) -> Result<(), Error> {
    factorize_mass_matrix(model, data)?;
    let n = model.nv();
    let t = &mut data.task;
    for r in 0..6 {
        for k in 0..n {
            data.minv_jt[(k, r)] = t.jacobian[(r, k)];
        }
        let col = data.minv_jt.column_mut(r);
        solve_column(model, &data.ltdl, &data.d_inv, col.data.into_slice_mut());
    }
    let mut a = Matrix6::zeros();
    let mut jjt = Matrix6::zeros();
    for r in 0..6 {
        for c in 0..6 {
            let mut s = 0.0;
            let mut s2 = 0.0;
            for k in 0..n {
                s += t.jacobian[(r, k)] * data.minv_jt[(k, c)];
                s2 += t.jacobian[(r, k)] * t.jacobian[(c, k)];
            }
            a[(r, c)] = s;
            jjt[(r, c)] = s2;
        }
    }
    let sigma = if cfg.exact_singular_values {
        nalgebra::SymmetricEigen::new(jjt)
            .eigenvalues
            .min()
            .max(0.0)
            .sqrt()
    } else {
        jjt.cholesky()
            .map_or(0.0, |c| 1.0 / c.inverse().norm().sqrt())
    };
    let mut lambda = damping(sigma, cfg);
    let mut inv = (a + Matrix6::identity() * (lambda * lambda))
        .cholesky()
        .map(|c| c.inverse());
    if inv.is_none() {
        lambda = cfg.max_damping;
        inv = (a + Matrix6::identity() * (lambda * lambda))
            .cholesky()
            .map(|c| c.inverse());
    }
    t.lambda = inv.unwrap_or_else(Matrix6::zeros);
    t.sigma_min = sigma;
    t.sigma_min_exact = cfg.exact_singular_values;
    t.damped = lambda > 0.0;
    t.damping = lambda;
    t.mu = Matrix6::zeros();
    t.p = Vector6::zeros();
    t.j_inv = Matrix6::zeros();
    t.square = false;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_six_by_six_product_is_nalgebras_bit_for_bit() {
        let mut seed: u64 = 11;
        let mut draw = || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 4.0 - 2.0
        };
        for _ in 0..200 {
            let a = Matrix6::from_fn(|_, _| draw());
            let b = Matrix6::from_fn(|_, _| draw());
            let (x, y) = (a * b, mul6(&a, &b));
            for (p, q) in x.iter().zip(y.iter()) {
                assert_eq!(p.to_bits(), q.to_bits());
            }
        }
    }

    #[test]
    fn the_six_by_six_inverse_is_an_inverse_and_refuses_singular_matrices() {
        // A well-conditioned matrix, one that needs row swaps (zeros on the diagonal), and a
        // badly scaled one (a Jacobian's m/rad rows beside rad/rad ones).
        let a = Matrix6::from_fn(|r, c| {
            ((r * 7 + c * 3) % 11) as f64 * 0.1 + if r == c { 2.0 } else { 0.0 }
        });
        let b = Matrix6::from_fn(|r, c| {
            if (r + 1) % 6 == c {
                1.0 + r as f64
            } else {
                0.0
            }
        });
        let d = Matrix6::from_fn(|r, c| {
            let s = if r < 3 { 1e-3 } else { 1.0 };
            s * (((r * 5 + c * 2) % 7) as f64 - 3.0 + if r == c { 9.0 } else { 0.0 })
        });
        for m in [a, b, d] {
            let inv = inverse6(&m).expect("regular");
            let lu = m.lu().try_inverse().expect("regular");
            assert!((inv * m - Matrix6::identity()).norm() <= 1e-13);
            assert!((inv - lu).norm() <= 1e-13 * lu.norm());
        }
        let mut singular = a;
        for c in 0..6 {
            singular[(4, c)] = 2.0 * singular[(1, c)];
        }
        let mut zero_column = a;
        zero_column.column_mut(2).fill(0.0);
        assert!(inverse6(&zero_column).is_none());
        // Rank 5 in exact arithmetic: no inverse, or one that the caller's finiteness check
        // and damping catch (a pivot of rounding size gives huge entries).
        assert!(inverse6(&singular).is_none_or(|i| i.norm() > 1e12));
        let mut nan = a;
        nan[(3, 3)] = f64::NAN;
        assert!(inverse6(&nan).is_none_or(|i| i.iter().any(|x| !x.is_finite())));
    }
}

//! The controller's model: the nominal one with seeded, documented parameter errors.
//!
//! Each body's mass and rotational inertia are scaled by `1 + σ_m u` and `1 + σ_I u'`
//! (`u, u'` uniform in `[−1, 1]`, independent per body), and its COM shifted by up to `σ_c`
//! metres per axis. The result is checked like a URDF body (a draw that is not physical is
//! redrawn with the next numbers of the stream). Then each joint's viscous and Coulomb
//! friction are scaled by `1 + σ_f u` (drawn after every body, so the bodies of a seed do not
//! depend on σ_f).

use rac_kinematics::{Inertia, Model};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::Error;

/// Sizes of the parameter errors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perturbation {
    /// Relative mass error σ_m.
    pub mass: f64,
    /// COM shift σ_c (m).
    pub com: f64,
    /// Relative inertia error σ_I.
    pub inertia: f64,
    /// Relative joint-friction error σ_f (viscous and Coulomb).
    pub friction: f64,
}

impl Default for Perturbation {
    fn default() -> Self {
        Self {
            mass: 0.15,
            com: 0.01,
            inertia: 0.2,
            friction: 0.3,
        }
    }
}

/// `model` with its bodies perturbed by `p`, from `seed`.
pub fn perturbed(model: &Model, p: &Perturbation, seed: u64) -> Result<Model, Error> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut bodies = Vec::with_capacity(model.nv());
    for (b, j) in model.body_inertias().iter().zip(model.joints()) {
        let mut tries = 0;
        loop {
            let mut u = || rng.random_range(-1.0..=1.0);
            let cand = Inertia::new(
                b.mass * (1.0 + p.mass * u()),
                b.com + nalgebra::Vector3::new(u(), u(), u()) * p.com,
                b.rot_inertia * (1.0 + p.inertia * u()),
            );
            if rac_kinematics::check_inertia(&j.name, &cand).is_ok() && cand.mass >= 0.0 {
                bodies.push(cand);
                break;
            }
            tries += 1;
            if tries > 100 {
                return Err(Error::Config(format!(
                    "cannot draw a physical perturbation of `{}`",
                    j.name
                )));
            }
        }
    }
    let mut damping = Vec::with_capacity(model.nv());
    let mut coulomb = Vec::with_capacity(model.nv());
    for j in model.joints() {
        damping.push(j.damping * (1.0 + p.friction * rng.random_range(-1.0..=1.0)));
        coulomb.push(j.friction * (1.0 + p.friction * rng.random_range(-1.0..=1.0)));
    }
    Ok(model
        .clone()
        .with_body_inertias(&bodies)?
        .with_friction(&damping, &coulomb)?)
}

//! Fixtures shared by the benches: the models (rv4f from `models/`, ur5 and panda from
//! `tests/reference/urdf/`) and seeded states within joint limits. A module of the bench
//! targets rather than a library, so that `cargo test --workspace` never compiles the
//! baselines (k and dynibo bring two more nalgebra versions).

// Each bench target compiles this module and uses part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use rac_kinematics::Model;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One benchmark subject.
pub struct Subject {
    /// Short name used in bench ids.
    pub name: &'static str,
    /// URDF path.
    pub urdf: PathBuf,
    /// Tip link.
    pub tip: &'static str,
    /// The loaded model.
    pub model: Model,
    /// A joint configuration within limits.
    pub q: Vec<f64>,
    /// A joint velocity.
    pub v: Vec<f64>,
    /// A joint acceleration.
    pub a: Vec<f64>,
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// The subjects available on this machine.
pub fn subjects() -> Vec<Subject> {
    let refs = root().join("tests/reference/urdf");
    let list = vec![
        ("rv4f", root().join("models/rv4f.urdf"), "tcp"),
        ("ur5", refs.join("ur5_robot.urdf"), "tool0"),
        ("panda", refs.join("panda.urdf"), "panda_hand_tcp"),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    list.into_iter()
        .map(|(name, urdf, tip)| {
            let model = Model::from_urdf_path(&urdf)
                .unwrap_or_else(|e| panic!("bench subject {}: {e}", urdf.display()));
            let q = model
                .joints()
                .iter()
                .map(|j| {
                    let lo = j.limits.lower.max(-3.0);
                    let hi = j.limits.upper.min(3.0);
                    rng.random_range(lo..=hi)
                })
                .collect();
            let n = model.nv();
            let v = (0..n).map(|_| rng.random_range(-2.0..=2.0)).collect();
            let a = (0..n).map(|_| rng.random_range(-2.0..=2.0)).collect();
            Subject {
                name,
                urdf,
                tip,
                model,
                q,
                v,
                a,
            }
        })
        .collect()
}

/// The dynibo baseline for a subject and, for each dynibo joint, the index of the same joint
/// in the rac model; `None` (with a note) when dynibo rejects the URDF (it refuses panda's
/// mimic finger).
pub fn dynibo_robot(s: &Subject) -> Option<(dynibo::Robot, Vec<usize>)> {
    let robot = match dynibo::Robot::from_urdf(&s.urdf) {
        Ok(r) => r,
        Err(e) => {
            eprintln!(
                "note: dynibo cannot load {}: {e:?}; no dynibo baseline",
                s.name
            );
            return None;
        }
    };
    let order = (0..robot.joint_count())
        .map(|i| {
            robot
                .joint_name(i)
                .ok()
                .and_then(|n| s.model.joint_id(n).ok())
                .map(|j| j.0)
        })
        .collect::<Option<Vec<usize>>>()?;
    Some((robot, order))
}

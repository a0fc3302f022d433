//! Helpers shared by the integration tests: where the repository is, and the Pinocchio
//! reference files it holds (`tests/reference/`).

#![allow(clippy::print_stdout)]

pub mod alloc;

use std::path::{Path, PathBuf};

use nalgebra::{DMatrix, DVector};
use serde::Deserialize;

/// The repository root.
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default()
}

/// A bundled model file under `models/`.
pub fn model_path(file: &str) -> PathBuf {
    repo_root().join("models").join(file)
}

/// The Pinocchio references in the repository (`tests/reference/`, written by its
/// `generate.py`). A missing folder fails the test that asked: references never skip.
pub fn reference_dir() -> PathBuf {
    let dir = repo_root().join("tests").join("reference");
    assert!(
        dir.join("urdf").is_dir(),
        "{} is missing: the Pinocchio references belong to the repository (see its generate.py)",
        dir.display()
    );
    dir
}

/// The robots of `tests/reference/`.
pub const REFERENCE_ROBOTS: [&str; 5] = ["ur5_robot", "panda", "rv4f", "ur10_robot", "kinova"];

/// One sample of a reference file (fields that may be null are options).
#[derive(Debug, Deserialize)]
#[allow(missing_docs)]
pub struct Sample {
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    pub tau: Vec<f64>,
    #[serde(rename = "M")]
    pub m: Vec<Vec<f64>>,
    #[serde(rename = "C")]
    pub c: Vec<Vec<f64>>,
    pub g: Vec<f64>,
    pub ee_placement: Vec<Vec<f64>>,
    pub ee_jacobian_lwa: Vec<Vec<f64>>,
    #[serde(rename = "ee_dJdt_lwa")]
    pub ee_djdt_lwa: Vec<Vec<f64>>,
    #[serde(rename = "ee_dJdt_v_lwa")]
    pub ee_djdt_v_lwa: Vec<f64>,
    pub lambda: Option<Vec<Vec<f64>>>,
    pub aba_tau: Vec<f64>,
    pub aba_ddq: Vec<f64>,
    pub regressor: Vec<Vec<f64>>,
    pub task_mu: Option<Vec<Vec<f64>>>,
    pub task_p: Option<Vec<f64>>,
    pub link_placements: std::collections::BTreeMap<String, Vec<Vec<f64>>>,
}

/// A whole reference file.
#[derive(Debug, Deserialize)]
#[allow(missing_docs)]
pub struct Reference {
    pub robot: String,
    pub urdf_file: String,
    pub joint_names: Vec<String>,
    pub ee_frame: String,
    pub dynamic_parameters: Vec<f64>,
    pub samples: Vec<Sample>,
}

impl Reference {
    /// Reads `<dir>/<robot>.json`.
    pub fn load(dir: &Path, robot: &str) -> Reference {
        let text = std::fs::read_to_string(dir.join(format!("{robot}.json")))
            .unwrap_or_else(|e| panic!("reading {robot}.json: {e}"));
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("parsing {robot}.json: {e}"))
    }
}

/// Rows → matrix.
pub fn matrix(rows: &[Vec<f64>]) -> DMatrix<f64> {
    let r = rows.len();
    let c = rows.first().map_or(0, Vec::len);
    DMatrix::from_fn(r, c, |i, j| rows[i][j])
}

/// Slice → vector.
pub fn vector(x: &[f64]) -> DVector<f64> {
    DVector::from_column_slice(x)
}

/// Permutation `perm[k]` = index in the model of the reference's k-th joint.
pub fn permutation(model_names: &[&str], reference_names: &[String]) -> Vec<usize> {
    reference_names
        .iter()
        .map(|n| {
            model_names
                .iter()
                .position(|m| m == n)
                .unwrap_or_else(|| panic!("joint {n} missing from the model"))
        })
        .collect()
}

/// Reorders a reference vector into model order.
pub fn to_model_order(perm: &[usize], x: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; x.len()];
    for (k, &i) in perm.iter().enumerate() {
        out[i] = x[k];
    }
    out
}

/// Relative agreement: `|a - b|_max <= tol * max(1, |b|_max)`.
pub fn assert_close(what: &str, a: &DMatrix<f64>, b: &DMatrix<f64>, tol: f64) {
    assert_eq!(a.shape(), b.shape(), "{what}: shapes differ");
    let scale = b.abs().max().max(1.0);
    let err = (a - b).abs().max();
    assert!(
        err <= tol * scale,
        "{what}: max abs error {err:e} exceeds {tol:e} x {scale}\n ours {a}\n ref {b}"
    );
}

/// Every URDF under `models/`, with a sensible tip frame (the last frame of the deepest
/// chain: the frame attached to the highest joint index).
pub fn bundled_models() -> Vec<(String, rac_kinematics::Model)> {
    let mut out = Vec::new();
    let mut paths: Vec<_> = std::fs::read_dir(repo_root().join("models"))
        .map(|d| d.filter_map(Result::ok).map(|e| e.path()).collect())
        .unwrap_or_default();
    paths.sort();
    for p in paths {
        if p.extension().is_some_and(|e| e == "urdf") {
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let model = rac_kinematics::Model::from_urdf_path(&p)
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            out.push((name, model));
        }
    }
    assert!(!out.is_empty(), "no models found");
    out
}

/// Uniform random configuration within limits (±π for unlimited joints).
pub fn random_q(model: &rac_kinematics::Model, rng: &mut impl rand::Rng) -> Vec<f64> {
    model
        .joints()
        .iter()
        .map(|j| {
            let lo = if j.limits.lower.is_finite() {
                j.limits.lower
            } else {
                -std::f64::consts::PI
            };
            let hi = if j.limits.upper.is_finite() {
                j.limits.upper
            } else {
                std::f64::consts::PI
            };
            rng.random_range(lo..=hi)
        })
        .collect()
}

/// Uniform random vector in `[-r, r]^n`.
pub fn random_vec(n: usize, r: f64, rng: &mut impl rand::Rng) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-r..=r)).collect()
}

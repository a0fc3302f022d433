//! Scenario `models`: the dynamics identities on every model in `models/`, and agreement with
//! the Pinocchio references of `tests/reference/` (ur5, panda, the RV-4F, ur10, kinova).

use nalgebra::{DMatrix, DVector};
use rac_dynamics::{
    Data, aba, coriolis_matrix, crba, gravity, inertial_parameters, joint_torque_regressor, rnea,
};
use rac_kinematics::Model;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

use super::{Args, Check, Outcome};

fn random_state(model: &Model, rng: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let q = model
        .joints()
        .iter()
        .map(|j| {
            rng.random_range(
                j.limits.lower.max(-std::f64::consts::PI)
                    ..=j.limits.upper.min(std::f64::consts::PI),
            )
        })
        .collect();
    let n = model.nv();
    (
        q,
        (0..n).map(|_| rng.random_range(-2.0..=2.0)).collect(),
        (0..n).map(|_| rng.random_range(-2.0..=2.0)).collect(),
    )
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).abs().max() / b.abs().max().max(1.0)
}

fn col(x: &[f64]) -> DMatrix<f64> {
    DMatrix::from_column_slice(x.len(), 1, x)
}

/// Worst residuals of the identities over `samples` random states.
fn identities(model: &Model, samples: usize, seed: u64) -> anyhow::Result<[f64; 5]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut d = Data::new(model);
    let mut worst = [0.0f64; 5];
    let h = 1e-6;
    for _ in 0..samples {
        let (q, v, a) = random_state(model, &mut rng);
        let tau = rnea(model, &mut d, &q, &v, &a)?.clone();
        let m = crba(model, &mut d, &q)?.clone();
        let c = coriolis_matrix(model, &mut d, &q, &v)?.clone();
        let g = gravity(model, &mut d, &q)?.clone();
        let rhs = &m * DVector::from_column_slice(&a) + &c * DVector::from_column_slice(&v) + &g;
        worst[0] = worst[0].max(rel(&col(tau.as_slice()), &col(rhs.as_slice())));
        let min_eig = m.clone().symmetric_eigen().eigenvalues.min();
        worst[1] = worst[1].max(if min_eig > 0.0 {
            (&m - m.transpose()).abs().max()
        } else {
            f64::INFINITY
        });
        let ddq = aba(model, &mut d, &q, &v, tau.as_slice())?.clone();
        worst[2] = worst[2].max(rel(&col(ddq.as_slice()), &col(&a)));
        let qp: Vec<f64> = q.iter().zip(&v).map(|(x, y)| x + h * y).collect();
        let qm: Vec<f64> = q.iter().zip(&v).map(|(x, y)| x - h * y).collect();
        let mdot =
            (crba(model, &mut d, &qp)?.clone() - crba(model, &mut d, &qm)?.clone()) / (2.0 * h);
        let s = mdot - &c * 2.0;
        worst[3] = worst[3].max((&s + s.transpose()).abs().max() / m.abs().max().max(1.0));
        let y = joint_torque_regressor(model, &mut d, &q, &v, &a)?.clone();
        let arm = DVector::from_iterator(
            model.nv(),
            model.joints().iter().zip(&a).map(|(j, x)| j.armature * x),
        );
        worst[4] = worst[4].max(rel(
            &col((&y * inertial_parameters(model) + arm).as_slice()),
            &col(tau.as_slice()),
        ));
    }
    Ok(worst)
}

fn mat(v: &Value) -> Option<DMatrix<f64>> {
    let rows = v.as_array()?;
    let r: Vec<Vec<f64>> = rows
        .iter()
        .map(|row| {
            row.as_array()
                .map(|x| x.iter().filter_map(Value::as_f64).collect())
        })
        .collect::<Option<_>>()?;
    let nc = r.first().map_or(0, Vec::len);
    Some(DMatrix::from_fn(r.len(), nc, |i, j| r[i][j]))
}

fn vecv(v: &Value) -> Option<Vec<f64>> {
    v.as_array()?.iter().map(Value::as_f64).collect()
}

/// Worst relative error against a Pinocchio reference file: [tau, M, C, g, aba].
fn against_pinocchio(path: &std::path::Path, urdf: &std::path::Path) -> anyhow::Result<[f64; 5]> {
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(path)?)?;
    let model = Model::from_urdf_path(urdf)?;
    let names: Vec<String> = doc["joint_names"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|x| x.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    let perm: Vec<usize> = names
        .iter()
        .map(|n| model.joint_id(n).map(|j| j.0))
        .collect::<Result<_, _>>()?;
    let n = model.nv();
    let to_model = |x: &[f64]| {
        let mut o = vec![0.0; n];
        for (k, &i) in perm.iter().enumerate() {
            o[i] = x[k];
        }
        o
    };
    let back_v = |x: &DVector<f64>| col(&perm.iter().map(|&i| x[i]).collect::<Vec<_>>());
    let back_m = |m: &DMatrix<f64>| DMatrix::from_fn(n, n, |a, b| m[(perm[a], perm[b])]);
    let mut d = Data::new(&model);
    let mut worst = [0.0f64; 5];
    for s in doc["samples"].as_array().into_iter().flatten() {
        let get =
            |k: &str| vecv(&s[k]).ok_or_else(|| anyhow::anyhow!("reference sample lacks `{k}`"));
        let (q, v, a) = (
            to_model(&get("q")?),
            to_model(&get("v")?),
            to_model(&get("a")?),
        );
        let missing = || anyhow::anyhow!("reference sample lacks a matrix");
        worst[0] = worst[0].max(rel(
            &back_v(rnea(&model, &mut d, &q, &v, &a)?),
            &col(&get("tau")?),
        ));
        worst[1] = worst[1].max(rel(
            &back_m(crba(&model, &mut d, &q)?),
            &mat(&s["M"]).ok_or_else(missing)?,
        ));
        worst[2] = worst[2].max(rel(
            &back_m(coriolis_matrix(&model, &mut d, &q, &v)?),
            &mat(&s["C"]).ok_or_else(missing)?,
        ));
        worst[3] = worst[3].max(rel(&back_v(gravity(&model, &mut d, &q)?), &col(&get("g")?)));
        let t = to_model(&get("aba_tau")?);
        worst[4] = worst[4].max(rel(
            &back_v(aba(&model, &mut d, &q, &v, &t)?),
            &col(&get("aba_ddq")?),
        ));
    }
    Ok(worst)
}

/// Runs the scenario.
pub fn run(args: &Args) -> anyhow::Result<Outcome> {
    let samples = if args.quick { 10 } else { 50 };
    let mut checks = Vec::new();
    let mut report = String::from("## Identities on random states\n\n");
    report += &format!(
        "{samples} states per model, seed {}. Residuals are relative to max(1, |reference|).\n\n",
        args.seed
    );
    let mut paths: Vec<_> = std::fs::read_dir(crate::project_root().join("models"))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "urdf"))
        .collect();
    paths.sort();
    for p in &paths {
        let name = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let model = Model::from_urdf_path(p)?;
        let w = identities(&model, samples, args.seed)?;
        checks.push(Check::below(
            format!("{name} rnea = Ma + Cv + g"),
            w[0],
            1e-10,
        ));
        checks.push(Check::below(
            format!("{name} M symmetric positive definite"),
            w[1],
            1e-12,
        ));
        checks.push(Check::below(format!("{name} aba(rnea(a)) = a"), w[2], 1e-8));
        checks.push(Check::below(
            format!("{name} Mdot - 2C skew (finite differences)"),
            w[3],
            1e-6,
        ));
        checks.push(Check::below(format!("{name} Y pi = tau"), w[4], 1e-10));
    }
    let refdir = crate::project_root().join("tests").join("reference");
    {
        report += "## Agreement with Pinocchio 4.1.0\n\nReference values from `tests/reference/` (written by its `generate.py`, 25 states per robot).\n\n";
        for robot in ["ur5_robot", "panda", "rv4f", "ur10_robot", "kinova"] {
            let w = against_pinocchio(
                &refdir.join(format!("{robot}.json")),
                &refdir.join("urdf").join(format!("{robot}.urdf")),
            )?;
            for (k, what) in ["tau", "M", "C", "g", "aba"].iter().enumerate() {
                checks.push(Check::below(
                    format!("{robot} {what} vs Pinocchio"),
                    w[k],
                    1e-9,
                ));
            }
        }
    }
    Ok(Outcome {
        name: "models",
        checks,
        report,
        verdicts: vec![],
        headline: String::new(),
    })
}

//! `cargo xtask dynamics`: kinematics and dynamics at user states, as JSON.

use std::path::PathBuf;

use anyhow::{Context, anyhow, bail};
use nalgebra::{DMatrix, Matrix6xX};
use rac_dynamics::{
    Data, TaskSpaceConfig, aba, coriolis_matrix, crba, gravity, joint_torque_regressor, rnea,
    task_space,
};
use rac_kinematics::{
    Model, forward_kinematics_with_velocity, frame_acceleration_bias, frame_jacobian,
};
use serde_json::{Value, json};

/// Arguments of `cargo xtask dynamics`.
#[derive(clap::Args)]
pub struct Args {
    /// The URDF file.
    #[arg(long)]
    urdf: PathBuf,
    /// The tip link (end-effector frame).
    #[arg(long)]
    tip: String,
    /// A JSON object with a `samples` array of `{"q", "v", "a"}` (and optional `aba_tau`);
    /// an optional `joint_names` gives the order of its vectors.
    #[arg(long)]
    states: PathBuf,
    /// Output file (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn rows(m: &DMatrix<f64>) -> Value {
    Value::Array(
        (0..m.nrows())
            .map(|r| json!(m.row(r).iter().copied().collect::<Vec<f64>>()))
            .collect(),
    )
}

fn get_vec(sample: &Value, key: &str, k: usize, n: usize) -> anyhow::Result<Option<Vec<f64>>> {
    let Some(x) = sample.get(key) else {
        return Ok(None);
    };
    let arr = x
        .as_array()
        .ok_or_else(|| anyhow!("sample {k}: `{key}` is not an array"))?;
    if arr.len() != n {
        bail!(
            "sample {k}: `{key}` has {} entries, the model has {n} joints",
            arr.len()
        );
    }
    let v: Option<Vec<f64>> = arr.iter().map(Value::as_f64).collect();
    v.map(Some)
        .ok_or_else(|| anyhow!("sample {k}: `{key}` has a non-number entry"))
}

/// Runs the command.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let model = Model::from_urdf_path(&args.urdf)
        .with_context(|| format!("loading {}", args.urdf.display()))?;
    let tip = model.frame_id(&args.tip)?;
    let text = std::fs::read_to_string(&args.states)
        .with_context(|| format!("reading {}", args.states.display()))?;
    let input: Value = serde_json::from_str(&text)
        .with_context(|| format!("parsing {}", args.states.display()))?;
    let samples = input
        .get("samples")
        .and_then(Value::as_array)
        .ok_or_else(|| anyhow!("no `samples` array in {}", args.states.display()))?;
    let n = model.nv();
    // perm[k] = model index of the file's k-th joint.
    let names: Vec<String> = match input.get("joint_names") {
        Some(Value::Array(a)) => a
            .iter()
            .map(|x| {
                x.as_str()
                    .map(str::to_owned)
                    .ok_or_else(|| anyhow!("joint_names: not a string"))
            })
            .collect::<anyhow::Result<_>>()?,
        Some(_) => bail!("`joint_names` is not an array"),
        None => model.joint_names().iter().map(|s| s.to_string()).collect(),
    };
    if names.len() != n {
        bail!(
            "`joint_names` has {} names, the model has {n} joints",
            names.len()
        );
    }
    let perm: Vec<usize> = names
        .iter()
        .map(|nm| model.joint_id(nm).map(|j| j.0))
        .collect::<Result<_, _>>()?;
    let to_model = |x: &[f64]| {
        let mut out = vec![0.0; n];
        for (k, &i) in perm.iter().enumerate() {
            out[i] = x[k];
        }
        out
    };
    let vec_out = |x: &[f64]| json!(perm.iter().map(|&i| x[i]).collect::<Vec<f64>>());
    let mat_out = |m: &DMatrix<f64>| {
        rows(&DMatrix::from_fn(m.nrows(), m.ncols(), |r, c| {
            m[(perm[r], perm[c])]
        }))
    };
    let cols_out = |m: &Matrix6xX<f64>| rows(&DMatrix::from_fn(6, n, |r, c| m[(r, perm[c])]));
    let mut d = Data::new(&model);
    let mut j = Matrix6xX::zeros(n);
    let mut out = Vec::with_capacity(samples.len());
    for (k, s) in samples.iter().enumerate() {
        let q = to_model(&get_vec(s, "q", k, n)?.ok_or_else(|| anyhow!("sample {k}: no `q`"))?);
        let v = to_model(&get_vec(s, "v", k, n)?.unwrap_or_else(|| vec![0.0; n]));
        let a = to_model(&get_vec(s, "a", k, n)?.unwrap_or_else(|| vec![0.0; n]));
        forward_kinematics_with_velocity(&model, &mut d.kin, &q, &v)
            .with_context(|| format!("sample {k}"))?;
        frame_jacobian(&model, &d.kin, tip, &mut j)?;
        let placement = d.kin.world_from_frame(tip).to_homogeneous();
        let bias = frame_acceleration_bias(&model, &d.kin, tip, &v)?;
        let tau = rnea(&model, &mut d, &q, &v, &a)?.clone();
        let m = crba(&model, &mut d, &q)?.clone();
        let c = coriolis_matrix(&model, &mut d, &q, &v)?.clone();
        let g = gravity(&model, &mut d, &q)?.clone();
        let aba_ddq = match get_vec(s, "aba_tau", k, n)? {
            Some(t) => Some(aba(&model, &mut d, &q, &v, &to_model(&t))?.clone()),
            None => None,
        };
        let y = joint_torque_regressor(&model, &mut d, &q, &v, &a)?.clone();
        let y_out = rows(&DMatrix::from_fn(n, 10 * n, |r, col| {
            y[(perm[r], 10 * perm[col / 10] + col % 10)]
        }));
        let cfg = TaskSpaceConfig {
            singular_threshold: 0.0,
            ..Default::default()
        };
        let t = task_space(&model, &mut d, tip, &q, &v, &cfg)?.clone();
        // Same rule as the references: Λ is reported only when J M⁻¹ Jᵀ is well conditioned.
        let inv = DMatrix::from_fn(6, 6, |r, cc| t.lambda[(r, cc)]);
        let cond = inv.clone().svd(false, false).singular_values;
        let well = cond.max() / cond.min().max(f64::MIN_POSITIVE) < 1e6 && !t.damped;
        let lambda = if well { rows(&inv) } else { Value::Null };
        let (mu, p) = if well && t.square {
            (
                rows(&DMatrix::from_fn(6, 6, |r, cc| t.mu[(r, cc)])),
                json!(t.p.iter().copied().collect::<Vec<f64>>()),
            )
        } else {
            (Value::Null, Value::Null)
        };
        out.push(json!({
            "ee_placement": rows(&DMatrix::from_fn(4, 4, |r, cc| placement[(r, cc)])),
            "ee_jacobian_lwa": cols_out(&j),
            "ee_dJdt_v_lwa": bias.iter().copied().collect::<Vec<f64>>(),
            "tau": vec_out(tau.as_slice()),
            "M": mat_out(&m),
            "C": mat_out(&c),
            "g": vec_out(g.as_slice()),
            "lambda": lambda,
            "aba_ddq": aba_ddq.map(|x| vec_out(x.as_slice())),
            "regressor": y_out,
            "task_mu": mu,
            "task_p": p,
        }));
    }
    let doc = json!({ "joint_names": names, "tip": args.tip, "samples": out });
    let text = serde_json::to_string_pretty(&doc)?;
    match &args.out {
        Some(path) => {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?
        }
        None => println!("{text}"),
    }
    Ok(())
}

//! `cargo xtask dynamics`: kinematics and dynamics at user states, as JSON — streamed: the
//! states file is read one sample at a time and each result written as soon as it is
//! computed, so memory stays constant however many samples there are.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, anyhow, bail};
use nalgebra::{DMatrix, Matrix6xX};
use rac_dynamics::{
    Data, TaskSpaceConfig, aba, coriolis_matrix, crba, gravity, joint_torque_regressor, rnea,
    task_space,
};
use rac_kinematics::{
    FrameId, Model, forward_kinematics_with_velocity, frame_acceleration_bias, frame_jacobian,
};
use serde::Deserialize;
use serde::de::{DeserializeSeed, Error as _, IgnoredAny, MapAccess, SeqAccess, Visitor};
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
    /// an optional `joint_names` (before `samples`) gives the order of its vectors.
    #[arg(long)]
    states: PathBuf,
    /// Output file (default: standard output). Written under a temporary name and renamed
    /// when complete: a failed run leaves no partial file.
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

/// One input sample (duplicate fields are refused by serde).
#[derive(Deserialize)]
struct SampleIn {
    q: Option<Vec<f64>>,
    v: Option<Vec<f64>>,
    a: Option<Vec<f64>>,
    aba_tau: Option<Vec<f64>>,
}

/// What computing a sample needs, and where its result goes.
struct Ctx<'w> {
    model: Model,
    tip: FrameId,
    tip_name: String,
    /// `perm[k]` = model index of the file's k-th joint.
    perm: Vec<usize>,
    names: Vec<String>,
    data: Data,
    j: Matrix6xX<f64>,
    out: &'w mut dyn Write,
    count: usize,
    header_written: bool,
}

impl Ctx<'_> {
    fn header(&mut self) -> anyhow::Result<()> {
        if !self.header_written {
            write!(
                self.out,
                "{{\"joint_names\": {}, \"tip\": {}, \"samples\": [",
                serde_json::to_string(&self.names)?,
                serde_json::to_string(&self.tip_name)?
            )?;
            self.header_written = true;
        }
        Ok(())
    }

    fn vector(
        &self,
        s: &Option<Vec<f64>>,
        key: &str,
        k: usize,
    ) -> anyhow::Result<Option<Vec<f64>>> {
        let n = self.model.nv();
        let Some(x) = s else { return Ok(None) };
        if x.len() != n {
            bail!(
                "sample {k}: `{key}` has {} entries, the model has {n} joints",
                x.len()
            );
        }
        let mut out = vec![0.0; n];
        for (i, &m) in self.perm.iter().enumerate() {
            out[m] = x[i];
        }
        Ok(Some(out))
    }

    fn sample(&mut self, s: SampleIn) -> anyhow::Result<()> {
        let k = self.count;
        let n = self.model.nv();
        let q = self
            .vector(&s.q, "q", k)?
            .ok_or_else(|| anyhow!("sample {k}: no `q`"))?;
        let v = self.vector(&s.v, "v", k)?.unwrap_or_else(|| vec![0.0; n]);
        let a = self.vector(&s.a, "a", k)?.unwrap_or_else(|| vec![0.0; n]);
        let aba_tau = self.vector(&s.aba_tau, "aba_tau", k)?;
        let value = self
            .compute(&q, &v, &a, aba_tau.as_deref())
            .with_context(|| format!("sample {k}"))?;
        if let Some(bad) = first_non_finite(&value) {
            bail!("sample {k}: `{bad}` is not finite");
        }
        self.header()?;
        if k > 0 {
            self.out.write_all(b",")?;
        }
        self.out.write_all(b"\n")?;
        serde_json::to_writer(&mut *self.out, &value)?;
        self.count += 1;
        Ok(())
    }

    fn compute(
        &mut self,
        q: &[f64],
        v: &[f64],
        a: &[f64],
        aba_tau: Option<&[f64]>,
    ) -> anyhow::Result<Value> {
        let (model, tip, n) = (&self.model, self.tip, self.model.nv());
        let perm = &self.perm;
        let d = &mut self.data;
        let vec_out = |x: &[f64]| json!(perm.iter().map(|&i| x[i]).collect::<Vec<f64>>());
        let mat_out = |m: &DMatrix<f64>| {
            rows(&DMatrix::from_fn(m.nrows(), m.ncols(), |r, c| {
                m[(perm[r], perm[c])]
            }))
        };
        forward_kinematics_with_velocity(model, &mut d.kin, q, v)?;
        frame_jacobian(model, &d.kin, tip, &mut self.j)?;
        let cols = rows(&DMatrix::from_fn(6, n, |r, c| self.j[(r, perm[c])]));
        let placement = d.kin.world_from_frame(tip).to_homogeneous();
        let bias = frame_acceleration_bias(model, &d.kin, tip, v)?;
        let tau = vec_out(rnea(model, d, q, v, a)?.as_slice());
        let m = mat_out(crba(model, d, q)?);
        let c = mat_out(coriolis_matrix(model, d, q, v)?);
        let g = vec_out(gravity(model, d, q)?.as_slice());
        let aba_ddq = match aba_tau {
            Some(t) => Some(vec_out(aba(model, d, q, v, t)?.as_slice())),
            None => None,
        };
        let y = joint_torque_regressor(model, d, q, v, a)?;
        let y_out = rows(&DMatrix::from_fn(n, 10 * n, |r, col| {
            y[(perm[r], 10 * perm[col / 10] + col % 10)]
        }));
        let cfg = TaskSpaceConfig {
            singular_threshold: 0.0,
            ..Default::default()
        };
        let t = task_space(model, d, tip, q, v, &cfg)?;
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
        Ok(json!({
            "ee_placement": rows(&DMatrix::from_fn(4, 4, |r, cc| placement[(r, cc)])),
            "ee_jacobian_lwa": cols,
            "ee_dJdt_v_lwa": bias.iter().copied().collect::<Vec<f64>>(),
            "tau": tau,
            "M": m,
            "C": c,
            "g": g,
            "lambda": lambda,
            "aba_ddq": aba_ddq,
            "regressor": y_out,
            "task_mu": mu,
            "task_p": p,
        }))
    }
}

/// The first field holding a number JSON cannot carry (`json!` turns NaN and ±∞ into
/// `null`, so a null where a number belongs is the sign), `lambda`/`task_*`/`aba_ddq`
/// being null by design.
fn first_non_finite(v: &Value) -> Option<String> {
    let Value::Object(map) = v else { return None };
    for (key, x) in map {
        if matches!(key.as_str(), "lambda" | "task_mu" | "task_p" | "aba_ddq") && x.is_null() {
            continue;
        }
        let mut stack = vec![x];
        while let Some(y) = stack.pop() {
            match y {
                Value::Null => return Some(key.clone()),
                Value::Array(a) => stack.extend(a.iter()),
                Value::Number(nb) if !nb.as_f64().is_some_and(f64::is_finite) => {
                    return Some(key.clone());
                }
                _ => {}
            }
        }
    }
    None
}

struct Samples<'c, 'w>(&'c mut Ctx<'w>);

impl<'de> DeserializeSeed<'de> for Samples<'_, '_> {
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for Samples<'_, '_> {
    type Value = ();
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("an array of samples")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while let Some(s) = seq.next_element::<SampleIn>()? {
            self.0
                .sample(s)
                .map_err(|e| A::Error::custom(format!("{e:#}")))?;
        }
        Ok(())
    }
}

/// The top-level object: `joint_names` (optional, before `samples`), `samples`; other keys
/// ignored; a duplicate key is an error.
struct Document<'c, 'w>(&'c mut Ctx<'w>);

impl<'de> Visitor<'de> for Document<'_, '_> {
    type Value = bool;
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("an object with a `samples` array")
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<bool, A::Error> {
        let (mut names_seen, mut samples_seen) = (false, false);
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "joint_names" => {
                    if names_seen {
                        return Err(A::Error::custom("duplicate key `joint_names`"));
                    }
                    if samples_seen {
                        return Err(A::Error::custom("`joint_names` must come before `samples`"));
                    }
                    names_seen = true;
                    let names: Vec<String> = map.next_value()?;
                    self.0
                        .set_names(names)
                        .map_err(|e| A::Error::custom(format!("{e:#}")))?;
                }
                "samples" => {
                    if samples_seen {
                        return Err(A::Error::custom("duplicate key `samples`"));
                    }
                    samples_seen = true;
                    map.next_value_seed(Samples(&mut *self.0))?;
                }
                _ => {
                    map.next_value::<IgnoredAny>()?;
                }
            }
        }
        Ok(samples_seen)
    }
}

impl Ctx<'_> {
    fn set_names(&mut self, names: Vec<String>) -> anyhow::Result<()> {
        let n = self.model.nv();
        if names.len() != n {
            bail!(
                "`joint_names` has {} names, the model has {n} joints",
                names.len()
            );
        }
        let mut seen = std::collections::HashSet::new();
        for nm in &names {
            if !seen.insert(nm.as_str()) {
                bail!("`joint_names` lists `{nm}` twice");
            }
        }
        self.perm = names
            .iter()
            .map(|nm| self.model.joint_id(nm).map(|j| j.0))
            .collect::<Result<_, _>>()?;
        self.names = names;
        Ok(())
    }
}

/// Runs the command.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let model = Model::from_urdf_path(&args.urdf)
        .with_context(|| format!("loading {}", args.urdf.display()))?;
    let tip = model.frame_id(&args.tip)?;
    let file = std::fs::File::open(&args.states)
        .with_context(|| format!("reading {}", args.states.display()))?;
    let reader = std::io::BufReader::new(file);
    let tmp = args
        .out
        .as_ref()
        .map(|p| p.with_extension(format!("partial-{}", std::process::id())));
    let mut sink: Box<dyn Write> = match &tmp {
        Some(p) => Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("writing {}", p.display()))?,
        )),
        None => Box::new(std::io::BufWriter::new(std::io::stdout().lock())),
    };
    let n = model.nv();
    let names: Vec<String> = model.joint_names().iter().map(|s| s.to_string()).collect();
    let mut ctx = Ctx {
        perm: (0..n).collect(),
        names,
        data: Data::new(&model),
        j: Matrix6xX::zeros(n),
        tip,
        tip_name: args.tip.clone(),
        model,
        out: &mut *sink,
        count: 0,
        header_written: false,
    };
    let result = (|| -> anyhow::Result<()> {
        let mut de = serde_json::Deserializer::from_reader(reader);
        let had_samples = serde::Deserializer::deserialize_map(&mut de, Document(&mut ctx))
            .map_err(|e| anyhow!("{e}"))
            .with_context(|| format!("parsing {}", args.states.display()))?;
        de.end()
            .with_context(|| format!("parsing {}: trailing data", args.states.display()))?;
        if !had_samples {
            bail!("no `samples` array in {}", args.states.display());
        }
        ctx.header()?;
        ctx.out.write_all(b"\n]}\n")?;
        ctx.out.flush()?;
        Ok(())
    })();
    drop(sink);
    match (&result, &tmp, &args.out) {
        (Ok(()), Some(t), Some(out)) => {
            std::fs::rename(t, out).with_context(|| format!("writing {}", out.display()))?
        }
        (Err(_), Some(t), _) => {
            let _ = std::fs::remove_file(t);
        }
        _ => {}
    }
    result
}

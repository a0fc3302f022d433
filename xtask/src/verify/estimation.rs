//! Scenario `estimation`: the identification experiment of `rac_experiment::identification`
//! (an exciting trajectory under joint computed torque on a perturbed model, a 2 kg payload
//! it is not told about, the physical estimators on the measured signals); parameter
//! convergence and the RAE of the torque prediction per joint per test, in Table 2's layout.

use std::fmt::Write as _;

use rac_experiment::{IdentificationResult, IdentificationSpec, PaperSetup, identify};
use rayon::prelude::*;

use super::common::sig;
use super::plot::{Chart, Series, save};
use super::{Args, Check, Outcome, Verdict};

/// Runs the scenario.
pub fn run(args: &Args, out: &std::path::Path) -> anyhow::Result<Outcome> {
    let setup = PaperSetup::rv4f()?;
    let duration = if args.quick { 16.0 } else { 32.0 };
    let seeds: Vec<u64> = (0..3).map(|k| args.seed + k).collect();
    let tests: Vec<anyhow::Result<IdentificationResult>> = seeds
        .par_iter()
        .map(|&s| {
            let spec = IdentificationSpec {
                duration,
                ..IdentificationSpec::new(s)
            };
            identify(&setup, &spec).map_err(anyhow::Error::from)
        })
        .collect();
    let tests: Vec<IdentificationResult> = tests.into_iter().collect::<anyhow::Result<_>>()?;
    let mut report = String::new();
    writeln!(
        report,
        "Exciting trajectory: 4-harmonic Fourier series, period 8 s, speeds up to half the joint limits, {duration} s per test; joint computed torque (Kp 400, Kd 40) on a nominal model with 5 % parameter error; payload 2 kg unknown. The payload estimator knows the robot (only the payload is unknown); the full estimator starts from the perturbed model; sensors as in `paper`. RAE (Eq. 33 corrected) of the predicted joint torque against the filtered measured torque over the second half of each test.\n"
    )?;
    for (title, pick) in [
        ("payload estimator (10 parameters)", 0usize),
        ("full estimator (60 parameters)", 1),
    ] {
        writeln!(
            report,
            "### RAE, {title}\n\n| Test | Joint 1 | Joint 2 | Joint 3 | Joint 4 | Joint 5 | Joint 6 |\n|---|---|---|---|---|---|---|"
        )?;
        let mut means = [0.0; 6];
        for (k, t) in tests.iter().enumerate() {
            let r = if pick == 0 {
                &t.rae_payload
            } else {
                &t.rae_full
            };
            writeln!(
                report,
                "| {} | {} |",
                k + 1,
                r.iter().map(|x| sig(*x, 3)).collect::<Vec<_>>().join(" | ")
            )?;
            for i in 0..6 {
                means[i] += r[i] / tests.len() as f64;
            }
        }
        writeln!(
            report,
            "| Means | {} |",
            means
                .iter()
                .map(|x| sig(*x, 3))
                .collect::<Vec<_>>()
                .join(" | ")
        )?;
        writeln!(
            report,
            "| Paper (Table 2) | 0.0349 | 0.0615 | 0.0438 | 0.0587 | 0.0799 | 0.0906 |\n"
        )?;
    }
    let mut checks = Vec::new();
    let worst_rae = tests
        .iter()
        .flat_map(|t| t.rae_payload.iter().copied())
        .fold(0.0, f64::max);
    let mut c = Check::below("payload estimator: worst per-joint RAE", worst_rae, 0.10);
    c.paper = "[0.03, 0.10]".into();
    checks.push(c);
    let worst_full = tests
        .iter()
        .flat_map(|t| t.rae_full.iter().copied())
        .fold(0.0, f64::max);
    let mut c = Check::below("full estimator: worst per-joint RAE", worst_full, 0.10);
    c.paper = "[0.03, 0.10]".into();
    checks.push(c);
    let mass_err = tests
        .iter()
        .map(|t| (t.mass_end - 2.0).abs() / 2.0)
        .fold(0.0, f64::max);
    checks.push(Check::below(
        "payload mass relative error at the end",
        mass_err,
        0.05,
    ));
    checks.push(Check::below(
        "payload mass settled: change over the last 20 % (kg)",
        tests.iter().map(|t| t.mass_drift).fold(0.0, f64::max),
        0.02,
    ));
    checks.push(Check::below(
        "payload COM error (m)",
        tests.iter().map(|t| t.com_error).fold(0.0, f64::max),
        0.01,
    ));
    let series: Vec<Series<'static>> = tests
        .iter()
        .enumerate()
        .map(|(k, t)| Series {
            name: ["test 1", "test 2", "test 3"][k.min(2)],
            points: t.mass_history.clone(),
            color: k,
        })
        .collect();
    save(
        &out.join("payload_mass_estimate"),
        &Chart {
            title: "Payload mass estimate (true 2 kg)",
            x_label: "t (s)",
            y_label: "kg",
            series,
            markers: vec![],
        },
    )?;
    writeln!(report, "![payload mass](payload_mass_estimate.png)")?;
    std::fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&tests)?,
    )?;
    writeln!(report, "\nEvery test as typed JSON: `results.json`.")?;
    Ok(Outcome {
        name: "estimation",
        checks,
        report,
        verdicts: vec![Verdict {
            claim: "Online estimation predicts the joint torques with an RAE of 0.03–0.10 per joint (Table 2) — measured here with the physical payload estimator on an exciting trajectory; the paper's per-axis estimator is not scored on Table 2's a-priori definition yet".into(),
            paper: "0.035–0.091".into(),
            measured: format!(
                "worst per-joint RAE {} (payload estimator), {} (full estimator), over {} tests",
                sig(worst_rae, 3),
                sig(worst_full, 3),
                tests.len()
            ),
            holds: worst_rae <= 0.10,
        }],
        headline: String::new(),
    })
}

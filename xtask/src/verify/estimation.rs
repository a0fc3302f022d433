//! Scenario `estimation`: Table 2 and Fig. 5 as the paper defines them, from
//! `rac_experiment::identification` — three tests (seeds and exciting trajectories differ),
//! the a-priori RAE of each estimator's joint-torque prediction against the measured τ*, a
//! cross-validation (parameters frozen at the end of test k predict test k+1; the full run
//! only, as no check reads it), and whether the estimates converge.

use std::fmt::Write as _;

use rac_experiment::{
    ESTIMATORS, Estimators, IdentificationResult, IdentificationSpec, PaperSetup, cross_validate,
    identify,
};
use rayon::prelude::*;

use super::common::{mean, sig};
use super::plot::{Chart, Series, save};
use super::{Args, Check, Outcome, Verdict};

const PAPER_TABLE2: [f64; 6] = [0.0349, 0.0615, 0.0438, 0.0587, 0.0799, 0.0906];

fn row(cells: &[f64]) -> String {
    cells
        .iter()
        .map(|x| sig(*x, 3))
        .collect::<Vec<_>>()
        .join(" | ")
}

/// Runs the scenario.
pub fn run(args: &Args, out: &std::path::Path) -> anyhow::Result<Outcome> {
    let setup = PaperSetup::rv4f()?;
    let duration = if args.quick { 16.0 } else { 32.0 };
    let specs: Vec<IdentificationSpec> = (0..3)
        .map(|k| IdentificationSpec {
            duration,
            ..IdentificationSpec::test(args.seed, k)
        })
        .collect();
    let runs: Vec<anyhow::Result<(IdentificationResult, Estimators)>> = specs
        .par_iter()
        .with_max_len(1)
        .map(|s| identify(&setup, s).map_err(anyhow::Error::from))
        .collect();
    let (tests, trained): (Vec<IdentificationResult>, Vec<Estimators>) = runs
        .into_iter()
        .collect::<anyhow::Result<Vec<_>>>()?
        .into_iter()
        .unzip();
    // The cross-validation is a table no check reads: `--quick` runs what its gates read.
    let cross: Vec<anyhow::Result<Vec<Vec<f64>>>> = (0..tests.len())
        .into_par_iter()
        .with_max_len(1)
        .filter(|_| !args.quick)
        .map(|k| {
            let next = &specs[(k + 1) % specs.len()];
            cross_validate(&setup, next, &trained[k]).map_err(anyhow::Error::from)
        })
        .collect();
    let cross: Vec<Vec<Vec<f64>>> = cross.into_iter().collect::<anyhow::Result<_>>()?;

    let mut report = String::new();
    writeln!(
        report,
        "Three tests ({duration} s each at 1 ms, seeds {}–{}, a different 4-harmonic exciting trajectory each, speeds up to half the joint limits) under joint computed torque (k_p 400, k_d 40) on a nominal model with 5 % / 3 mm / 5 % parameter error; a 2 kg payload nobody is told about; sensors as in `paper`. Every estimator starts from the perturbed nominal model. Eq. 33's RAE of the **a-priori** prediction (parameters up to the previous tick) against the measured joint torque τ*, second half of each test. The paper's estimator predicts a task force; `Jᵀ` maps it to joint torques.\n",
        args.seed,
        args.seed + 2
    )?;
    writeln!(report, "## Table 2: a-priori RAE against τ*\n")?;
    for (e, name) in ESTIMATORS.iter().enumerate() {
        writeln!(
            report,
            "### {name}\n\n| test | joint 1 | joint 2 | joint 3 | joint 4 | joint 5 | joint 6 |\n|---|---|---|---|---|---|---|"
        )?;
        let mut means = [0.0; 6];
        for (k, t) in tests.iter().enumerate() {
            writeln!(report, "| {} | {} |", k + 1, row(&t.scores[e].rae))?;
            for i in 0..6 {
                means[i] += t.scores[e].rae[i] / tests.len() as f64;
            }
        }
        writeln!(report, "| means | {} |", row(&means))?;
        let filt: Vec<f64> = (0..6)
            .map(|i| {
                mean(
                    &tests
                        .iter()
                        .map(|t| t.scores[e].rae_filtered[i])
                        .collect::<Vec<_>>(),
                )
            })
            .collect();
        writeln!(
            report,
            "| means against the pre-filtered τ* | {} |",
            row(&filt)
        )?;
        let floor: Vec<f64> = (0..6)
            .map(|i| mean(&tests.iter().map(|t| t.noise_floor[i]).collect::<Vec<_>>()))
            .collect();
        writeln!(
            report,
            "| noise floor (the applied torque against τ*) | {} |",
            row(&floor)
        )?;
        writeln!(report, "| paper (Table 2) | {} |\n", row(&PAPER_TABLE2))?;
    }
    if args.quick {
        writeln!(
            report,
            "## Cross-validation: parameters frozen at the end of test k predict test k+1\n\nIn the full run only (`cargo xtask verify`): no check reads it, and `--quick` runs what its gates read."
        )?;
    } else {
        writeln!(
            report,
            "## Cross-validation: parameters frozen at the end of test k predict test k+1\n\n| estimator | k → k+1 | joint 1 | joint 2 | joint 3 | joint 4 | joint 5 | joint 6 |\n|---|---|---|---|---|---|---|---|"
        )?;
    }
    for (e, name) in ESTIMATORS.iter().enumerate() {
        for (k, c) in cross.iter().enumerate() {
            writeln!(
                report,
                "| {name} | {} → {} | {} |",
                k + 1,
                (k + 1) % tests.len() + 1,
                row(&c[e])
            )?;
        }
    }
    writeln!(
        report,
        "\n## Fig. 5: do the estimates converge?\n\nPer estimator and test: the largest change of one parameter over the last 20 % of the test (in % of its bound range), the time after which every parameter stays within 2 % of its bound range of its final value, the share of updates with the covariance bound (Eq. 24) and the projection (Eq. 25) active, and Eq. 26's excitation at the end.\n\n| estimator | test | change over last 20 % | settled after s | bound active % | projection active % | excitation at end |\n|---|---|---|---|---|---|---|"
    )?;
    for (e, name) in ESTIMATORS.iter().enumerate() {
        for (k, t) in tests.iter().enumerate() {
            let s = &t.scores[e];
            writeln!(
                report,
                "| {name} | {} | {} % | {} | {} | {} | {} |",
                k + 1,
                sig(s.final_change_pct, 3),
                s.settle_s.map_or("never".into(), |x| sig(x, 3)),
                sig(s.bound_active_pct, 3),
                sig(s.projected_pct, 3),
                sig(s.excitation.last().map_or(f64::NAN, |x| x.1), 3)
            )?;
        }
    }
    let coupling = mean(&tests.iter().map(|t| t.coupling_share).collect::<Vec<_>>());
    writeln!(
        report,
        "\nThe per-axis model `F_k = M_k ẍ_k + C_k ẋ_k + G_k` has no terms for the coupling of the task inertia and Coriolis matrix: on these trajectories their off-diagonal part carries {} % of the task force (RMS, mean of the tests, nominal model). It cannot converge to a model of the arm; it tracks what the motion of the moment projects onto its diagonal.",
        sig(100.0 * coupling, 3)
    )?;

    // Gates and verdicts.
    let worst = |e: usize| -> f64 {
        tests
            .iter()
            .flat_map(|t| t.scores[e].rae.iter().copied())
            .fold(0.0, f64::max)
    };
    let (w_paper, w_payload, w_full) = (worst(0), worst(1), worst(2));
    let worst_filtered = tests
        .iter()
        .flat_map(|t| t.scores[1].rae_filtered.iter().copied())
        .fold(0.0, f64::max);
    let floor_j6 = mean(&tests.iter().map(|t| t.noise_floor[5]).collect::<Vec<_>>());
    writeln!(
        report,
        "\nAgainst τ* itself no predictor beats the noise floor: the sensor's 0.2 N·m noise on the wrist joints' small torques alone gives J6 an RAE of {} (the applied torque against τ*). The gate is therefore on the pre-filtered τ*, the signal the regression fits; the RAE against τ* is reported as measured.",
        sig(floor_j6, 3)
    )?;
    let mut checks = Vec::new();
    let mut c = Check::below(
        "physical payload estimator (perturbed model): worst per-joint a-priori RAE against the pre-filtered τ* (every test)",
        worst_filtered,
        0.10,
    );
    c.paper = "[0.03, 0.10]".into();
    checks.push(c);
    let mass_err = tests
        .iter()
        .map(|t| (t.mass_end - 2.0).abs() / 2.0)
        .fold(0.0, f64::max);
    writeln!(
        report,
        "\nThe payload estimate on the perturbed model absorbs part of the model error: final mass {} kg (true 2 kg), COM {} mm off (worst test). Given the true robot, {} kg and {} mm (the checks).",
        sig(
            tests
                .iter()
                .map(|t| t.mass_end_nominal)
                .max_by(|a, b| (a - 2.0).abs().total_cmp(&(b - 2.0).abs()))
                .unwrap_or(f64::NAN),
            4
        ),
        sig(
            1e3 * tests
                .iter()
                .map(|t| t.com_error_nominal)
                .fold(0.0, f64::max),
            3
        ),
        sig(
            tests
                .iter()
                .map(|t| t.mass_end)
                .max_by(|a, b| (a - 2.0).abs().total_cmp(&(b - 2.0).abs()))
                .unwrap_or(f64::NAN),
            4
        ),
        sig(
            1e3 * tests.iter().map(|t| t.com_error).fold(0.0, f64::max),
            3
        )
    )?;
    checks.push(Check::below(
        "payload mass relative error at the end (estimator given the true robot)",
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
    let paper_settled = tests.iter().all(|t| t.scores[0].settle_s.is_some());
    let paper_change = tests
        .iter()
        .map(|t| t.scores[0].final_change_pct)
        .fold(0.0, f64::max);
    let payload_settled = tests.iter().all(|t| t.scores[1].settle_s.is_some());
    let verdicts = vec![
        Verdict {
            claim: "The paper's estimator predicts the joint torques with an RAE of 0.03–0.10 per joint (Table 2, a priori, against τ*)".into(),
            paper: "0.035–0.091".into(),
            measured: format!(
                "worst per-joint RAE {} for the paper's estimator; {} for the physical payload estimator, {} for the full one ({} tests)",
                sig(w_paper, 3),
                sig(w_payload, 3),
                sig(w_full, 3),
                tests.len()
            ),
            holds: w_paper <= 0.10,
        },
        Verdict {
            claim: "The estimates converge (Fig. 5)".into(),
            paper: "normalised estimates settle".into(),
            measured: format!(
                "the paper's estimates {} (largest change over the last 20 %: {} % of a bound range); the physical payload estimate {}",
                if paper_settled { "settle in every test" } else { "do not settle in every test" },
                sig(paper_change, 3),
                if payload_settled { "settles in every test" } else { "does not settle in every test" }
            ),
            holds: paper_settled,
        },
    ];

    // Figures: the payload mass, Fig. 5 per estimator, the excitation.
    let per_test = |f: &dyn Fn(&IdentificationResult) -> Vec<(f64, f64)>| -> Vec<Series<'static>> {
        tests
            .iter()
            .enumerate()
            .map(|(k, t)| Series {
                name: ["test 1", "test 2", "test 3"][k.min(2)],
                points: f(t),
                color: k,
            })
            .collect()
    };
    save(
        &out.join("payload_mass_estimate"),
        &Chart {
            title: "Payload mass estimate, estimator given the true robot (true 2 kg)",
            x_label: "t (s)",
            y_label: "kg",
            series: per_test(&|t| t.mass_history.clone()),
            markers: vec![],
            log: false,
        },
    )?;
    let titles = [
        "Fig. 5 - normalised estimates, paper estimator (Eq. 32)",
        "Normalised estimates, physical payload estimator",
        "Normalised estimates, physical full estimator",
    ];
    let files = [
        "fig5_paper_estimator",
        "fig5_physical_payload",
        "fig5_physical_full",
    ];
    for e in 0..3 {
        save(
            &out.join(files[e]),
            &Chart {
                title: titles[e],
                x_label: "t (s)",
                y_label: "% of bound",
                series: per_test(&|t| t.scores[e].normalised.clone()),
                markers: vec![],
                log: false,
            },
        )?;
    }
    save(
        &out.join("excitation"),
        &Chart {
            title: "Excitation (Eq. 26), test 1",
            x_label: "t (s)",
            y_label: "lambda_min",
            series: (0..3)
                .map(|e| Series {
                    name: ["paper", "payload", "full"][e],
                    points: tests[0].scores[e].excitation.clone(),
                    color: e,
                })
                .collect(),
            markers: vec![],
            log: false,
        },
    )?;
    writeln!(report, "\n![payload mass](payload_mass_estimate.png)")?;
    for f in files {
        writeln!(report, "![{f}]({f}.png)")?;
    }
    writeln!(report, "![excitation](excitation.png)")?;
    std::fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&tests)?,
    )?;
    writeln!(report, "\nEvery test as typed JSON: `results.json`.")?;
    Ok(Outcome {
        name: "estimation",
        checks,
        report,
        verdicts,
        headline: String::new(),
    })
}

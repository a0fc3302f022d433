//! Scenario `robustness`: Monte Carlo over parameter error, payload (0–4 kg), sensor noise,
//! collision size and timing (`rac_experiment::MonteCarlo`), every controller of the study at
//! equal feedback on the same draws, at 1 ms; the distribution of the tool error per
//! controller.

use std::fmt::Write as _;

use rac_experiment::{Controller, MonteCarlo, RunResult};

use super::common::{quantile, results_of, sig};
use super::{Args, Check, Outcome, Verdict};

/// "Bounded": the tool error stays within this (mm) over the whole run, and no divergence.
pub const BOUND_MM: f64 = 5.0;

const CONTROLLERS: [Controller; 4] = [
    Controller::RaPhysical,
    Controller::RaWrench,
    Controller::PdGravity,
    Controller::ComputedTorque,
];

/// Runs the scenario.
pub fn run(args: &Args, out: &std::path::Path) -> anyhow::Result<Outcome> {
    let shared = super::common::rv4f()?;
    let draws = if args.quick { 16 } else { 200 };
    let mc = MonteCarlo::default();
    let specs = mc.sample(draws, args.seed, &CONTROLLERS);
    let results = results_of(shared, &specs, "robustness")?;
    let of = |ctl: Controller| -> Vec<&RunResult> {
        results
            .iter()
            .filter(|r| r.spec.controller == ctl)
            .collect()
    };
    let bounded = |r: &RunResult| r.summary.diverged_s.is_none() && r.summary.max_mm <= BOUND_MM;
    let mut report = String::new();
    writeln!(
        report,
        "{draws} seeded draws, each run by every controller at equal feedback: parameter error up to mass ±{} %, COM ±{} cm, inertia ±{} %, friction ±{} %; payload {}–{} kg; noise ×{}–{}; collision overlap {}–{} cm at {}–{} s; {} s of the cycle at {} ms. Bounded: the tool error stays within {BOUND_MM} mm and the run does not diverge.\n",
        sig(mc.uncertainty.mass * 100.0, 2),
        sig(mc.uncertainty.com * 100.0, 2),
        sig(mc.uncertainty.inertia * 100.0, 2),
        sig(mc.uncertainty.friction * 100.0, 2),
        mc.payload.0,
        mc.payload.1,
        mc.noise.0,
        mc.noise.1,
        mc.overlap.0 * 100.0,
        mc.overlap.1 * 100.0,
        mc.t_hit.0,
        mc.t_hit.1,
        mc.duration,
        sig(mc.period * 1e3, 2),
    )?;
    writeln!(
        report,
        "| controller | RMS median mm | RMS p95 mm | RMS worst mm | max median mm | max p95 mm | max worst mm | bounded |\n|---|---|---|---|---|---|---|---|"
    )?;
    for ctl in CONTROLLERS {
        let rs = of(ctl);
        let rms: Vec<f64> = rs.iter().map(|r| r.summary.rms_mm).collect();
        let max: Vec<f64> = rs.iter().map(|r| r.summary.max_mm).collect();
        writeln!(
            report,
            "| {} | {} | {} | {} | {} | {} | {} | {} of {} |",
            ctl.name(),
            sig(quantile(&rms, 0.5), 4),
            sig(quantile(&rms, 0.95), 4),
            sig(quantile(&rms, 1.0), 4),
            sig(quantile(&max, 0.5), 4),
            sig(quantile(&max, 0.95), 4),
            sig(quantile(&max, 1.0), 4),
            rs.iter().filter(|r| bounded(r)).count(),
            rs.len()
        )?;
    }
    let ra = of(Controller::RaPhysical);
    let pd = of(Controller::PdGravity);
    let ra_bounded = ra.iter().filter(|r| bounded(r)).count();
    let better = ra
        .iter()
        .zip(&pd)
        .filter(|(a, b)| a.summary.rms_mm < b.summary.rms_mm)
        .count();
    writeln!(
        report,
        "\nRA (physical est.) bounded in {ra_bounded}/{draws} draws; its RMS below PD's in {better}/{draws}."
    )?;
    std::fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&results)?,
    )?;
    writeln!(report, "\nEvery run as typed JSON: `results.json`.")?;
    let share_unbounded = 1.0 - ra_bounded as f64 / draws as f64;
    let mut c1 = Check::below(
        format!("share of draws where RA is not bounded ({BOUND_MM} mm)"),
        share_unbounded,
        0.01 + 1e-12,
    );
    c1.paper = "stable regardless of uncertainty".into();
    let mut c2 = Check::below(
        "share of draws where RA does not beat PD (equal feedback)",
        1.0 - better as f64 / draws as f64,
        0.1 + 1e-12,
    );
    c2.paper = "RA better than PD".into();
    let rw = of(Controller::RaWrench);
    let rw_bounded = rw.iter().filter(|r| bounded(r)).count();
    let c3 = Check::below(
        format!("share of draws where RA (physical est. + wrench) is not bounded ({BOUND_MM} mm)"),
        1.0 - rw_bounded as f64 / draws as f64,
        0.01 + 1e-12,
    );
    let rw_worst = rw.iter().map(|r| r.summary.max_mm).fold(0.0, f64::max);
    let worst = ra.iter().map(|r| r.summary.max_mm).fold(0.0, f64::max);
    Ok(Outcome {
        name: "robustness",
        checks: vec![c1, c2, c3],
        report,
        verdicts: vec![Verdict {
            claim: format!(
                "The tracking error stays bounded under parametric uncertainty and disturbance (here: within {BOUND_MM} mm)"
            ),
            paper: "bounded (Lyapunov, Eq. 17)".into(),
            measured: format!(
                "RA (physical est.) bounded in {ra_bounded} of {draws} Monte Carlo draws, worst tool error {} mm; with the wrench estimate {rw_bounded} of {draws}, worst {} mm",
                sig(worst, 4),
                sig(rw_worst, 4)
            ),
            holds: ra_bounded == draws,
        }],
        headline: String::new(),
    })
}

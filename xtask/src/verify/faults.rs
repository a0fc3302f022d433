//! Scenario `faults`: every fault of `rac_experiment::faults::suite` injected into the paper
//! cycle (8 s: the lift, the hold and the collision), for the robust adaptive law with both
//! estimators and PD, each scored against the same run without the fault.

use std::fmt::Write as _;

use rac_experiment::faults::{
    FAULT_RUN_S, FaultOutcome, RECOVERY_LIMIT_S, RECOVERY_MARGIN_MM, score, suite,
    suite_simulations,
};
use rac_experiment::{Controller, PaperSetup, RunSpec};
use rayon::prelude::*;

use super::common::sig;
use super::{Args, Check, Outcome};

/// The controllers the fault suite runs; the first [`GATED`] are gated (every fault
/// survived).
const CONTROLLERS: [Controller; 4] = [
    Controller::RaPhysical,
    Controller::RaWrench,
    Controller::RaPaper,
    Controller::PdGravity,
];

/// How many of [`CONTROLLERS`] (from the first) are gated: RA with the physical estimator,
/// with and without its wrench estimate.
const GATED: usize = 2;

/// Runs the scenario.
pub fn run(args: &Args, out: &std::path::Path) -> anyhow::Result<Outcome> {
    let setup = PaperSetup::rv4f()?;
    // Both periods, in `--quick` too (the 7.1 ms runs are the cheap ones).
    let periods: Vec<f64> = vec![1e-3, rac_sim::RV4F_CYCLE];
    // One group a period and controller: the healthy run and every case on it. The cases
    // that change only the faults continue the healthy run from their first fault's tick
    // (`suite_simulations`: bit for bit their runs from the start), so the seconds before it
    // are simulated once a group.
    let groups: Vec<(f64, Controller)> = periods
        .iter()
        .flat_map(|&p| CONTROLLERS.map(|c| (p, c)))
        .collect();
    let base_of = |p: f64, c: Controller| RunSpec {
        duration: FAULT_RUN_S,
        ..RunSpec::paper_cycle(c, p, args.seed)
    };
    let grouped: Vec<anyhow::Result<Vec<rac_experiment::Record>>> = groups
        .par_iter()
        .with_max_len(1) // one group a job (see `common::par_with_bar`)
        .map(|&(p, c)| {
            let (healthy, forks) = suite_simulations(&setup, &base_of(p, c), &suite(p))?;
            std::iter::once(healthy)
                .chain(forks)
                .collect::<Vec<_>>()
                .into_par_iter()
                .with_max_len(1)
                .map(|mut sim| {
                    while !sim.is_done() {
                        sim.step()?;
                    }
                    Ok(sim.finish())
                })
                .collect()
        })
        .collect();
    // (period, controller, case index or None for the healthy run), as the records come.
    let mut jobs = Vec::new();
    let mut records = Vec::new();
    for (&(p, c), group) in groups.iter().zip(grouped) {
        for (k, record) in group?.into_iter().enumerate() {
            jobs.push((p, c, k.checked_sub(1)));
            records.push(record);
        }
    }
    let find = |p: f64, c: Controller, i: Option<usize>| {
        jobs.iter()
            .position(|j| j.0 == p && j.1 == c && j.2 == i)
            .map(|k| &records[k])
    };
    let mut report = String::new();
    writeln!(
        report,
        "The paper cycle's first {FAULT_RUN_S} s (payload, perturbed model, the collision at 4.2 s), seed {}, each fault at 3 s unless stated. Survived: no NaN torque reached the plant, the estimates stayed finite, the run did not diverge, and within {RECOVERY_LIMIT_S} s of the fault's end the tool error came back within {RECOVERY_MARGIN_MM} mm of the same run without the fault, for good.\n",
        args.seed
    )?;
    let mut checks = Vec::new();
    let mut all_results = Vec::new();
    for &p in &periods {
        let cases = suite(p);
        writeln!(
            report,
            "## {} ms\n\n| fault | {} |\n|---|{}",
            sig(p * 1e3, 2),
            CONTROLLERS.map(|c| c.name()).join(" | "),
            "---|".repeat(CONTROLLERS.len())
        )?;
        let mut survived = [0usize; CONTROLLERS.len()];
        for (i, case) in cases.iter().enumerate() {
            let mut cells = Vec::new();
            for (ci, c) in CONTROLLERS.iter().enumerate() {
                let (Some(h), Some(f)) = (find(p, *c, None), find(p, *c, Some(i))) else {
                    anyhow::bail!("fault runs missing")
                };
                let o: FaultOutcome = score(h, f, case.end);
                survived[ci] += usize::from(o.survived);
                cells.push(format!(
                    "{} (back in {}, peak +{} mm{})",
                    if o.survived { "survived" } else { "**failed**" },
                    o.recovery_s
                        .map_or("never".into(), |r| format!("{} s", sig(r, 3))),
                    sig(o.peak_excess_mm, 3),
                    if o.torque_finite && o.estimates_finite {
                        ""
                    } else {
                        ", NaN"
                    }
                ));
                all_results.push((p, *c, case.name.clone(), o));
            }
            writeln!(report, "| {} | {} |", case.name, cells.join(" | "))?;
        }
        writeln!(
            report,
            "| **faults survived** | {} |\n",
            survived
                .iter()
                .map(|s| format!("{s} / {}", cases.len()))
                .collect::<Vec<_>>()
                .join(" | ")
        )?;
        for (c, s) in CONTROLLERS.iter().zip(survived).take(GATED) {
            checks.push(Check::below(
                format!(
                    "{} ms: faults not survived by {}",
                    sig(p * 1e3, 2),
                    c.name()
                ),
                (cases.len() - s) as f64,
                0.5,
            ));
        }
        if p != 1e-3 {
            writeln!(
                report,
                "The healthy run keeps the payload, so after a drop every controller's error differs from it by the payload's effect.\n"
            )?;
        }
    }
    let nan = all_results
        .iter()
        .filter(|r| !(r.3.torque_finite && r.3.estimates_finite))
        .count();
    checks.push(Check::below(
        "runs where a NaN reached the plant or an estimate",
        nan as f64,
        0.5,
    ));
    let json: Vec<serde_json::Value> = all_results
        .iter()
        .map(|(p, c, name, o)| {
            serde_json::json!({"period": p, "controller": c, "fault": name, "outcome": o})
        })
        .collect();
    std::fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    writeln!(report, "Every outcome as typed JSON: `results.json`.")?;
    Ok(Outcome {
        name: "faults",
        checks,
        report,
        verdicts: vec![],
        headline: String::new(),
    })
}

//! `cargo xtask verify`: runs the scenarios, prints a table of named checks and writes
//! `report.md` per scenario under the output folder (default `target/verify/`).

mod common;
mod estimation;
mod metrics;
mod models;
mod paper;
mod plot;
mod robustness;

use std::path::PathBuf;

use anyhow::{Context, bail};

/// Arguments of `cargo xtask verify`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// Run only this scenario (`models`, …); default: all.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Base seed of every random draw.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output folder (default `<repo>/target/verify`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Shorter runs (for CI).
    #[arg(long)]
    pub quick: bool,
    /// Worker threads for parallel runs (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// One named check: the measured value against its threshold.
#[derive(Debug, Clone)]
pub struct Check {
    /// Name.
    pub name: String,
    /// Measured value.
    pub measured: f64,
    /// Threshold, as text (`< 1e-9`).
    pub threshold: String,
    /// Passed?
    pub pass: bool,
    /// The paper's figure for comparison, if any.
    pub paper: String,
}

impl Check {
    /// A check that `measured < limit`.
    pub fn below(name: impl Into<String>, measured: f64, limit: f64) -> Self {
        Self {
            name: name.into(),
            measured,
            threshold: format!("< {limit:e}"),
            pass: measured.is_finite() && measured < limit,
            paper: String::new(),
        }
    }
}

/// What a scenario returns.
pub struct Outcome {
    /// Scenario name.
    pub name: &'static str,
    /// Its checks.
    pub checks: Vec<Check>,
    /// Markdown body of its report.
    pub report: String,
}

const SCENARIOS: [&str; 4] = ["paper", "estimation", "robustness", "models"];

/// Runs the scenarios; `Ok(false)` when a check failed.
pub fn run(args: &Args) -> anyhow::Result<bool> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::project_root().join("target").join("verify"));
    let selected: Vec<&str> = match &args.scenario {
        Some(s) if SCENARIOS.contains(&s.as_str()) => {
            vec![SCENARIOS[SCENARIOS.iter().position(|x| x == s).unwrap_or(0)]]
        }
        Some(s) => bail!(
            "unknown scenario `{s}` (available: {})",
            SCENARIOS.join(", ")
        ),
        None => SCENARIOS.to_vec(),
    };
    if args.scenario.is_none() {
        println!(
            "note: the closed-loop scenarios (paper, estimation, robustness) are not implemented yet; running: {}",
            SCENARIOS.join(", ")
        );
    }
    let mut outcomes = Vec::new();
    for name in selected {
        let dir = out.join(name);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let started = std::time::Instant::now();
        let outcome = match name {
            "paper" => paper::run(args, &dir)?,
            "estimation" => estimation::run(args, &dir)?,
            "robustness" => robustness::run(args, &dir)?,
            "models" => models::run(args)?,
            _ => unreachable!("scenario list and dispatch agree"),
        };
        println!(
            "scenario `{name}` done in {:.1} s",
            started.elapsed().as_secs_f64()
        );
        let mut md = format!("# Scenario `{}`\n\n", outcome.name);
        md += &format!(
            "Command: `cargo xtask verify{}` (seed {}).\n\n",
            if args.quick { " --quick" } else { "" },
            args.seed
        );
        md += &checks_table(&outcome.checks);
        md += "\n";
        md += &outcome.report;
        std::fs::write(dir.join("report.md"), md)
            .with_context(|| format!("writing report in {}", dir.display()))?;
        outcomes.push(outcome);
    }
    let mut top = String::from("# rac verification report\n\n");
    for o in &outcomes {
        let failed = o.checks.iter().filter(|c| !c.pass).count();
        top += &format!(
            "- [`{}`]({}/report.md): {} checks, {} failed\n",
            o.name,
            o.name,
            o.checks.len(),
            failed
        );
    }
    std::fs::create_dir_all(&out)?;
    std::fs::write(out.join("report.md"), top)?;
    println!(
        "\n{:<64} {:>14} {:>14} {:>6}",
        "check", "measured", "threshold", ""
    );
    let mut all = true;
    for o in &outcomes {
        for c in &o.checks {
            all &= c.pass;
            println!(
                "{:<64} {:>14.4e} {:>14} {:>6}",
                format!("{}: {}", o.name, c.name),
                c.measured,
                c.threshold,
                if c.pass { "ok" } else { "FAIL" }
            );
        }
    }
    println!("\nreports in {}", out.display());
    println!(
        "{}",
        if all {
            "all checks passed"
        } else {
            "SOME CHECKS FAILED"
        }
    );
    Ok(all)
}

/// A Markdown table of checks.
pub fn checks_table(checks: &[Check]) -> String {
    let mut s =
        String::from("| check | measured | threshold | paper | result |\n|---|---|---|---|---|\n");
    for c in checks {
        s += &format!(
            "| {} | {:.4e} | {} | {} | {} |\n",
            c.name,
            c.measured,
            c.threshold,
            c.paper,
            if c.pass { "pass" } else { "**FAIL**" }
        );
    }
    s
}

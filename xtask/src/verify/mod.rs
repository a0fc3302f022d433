//! `cargo xtask verify`: runs the scenarios, prints a table of named checks and writes
//! `report.md` per scenario under the output folder (default `target/verify/`), and a
//! top-level `report.md` that opens with the paper's claims and whether they hold.

mod common;
mod estimation;
mod faults;
mod models;
mod paper;
mod period;
mod plot;
mod robustness;

use std::path::PathBuf;

use anyhow::{Context, bail};
use rayon::prelude::*;

/// Arguments of `cargo xtask verify`.
#[derive(clap::Args, Debug, Clone)]
pub struct Args {
    /// Run only this scenario (`models`, …); default: all.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Base seed of every random draw (a non-negative integer).
    #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
    pub seed: u64,
    /// Output folder (default `<repo>/target/verify`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Shorter runs (for CI): every gate, on fewer seeds, draws, periods and samples and
    /// shorter estimation tests; what gates nothing (Table 1's gains, the per-axis layer's
    /// chatter runs, the estimators' cross-validation) is the full run's.
    #[arg(long)]
    pub quick: bool,
    /// Worker threads for parallel runs (default: all cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub jobs: Option<u16>,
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
            threshold: format!("< {}", common::sig(limit, 3)),
            pass: measured.is_finite() && measured < limit,
            paper: String::new(),
        }
    }
}

/// One of the paper's claims, judged under the fair comparison.
#[derive(Debug, Clone)]
pub struct Verdict {
    /// The claim, in one line.
    pub claim: String,
    /// The paper's figure.
    pub paper: String,
    /// Our measured figure (with how it was measured).
    pub measured: String,
    /// Whether it holds.
    pub holds: bool,
}

/// What a scenario returns.
pub struct Outcome {
    /// Scenario name.
    pub name: &'static str,
    /// Its checks.
    pub checks: Vec<Check>,
    /// Markdown body of its report.
    pub report: String,
    /// The paper's claims this scenario judges.
    pub verdicts: Vec<Verdict>,
    /// Markdown the top-level report shows after the verdicts (e.g. the ablation table).
    pub headline: String,
}

const SCENARIOS: [&str; 6] = [
    "paper",
    "period",
    "estimation",
    "robustness",
    "faults",
    "models",
];

/// Runs the scenarios on a pool of `--jobs` workers; `Ok(false)` when a check failed.
pub fn run(args: &Args) -> anyhow::Result<bool> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = args.jobs {
        pool = pool.num_threads(usize::from(n));
    }
    let pool = pool.build().context("building the worker pool")?;
    pool.install(|| run_on_pool(args))
}

/// The file that marks a folder as written by `verify` (which may then replace it).
const MARKER: &str = ".rac-verify";
/// The file in a staging folder whose run has not finished.
const INCOMPLETE: &str = "INCOMPLETE";

/// Where the run writes while it runs: a sibling `<out>.partial-<pid>` that becomes `out`
/// only when everything is written (see [`publish`]).
fn staging(out: &std::path::Path) -> anyhow::Result<PathBuf> {
    let name = out
        .file_name()
        .ok_or_else(|| anyhow::anyhow!("output folder {} has no name", out.display()))?
        .to_string_lossy()
        .into_owned();
    let stage = out.with_file_name(format!("{name}.partial-{}", std::process::id()));
    if stage.exists() {
        std::fs::remove_dir_all(&stage)?;
    }
    std::fs::create_dir_all(&stage).with_context(|| format!("creating {}", stage.display()))?;
    std::fs::write(stage.join(MARKER), "written by cargo xtask verify\n")?;
    std::fs::write(
        stage.join(INCOMPLETE),
        "this verify run did not finish: its reports are partial\n",
    )?;
    Ok(stage)
}

/// Refuses an output folder that holds anything `verify` did not write there: it would be
/// replaced whole.
fn check_out(out: &std::path::Path, default: bool) -> anyhow::Result<()> {
    let foreign = out.is_dir()
        && std::fs::read_dir(out)?.next().is_some()
        && !out.join(MARKER).exists()
        && !default;
    if foreign {
        bail!(
            "{} is not empty and was not written by `cargo xtask verify` (no {MARKER}): choose another --out or empty it",
            out.display()
        );
    }
    Ok(())
}

/// Moves the finished staging folder to `out`: the old reports stay complete until the
/// moment the new ones replace them, so an interrupted run leaves either the old complete
/// folder or a `*.partial-*` one marked `INCOMPLETE`, never a mix.
fn publish(stage: &std::path::Path, out: &std::path::Path) -> anyhow::Result<()> {
    std::fs::remove_file(stage.join(INCOMPLETE))?;
    if out.exists() {
        let old = stage.with_extension("old");
        std::fs::rename(out, &old)
            .with_context(|| format!("moving the previous {} aside", out.display()))?;
        std::fs::rename(stage, out)?;
        std::fs::remove_dir_all(&old)?;
    } else {
        if let Some(parent) = out.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::rename(stage, out)?;
    }
    Ok(())
}

fn run_on_pool(args: &Args) -> anyhow::Result<bool> {
    let default = args.out.is_none();
    let final_out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::project_root().join("target").join("verify"));
    check_out(&final_out, default)?;
    if let Some(parent) = final_out.parent() {
        std::fs::create_dir_all(parent)?;
    }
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
    println!(
        "running {} side by side on {} worker thread(s)",
        selected.join(", "),
        rayon::current_num_threads()
    );
    let stage = staging(&final_out)?;
    let out = stage.clone();
    // The scenarios run side by side on the worker pool (each one's runs in parallel too), so
    // one scenario's sequential parts — its few long runs, its figures — overlap another's
    // runs. Each scenario's numbers depend only on its runs' specs, not on the schedule.
    let finished: Vec<anyhow::Result<Outcome>> = selected
        .par_iter()
        .with_max_len(1)
        .map(|&name| -> anyhow::Result<Outcome> {
            let dir = out.join(name);
            std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
            let started = std::time::Instant::now();
            let outcome = match name {
                "paper" => paper::run(args, &dir)?,
                "period" => period::run(args, &dir)?,
                "estimation" => estimation::run(args, &dir)?,
                "robustness" => robustness::run(args, &dir)?,
                "faults" => faults::run(args, &dir)?,
                "models" => models::run(args)?,
                _ => unreachable!("scenario list and dispatch agree"),
            };
            let secs = started.elapsed().as_secs_f64();
            common::above_bars(|| println!("scenario `{name}` done in {secs:.1} s"));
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
            Ok(outcome)
        })
        .collect();
    let outcomes = finished.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
    // The top-level report last, then the whole folder at once.
    std::fs::write(out.join("report.md"), top_report(args, &outcomes))?;
    publish(&stage, &final_out)?;
    let out = final_out;
    println!(
        "\n{:<78} {:>12} {:>22} {:>6}",
        "check", "measured", "threshold", ""
    );
    let mut all = true;
    for o in &outcomes {
        for c in &o.checks {
            all &= c.pass;
            println!(
                "{:<78} {:>12} {:>22} {:>6}",
                format!("{}: {}", o.name, c.name),
                common::sig(c.measured, 4),
                c.threshold,
                if c.pass { "ok" } else { "FAIL" }
            );
        }
    }
    let verdicts: Vec<&Verdict> = outcomes.iter().flat_map(|o| &o.verdicts).collect();
    if !verdicts.is_empty() {
        println!("\nthe paper's claims, at equal feedback:");
        for v in verdicts {
            println!(
                "  {:<15} {}",
                if v.holds { "holds" } else { "DOES NOT HOLD" },
                v.claim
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

/// The top-level report: the verdicts first, then the scenarios' headlines, then links.
fn top_report(args: &Args, outcomes: &[Outcome]) -> String {
    let mut top = String::from("# rac verification report\n\n");
    top += &format!(
        "Command: `cargo xtask verify{}{}` (seed {}).\n\n",
        if args.quick { " --quick" } else { "" },
        args.scenario
            .as_ref()
            .map_or(String::new(), |s| format!(" --scenario {s}")),
        args.seed
    );
    let verdicts: Vec<&Verdict> = outcomes.iter().flat_map(|o| &o.verdicts).collect();
    if !verdicts.is_empty() {
        top += "## The paper's claims, under the fair comparison\n\n";
        top += "| claim | paper | measured | verdict |\n|---|---|---|---|\n";
        for v in verdicts {
            top += &format!(
                "| {} | {} | {} | {} |\n",
                v.claim,
                v.paper,
                v.measured,
                if v.holds {
                    "**holds**"
                } else {
                    "**does not hold**"
                }
            );
        }
        top += "\n";
    }
    for o in outcomes {
        if !o.headline.is_empty() {
            top += &o.headline;
            top += "\n";
        }
    }
    top += "## Reports\n\n";
    for o in outcomes {
        let failed: Vec<&str> = o
            .checks
            .iter()
            .filter(|c| !c.pass)
            .map(|c| c.name.as_str())
            .collect();
        top += &format!(
            "- [`{}`]({}/report.md): {} checks, {} failed{}\n",
            o.name,
            o.name,
            o.checks.len(),
            failed.len(),
            if failed.is_empty() {
                String::new()
            } else {
                format!(" ({})", failed.join("; "))
            }
        );
    }
    top
}

/// A Markdown table of checks.
pub fn checks_table(checks: &[Check]) -> String {
    let mut s =
        String::from("| check | measured | threshold | paper | result |\n|---|---|---|---|---|\n");
    for c in checks {
        s += &format!(
            "| {} | {} | {} | {} | {} |\n",
            c.name,
            common::sig(c.measured, 4),
            c.threshold,
            c.paper,
            if c.pass { "pass" } else { "**FAIL**" }
        );
    }
    s
}

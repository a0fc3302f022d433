//! Scenario `period`: the paper cycle at control periods from 1 to 10 ms, every controller
//! under three designs of the gains — the continuous-time design scaled with the period
//! (ω = 0.25/T), the sampled-loop design on the sensors' filtered velocity (`suited`), and the
//! discrete design on the reconstructed state — each at equal feedback within the design;
//! the sampled loop's stability limit for each velocity estimate beside the designs' loop
//! rates; gates on the RV-4F's real cycles (7.1 ms CR750, 3.5 ms CR800).

use std::fmt::Write as _;

use rac_control::sampled::{SampledLoop, VelocityEstimate};
use rac_experiment::{Controller, PaperSetup, Preset, RunResult, RunSpec};

use super::common::{mean, mean_spread, results_of, sig};
use super::plot::{Chart, Series, save};
use super::{Args, Check, Outcome, Verdict};

/// The periods of the sweep (s).
const PERIODS: [f64; 6] = [1e-3, 2e-3, 3.5e-3, 5e-3, 7.1e-3, 10e-3];
/// The periods `--quick` runs: the gated ones.
const QUICK_PERIODS: [f64; 3] = [1e-3, 3.5e-3, 7.1e-3];
const DESIGNS: [Preset; 3] = [Preset::Continuous, Preset::Suited, Preset::Discrete];
const CONTROLLERS: [Controller; 6] = [
    Controller::PdGravity,
    Controller::ComputedTorque,
    Controller::RaNominal,
    Controller::RaPaper,
    Controller::RaPhysical,
    Controller::RaWrench,
];
/// The controller the real cycles' goals are for: RA with the physical estimator and its
/// wrench estimate (rac's best design; RA with the plain physical estimator is reported
/// beside it).
const GOAL: Controller = Controller::RaWrench;
/// The goals of the real cycles under the discrete design.
const GOAL_7_1_MM: f64 = 5.0;
const GOAL_7_1_DEG: f64 = 1.0;
const GOAL_3_5_MM: f64 = 2.0;
/// Saturation budget at the real cycles (% of ticks with a joint at its effort limit).
const SATURATION_PCT: f64 = 1.0;

fn ms(p: f64) -> String {
    format!("{} ms", sig(p * 1e3, 2))
}

/// The design's loop rate ω and the limit of its sampled loop at period `p`.
fn loop_rates(setup: &PaperSetup, design: Preset, p: f64) -> anyhow::Result<(f64, f64)> {
    let budget = setup.budget(&RunSpec {
        preset: design,
        ..RunSpec::paper_cycle(Controller::RaPhysical, p, 1)
    })?;
    let d = budget
        .suited
        .ok_or_else(|| anyhow::anyhow!("the sweep's designs carry their derivation"))?;
    Ok((d.loop_rate, d.rate_limit))
}

/// Runs the scenario.
pub fn run(args: &Args, out: &std::path::Path) -> anyhow::Result<Outcome> {
    let shared = super::common::rv4f()?;
    let setup = &shared.setup;
    let periods: &[f64] = if args.quick { &QUICK_PERIODS } else { &PERIODS };
    let seeds: Vec<u64> = if args.quick {
        vec![args.seed]
    } else {
        (0..3).map(|k| args.seed + k).collect()
    };
    let mut specs = Vec::new();
    for &design in &DESIGNS {
        for &p in periods {
            for ctl in CONTROLLERS {
                for &seed in &seeds {
                    specs.push(RunSpec {
                        preset: design,
                        ..RunSpec::paper_cycle(ctl, p, seed)
                    });
                }
            }
        }
    }
    let results = results_of(shared, &specs, "period")?;
    let pick = |design: Preset, ctl: Controller, p: f64| -> Vec<&RunResult> {
        results
            .iter()
            .filter(|r| r.spec.preset == design && r.spec.controller == ctl && r.spec.period == p)
            .collect()
    };
    let values = |design, ctl, p, f: &dyn Fn(&RunResult) -> f64| -> Vec<f64> {
        pick(design, ctl, p).into_iter().map(f).collect()
    };
    let rms = |design, ctl, p| mean(&values(design, ctl, p, &|r| r.summary.rms_mm));

    let mut report = String::new();
    let mut checks = Vec::new();
    let mut verdicts = Vec::new();
    writeln!(
        report,
        "The paper cycle (2 kg unknown payload, perturbed model, 1 cm collision at 4.2 s) at control periods {} for every controller, under three designs of the gains, each at equal feedback within the design (`docs/paper.md`, \"The sampled loop\" and \"The discrete design\"):\n\n- **continuous**: the continuous-time design scaled with the period, ω = 0.25/T, Λ_g = ω/5 (what rac did before);\n- **suited**: ω = half the stability limit of the sampled loop on the sensors' velocity (encoder difference, 100 Hz low-pass), Λ_g = ω/2;\n- **discrete**: every controller acts on the reconstructed state (the velocity at the sample from the position difference, the applied torque and the model) and ω is half the limit of that loop.\n\nSeeds {seeds:?}; RMS tool error in mm, mean over the seeds.\n",
        periods
            .iter()
            .map(|p| ms(*p))
            .collect::<Vec<_>>()
            .join(", ")
    )?;

    // The loop rates and the stability limits.
    writeln!(
        report,
        "## Loop rate and stability limit (1/s)\n\n| period | continuous ω | its limit | suited ω | its limit | discrete ω | its limit |\n|---|---|---|---|---|---|---|"
    )?;
    let mut rate_series: Vec<Vec<(f64, f64)>> = vec![Vec::new(); 4];
    // A design is unstable at the periods where its ω passes its limit; none does here, but
    // the check keeps the claim honest if a design changes.
    let mut unstable = 0usize;
    for &p in &PERIODS {
        let mut row = format!("| {} |", ms(p));
        for (i, &design) in DESIGNS.iter().enumerate() {
            let (w, lim) = loop_rates(setup, design, p)?;
            unstable += usize::from(w >= lim);
            write!(row, " {} | {} |", sig(w, 4), sig(lim, 4))?;
            if i > 0 {
                rate_series[i - 1].push((p * 1e3, lim));
            }
            if i == 0 {
                rate_series[2].push((p * 1e3, w));
            } else if i == 2 {
                rate_series[3].push((p * 1e3, w));
            }
        }
        writeln!(report, "{row}")?;
    }
    writeln!(
        report,
        "\nThe continuous design's limit is that of its own loop (Λ_g = ω/5, sensor velocity). Its ω stays below the limit over the whole range but far below what the loop allows; the other two run at half their limit (a gain margin of 2).\n"
    )?;
    checks.push(Check::below(
        "designs whose loop rate is past their sampled loop's limit, 1–10 ms",
        unstable as f64,
        0.5,
    ));
    // Closed form: the sampled loop with an exact velocity and the design family of the
    // discrete design loses stability at the same ωT at every period (no filter: the loop
    // scales with T).
    let exact = |p: f64| -> anyhow::Result<f64> {
        Ok(SampledLoop::new(p, VelocityEstimate::Exact, 0)?.rate_limit(0.5, true)? * p)
    };
    let spread = PERIODS
        .iter()
        .map(|&p| exact(p))
        .collect::<anyhow::Result<Vec<f64>>>()?;
    let (lo, hi) = spread
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(a, b), x| (a.min(*x), b.max(*x)));
    checks.push(Check::below(
        "discrete design: ω_lim·T the same at every period (relative spread)",
        (hi - lo) / hi,
        1e-5,
    ));

    // RMS against the period.
    writeln!(report, "## RMS tool error (mm)\n")?;
    let mut header = String::from("| design | controller |");
    let mut rule = String::from("|---|---|");
    for &p in periods {
        write!(header, " {} |", ms(p))?;
        rule += "---|";
    }
    writeln!(report, "{header}\n{rule}")?;
    for &design in &DESIGNS {
        for ctl in CONTROLLERS {
            let mut row = format!("| {} | {} |", design.name(), ctl.name());
            for &p in periods {
                write!(row, " {} |", sig(rms(design, ctl, p), 4))?;
            }
            writeln!(report, "{row}")?;
        }
    }

    // The real cycles in detail, and 1 ms (what the discrete design costs in smoothness).
    for &p in &[1e-3, 3.5e-3, 7.1e-3] {
        writeln!(
            report,
            "\n## {} in detail\n\n| design | controller | RMS mm | max mm | max deg | saturated % | torque power > 50 Hz % | diverged |\n|---|---|---|---|---|---|---|---|",
            ms(p)
        )?;
        for &design in &DESIGNS {
            for ctl in CONTROLLERS {
                let v = |f: &dyn Fn(&RunResult) -> f64| mean_spread(&values(design, ctl, p, f));
                let div = pick(design, ctl, p)
                    .iter()
                    .filter(|r| r.summary.diverged_s.is_some())
                    .count();
                writeln!(
                    report,
                    "| {} | {} | {} | {} | {} | {} | {} | {} |",
                    design.name(),
                    ctl.name(),
                    v(&|r| r.summary.rms_mm),
                    v(&|r| r.summary.max_mm),
                    v(&|r| r.summary.max_deg),
                    v(&|r| r.summary.saturated_pct),
                    v(&|r| 100.0 * r.summary.hf_torque_ratio),
                    if div == 0 {
                        "none".into()
                    } else {
                        div.to_string()
                    }
                )?;
            }
        }
    }

    // Gates.
    let diverged = results
        .iter()
        .filter(|r| r.summary.diverged_s.is_some())
        .count();
    checks.push(Check::below(
        "every design and controller, every period: runs diverged",
        diverged as f64,
        0.5,
    ));
    for &p in &[3.5e-3, 7.1e-3] {
        let worst = results
            .iter()
            .filter(|r| r.spec.period == p && r.spec.preset != Preset::Continuous)
            .map(|r| r.summary.saturated_pct)
            .fold(0.0, f64::max);
        checks.push(Check::below(
            format!(
                "{}: most ticks with a joint at its effort limit, suited and discrete designs (%)",
                ms(p)
            ),
            worst,
            SATURATION_PCT,
        ));
    }
    // The RMS goals hold for RA with the plain physical estimator too (gated as before the
    // wrench estimate existed); the orientation goal only with it.
    for ctl in [GOAL, Controller::RaPhysical] {
        for (p, goal) in [(7.1e-3, GOAL_7_1_MM), (3.5e-3, GOAL_3_5_MM)] {
            checks.push(Check::below(
                format!("{}, discrete design: {} RMS (mm)", ms(p), ctl.name()),
                rms(Preset::Discrete, ctl, p),
                goal,
            ));
        }
        checks.push(Check::below(
            format!(
                "1 ms: {} RMS, discrete design / continuous design",
                ctl.name()
            ),
            rms(Preset::Discrete, ctl, 1e-3) / rms(Preset::Continuous, ctl, 1e-3),
            1.0,
        ));
    }
    let d7 = rms(Preset::Discrete, GOAL, 7.1e-3);
    let d35 = rms(Preset::Discrete, GOAL, 3.5e-3);
    let d1 = rms(Preset::Discrete, GOAL, 1e-3);
    let c1 = rms(Preset::Continuous, GOAL, 1e-3);
    let deg7 = mean(&values(Preset::Discrete, GOAL, 7.1e-3, &|r| {
        r.summary.max_deg
    }));
    let mut c = Check::below(
        format!(
            "7.1 ms, discrete design: {} peak orientation error (deg)",
            GOAL.name()
        ),
        deg7,
        GOAL_7_1_DEG,
    );
    c.threshold = format!("≤ {GOAL_7_1_DEG}");
    c.pass = deg7.is_finite() && deg7 <= GOAL_7_1_DEG;
    checks.push(c);
    let pd7 = rms(Preset::Discrete, Controller::PdGravity, 7.1e-3);
    let cont7 = rms(Preset::Continuous, GOAL, 7.1e-3);
    let plain7 = rms(Preset::Discrete, Controller::RaPhysical, 7.1e-3);
    let plain_deg7 = mean(&values(
        Preset::Discrete,
        Controller::RaPhysical,
        7.1e-3,
        &|r| r.summary.max_deg,
    ));
    let plain35 = rms(Preset::Discrete, Controller::RaPhysical, 3.5e-3);
    writeln!(
        report,
        "\n## Goals at the real cycles ({}, discrete design)\n\n| goal | measured | met | RA (physical est.), no wrench estimate |\n|---|---|---|---|\n| 7.1 ms: RMS ≤ {GOAL_7_1_MM} mm | {} mm (PD at equal feedback: {} mm; continuous design: {} mm) | {} | {} mm |\n| 7.1 ms: peak orientation error ≤ {GOAL_7_1_DEG}° | {}° | {} | {}° |\n| 7.1 ms: no joint saturated in more than {SATURATION_PCT} % of ticks | see the checks | — | see the checks |\n| 3.5 ms: RMS ≤ {GOAL_3_5_MM} mm | {} mm | {} | {} mm |\n| 1 ms: no worse than the continuous design | {} mm against {} mm | {} | — |\n\nThe peak orientation error at 7.1 ms is the collision's: the second robot hits the gripper, and the moment it makes is answered by the feedback budget every controller has until the wrench estimate (20 Hz pre-filter, one period late) takes it over (the observer's model includes the estimate); outside the collision the orientation error stays well below 1° (`docs/paper.md`).",
        GOAL.name(),
        sig(d7, 4),
        sig(pd7, 4),
        sig(cont7, 4),
        if d7 <= GOAL_7_1_MM { "yes" } else { "**no**" },
        sig(plain7, 4),
        sig(deg7, 4),
        if deg7 <= GOAL_7_1_DEG {
            "yes"
        } else {
            "**no**"
        },
        sig(plain_deg7, 4),
        sig(d35, 4),
        if d35 <= GOAL_3_5_MM { "yes" } else { "**no**" },
        sig(plain35, 4),
        sig(d1, 4),
        sig(c1, 4),
        if d1 <= c1 { "yes" } else { "**no**" },
    )?;
    verdicts.push(Verdict {
        claim: "rac: the discrete design tracks within 5 mm and 1° at the RV-4F's 7.1 ms cycle".into(),
        paper: "(rac's goal; the paper runs at 1 ms)".into(),
        measured: format!(
            "{} {} mm RMS, {}° peak (the collision; PD at equal feedback {} mm; the continuous design {} mm; without the wrench estimate {} mm, {}°)",
            GOAL.name(),
            sig(d7, 4),
            sig(deg7, 4),
            sig(pd7, 4),
            sig(cont7, 4),
            sig(plain7, 4),
            sig(plain_deg7, 4)
        ),
        holds: d7 <= GOAL_7_1_MM && deg7 <= GOAL_7_1_DEG,
    });

    // Figures.
    let names = [
        "continuous: PD + g",
        "continuous: RA (physical est.)",
        "suited: PD + g",
        "suited: RA (physical est.)",
        "discrete: PD + g",
        "discrete: RA (physical est.)",
        "discrete: RA (physical est. + wrench)",
    ];
    let mut series = Vec::new();
    for (i, &design) in DESIGNS.iter().enumerate() {
        for (j, ctl) in [Controller::PdGravity, Controller::RaPhysical]
            .into_iter()
            .enumerate()
        {
            series.push(Series {
                name: names[2 * i + j],
                points: periods
                    .iter()
                    .map(|&p| (p * 1e3, rms(design, ctl, p)))
                    .collect(),
                color: 2 * i + j,
            });
        }
    }
    series.push(Series {
        name: names[6],
        points: periods
            .iter()
            .map(|&p| (p * 1e3, rms(Preset::Discrete, GOAL, p)))
            .collect(),
        color: 6,
    });
    save(
        &out.join("rms_vs_period"),
        &Chart {
            title: "RMS tool error against the control period (paper cycle, 2 kg payload, collision)",
            x_label: "control period (ms)",
            y_label: "RMS tool error (mm)",
            series,
            markers: vec![(3.5, "CR800: 3.5 ms"), (7.1, "CR750: 7.1 ms")],
            log: true,
        },
    )?;
    let rate_names = [
        "stability limit, sensor velocity (suited)",
        "stability limit, reconstructed state (discrete)",
        "continuous design: ω = 0.25/T",
        "discrete design: ω = limit/2",
    ];
    save(
        &out.join("loop_rate_vs_period"),
        &Chart {
            title: "Loop rate ω of the designs and the sampled loop's stability limit",
            x_label: "control period (ms)",
            y_label: "ω (1/s)",
            series: rate_series
                .into_iter()
                .enumerate()
                .map(|(i, points)| Series {
                    name: rate_names[i],
                    points,
                    color: i,
                })
                .collect(),
            markers: vec![(3.5, "CR800: 3.5 ms"), (7.1, "CR750: 7.1 ms")],
            log: true,
        },
    )?;
    writeln!(
        report,
        "\nFigures: `rms_vs_period.png` / `.svg` (log axes), `loop_rate_vs_period.png` / `.svg` (the stability limits and the designs' loop rates, log axes)."
    )?;
    Ok(Outcome {
        name: "period",
        checks,
        report,
        verdicts,
        headline: String::new(),
    })
}

//! Scenario `paper`: the pick-and-place on the RV-4F with a perturbed model, sensor noise and
//! a second robot's collision at 4.2 s, with and without an unknown 2 kg payload, at 1 ms and
//! at the RV-4F's 7.1 ms cycle; every controller of the catalogue at equal feedback (the
//! ablations); three seeds as Table 2's three tests; Table 1's gains as a finding.

use std::fmt::Write as _;

use rac_experiment::{
    Controller, PaperSetup, Preset, RECOVERY_BAND_MM, Record, RunResult, RunSpec, T_HIT, metrics,
};

use super::common::{
    self, Shared, mean, mean_spread, opt, results_of, run_all_sharing_the_pick, sig,
};
use super::plot::{Chart, Series, save};
use super::{Args, Check, Outcome, Verdict};

const PERIODS: [f64; 2] = [1e-3, rac_sim::RV4F_CYCLE];
const PAYLOADS: [f64; 2] = [rac_experiment::PAYLOAD_KG, 0.0];
/// rac's tracking goal at 1 ms with the payload (mm RMS; not the paper's).
const RMS_GOAL_MM: f64 = 0.15;

/// How far above its noise gain `(1 + Λ_g/ω)²` RA's share of torque power above 50 Hz may be,
/// as a multiple of PD's, before the check fails. The noise gain is the ratio's expected
/// value, and the measured ratio scatters around it with the noise's realisation: per seed
/// 0.923–1.066 of it in the full runs of 2026-12-18, and a change that only rounded `J⁻¹`
/// differently moved the three seeds' mean from 0.995 to 0.99995. A gate at 1 was a coin
/// flip on such changes (and on another machine's libm); 1.25 is three times the largest
/// scatter seen, and a limit cycle is a factor of ten or more (the per-axis layer's relay:
/// 90.8 % of the power above 50 Hz against PD's 0.02 %).
const NOISE_GAIN_SCATTER: f64 = 1.25;

fn period_name(p: f64) -> String {
    format!("{} ms", sig(p * 1e3, 2))
}

/// The specs of the ablation study, in table order.
pub fn ablation_specs(seeds: &[u64]) -> Vec<RunSpec> {
    let mut specs = Vec::new();
    for &period in &PERIODS {
        for &payload in &PAYLOADS {
            for ctl in Controller::ALL {
                for &seed in seeds {
                    specs.push(RunSpec {
                        payload,
                        ..RunSpec::paper_cycle(ctl, period, seed)
                    });
                }
            }
        }
    }
    specs
}

struct Rows<'a> {
    results: &'a [RunResult],
}

impl Rows<'_> {
    fn pick(&self, ctl: Controller, period: f64, payload: f64) -> Vec<&RunResult> {
        self.results
            .iter()
            .filter(|r| {
                r.spec.controller == ctl
                    && r.spec.period == period
                    && r.spec.payload == payload
                    && r.spec.preset == Preset::Suited
            })
            .collect()
    }

    fn values(
        &self,
        ctl: Controller,
        period: f64,
        payload: f64,
        f: &dyn Fn(&RunResult) -> f64,
    ) -> Vec<f64> {
        self.pick(ctl, period, payload).into_iter().map(f).collect()
    }

    fn mean(
        &self,
        ctl: Controller,
        period: f64,
        payload: f64,
        f: &dyn Fn(&RunResult) -> f64,
    ) -> f64 {
        mean(&self.values(ctl, period, payload, f))
    }
}

fn recovery(r: &RunResult) -> f64 {
    r.summary.recovery_s.unwrap_or(f64::INFINITY)
}

/// Runs the scenario.
pub fn run(args: &Args, out: &std::path::Path) -> anyhow::Result<Outcome> {
    let shared = common::rv4f()?;
    let setup = &shared.setup;
    let seeds: Vec<u64> = if args.quick {
        vec![args.seed]
    } else {
        (0..3).map(|k| args.seed + k).collect()
    };
    let specs = ablation_specs(&seeds);
    // The runs with and without the payload share the cycle up to the pick.
    let runs = run_all_sharing_the_pick(shared, &specs, "paper")?;
    let (results, records): (Vec<RunResult>, Vec<Record>) = runs.into_iter().unzip();
    let rows = Rows { results: &results };
    let mut report = String::new();
    let mut checks = Vec::new();
    let mut verdicts = Vec::new();

    writeln!(
        report,
        "RV-4F (the bundled `models/rv4f.urdf`), tool `tcp`; the {} s pick-and-place cycle (pick at {} s, hold from {} s, release at {} s); controller model perturbed (mass ±15 %, COM ±1 cm, inertia ±20 %, seeded); encoder 2^22 counts/rev, 100 Hz velocity filter, torque noise 0.2 N·m; a second RV-4F hits the gripper at t = {T_HIT} s (1 cm overlap). Every controller gets the same sampled-loop number ρ per task axis and the same Λ_g (equal feedback, `docs/paper.md`). Seeds: {seeds:?}. Recovery: time from the start of the collision window ({} s before the hit) until the tool error is back inside {RECOVERY_BAND_MM} mm for good (0: never left).\n",
        rac_experiment::CYCLE_S,
        setup.cycle.pick,
        setup.cycle.hold_start,
        setup.cycle.release,
        rac_experiment::WINDOW_BEFORE,
    )?;

    // The ablation table: one row per controller, mean (min–max) over the seeds.
    let ablation_start = report.len();
    writeln!(report, "## Ablations at equal feedback\n")?;
    for &period in &PERIODS {
        for &payload in &PAYLOADS {
            writeln!(
                report,
                "### {}, {}\n",
                period_name(period),
                if payload > 0.0 {
                    format!("unknown payload {} kg", sig(payload, 2))
                } else {
                    "no payload".into()
                }
            )?;
            writeln!(
                report,
                "| controller | RMS mm | RMS without contact mm | max mm | max deg | Eq. 30 % | peak at collision mm | recovery s | saturated % | s sign changes/s | torque power > 50 Hz % | torque TV N·m/s | diverged |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|"
            )?;
            for ctl in Controller::ALL {
                let v = |f: &dyn Fn(&RunResult) -> f64| {
                    mean_spread(&rows.values(ctl, period, payload, f))
                };
                let rec: Vec<f64> = rows.values(ctl, period, payload, &recovery);
                let rec_txt = if rec.iter().all(|x| x.is_finite()) {
                    mean_spread(&rec)
                } else {
                    format!(
                        "never in {} of {}",
                        rec.iter().filter(|x| !x.is_finite()).count(),
                        rec.len()
                    )
                };
                let div = rows
                    .pick(ctl, period, payload)
                    .iter()
                    .filter(|r| r.summary.diverged_s.is_some())
                    .count();
                writeln!(
                    report,
                    "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    ctl.name(),
                    v(&|r| r.summary.rms_mm),
                    v(&|r| r.summary.rms_free_mm),
                    v(&|r| r.summary.max_mm),
                    v(&|r| r.summary.max_deg),
                    v(&|r| r.summary.eq30.unwrap_or(f64::NAN)),
                    v(&|r| r.summary.peak_after_mm),
                    rec_txt,
                    v(&|r| r.summary.saturated_pct),
                    v(&|r| r.summary.chatter),
                    v(&|r| 100.0 * r.summary.hf_torque_ratio),
                    v(&|r| r.summary.torque_tv),
                    if div == 0 {
                        "none".to_string()
                    } else {
                        format!("{div}")
                    }
                )?;
            }
            writeln!(report)?;
        }
    }

    {
        // Where the error is: the contact's deflection against the tracking without it.
        let (p1, pl) = (1e-3, PAYLOADS[0]);
        let m = |c, f: &dyn Fn(&RunResult) -> f64| rows.mean(c, p1, pl, f);
        let (ra, ra_free) = (
            m(Controller::RaPhysical, &|r| r.summary.rms_mm),
            m(Controller::RaPhysical, &|r| r.summary.rms_free_mm),
        );
        let (pd, pd_free) = (
            m(Controller::PdGravity, &|r| r.summary.rms_mm),
            m(Controller::PdGravity, &|r| r.summary.rms_free_mm),
        );
        let (rw, rw_free) = (
            m(Controller::RaWrench, &|r| r.summary.rms_mm),
            m(Controller::RaWrench, &|r| r.summary.rms_free_mm),
        );
        writeln!(
            report,
            "Where the error is (1 ms, payload): without the ticks in contact RA (physical est.) tracks to {} mm RMS against PD's {} mm (ratio {}); with them {} against {} mm (ratio {}). During the contact the tool deflects by the contact force over the loop's stiffness, which the equal-feedback budget gives every controller alike; the paper's law has no term that does better there. rac's wrench estimate is such a term (the paper's per-axis `G_k` on the physical model, on the pre-filter's time scale): with it RA tracks to {} mm RMS, {} mm without the contact ticks.\n",
            sig(ra_free, 4),
            sig(pd_free, 4),
            sig(ra_free / pd_free, 3),
            sig(ra, 4),
            sig(pd, 4),
            sig(ra / pd, 3),
            sig(rw, 4),
            sig(rw_free, 4),
        )?;
    }
    let headline = report[ablation_start..].to_string();
    // Equal feedback: ρ and Λ_g of every row against the PD row of the same run.
    let mut worst_rho: f64 = 0.0;
    let mut worst_lg: f64 = 0.0;
    for r in &results {
        let Some(pd) = results
            .iter()
            .find(|p| p.spec == r.spec.with_controller(Controller::PdGravity))
        else {
            anyhow::bail!("no PD row for {:?}", r.spec)
        };
        for k in 0..6 {
            worst_rho = worst_rho.max((r.rho[k] - pd.rho[k]).abs() / pd.rho[k]);
            worst_lg = worst_lg.max((r.lambda_g[k] - pd.lambda_g[k]).abs() / pd.lambda_g[k]);
        }
    }
    writeln!(
        report,
        "## Feedback budget per controller\n\nSampled-loop number ρ_k = (total linear feedback gain on axis k inside the boundary layer)·T/Λ̂_kk at the start pose, and Λ_g, seed {}:\n\n| period | controller | ρ x | ρ y | ρ z | ρ rx | ρ ry | ρ rz | Λ_g (1/s) |\n|---|---|---|---|---|---|---|---|---|",
        seeds[0]
    )?;
    for &period in &PERIODS {
        for ctl in Controller::ALL {
            if let Some(r) = rows.pick(ctl, period, PAYLOADS[0]).first() {
                writeln!(
                    report,
                    "| {} | {} | {} | {} |",
                    period_name(period),
                    ctl.name(),
                    r.rho
                        .iter()
                        .map(|x| sig(*x, 4))
                        .collect::<Vec<_>>()
                        .join(" | "),
                    sig(r.lambda_g[0], 4)
                )?;
            }
        }
    }
    writeln!(
        report,
        "\nLargest relative difference to PD's ρ over every row and axis: {}; of Λ_g: {}.\n",
        sig(worst_rho, 3),
        sig(worst_lg, 3)
    )?;
    checks.push(Check::below(
        "equal feedback: max relative ρ difference to PD",
        worst_rho,
        0.01,
    ));
    checks.push(Check::below(
        "equal feedback: max relative Λ_g difference to PD",
        worst_lg,
        0.01,
    ));

    // Determinism: the first RA row again, bit for bit.
    let probe = RunSpec::paper_cycle(Controller::RaPhysical, 1e-3, seeds[0]);
    let idx = specs
        .iter()
        .position(|s| *s == probe)
        .ok_or_else(|| anyhow::anyhow!("the probe row is in the table"))?;
    let (again, rec_again) = setup.run_with_record(&probe)?;
    let identical = again == results[idx] && rec_again.same_bits(&records[idx]);
    checks.push(Check::below(
        "determinism: rerun of RA (physical est.) 1 ms differs from the table row",
        f64::from(u8::from(!identical)),
        0.5,
    ));
    let diverged = results
        .iter()
        .filter(|r| r.summary.diverged_s.is_some())
        .count();
    checks.push(Check::below(
        "suited presets: runs diverged",
        diverged as f64,
        0.5,
    ));

    // Gates at 1 ms with the payload, means over the seeds.
    let (p1, pl) = (1e-3, PAYLOADS[0]);
    let pd_rms = rows.mean(Controller::PdGravity, p1, pl, &|r| r.summary.rms_mm);
    let ra_rms = rows.mean(Controller::RaPhysical, p1, pl, &|r| r.summary.rms_mm);
    let ratio = ra_rms / pd_rms;
    // The paper's ratio is a verdict (below), not a gate: at equal feedback in a stable
    // sampled loop it does not hold, and the report says so. The gates are what the design
    // must deliver: RA at most PD's error, no saturation, no chatter.
    let mut c = Check::below("1 ms: RA (physical est.) RMS / PD RMS", ratio, 1.0);
    c.paper = "±4 % vs ±8 % (0.5)".into();
    checks.push(c);
    let worst_sat = Controller::ALL
        .iter()
        .flat_map(|&ctl| rows.values(ctl, p1, pl, &|r| r.summary.saturated_pct))
        .fold(0.0, f64::max);
    checks.push(Check::below(
        "1 ms: most ticks with a joint at its effort limit, any controller (%)",
        worst_sat,
        1.0,
    ));
    let hf = |ctl| rows.mean(ctl, p1, pl, &|r| 100.0 * r.summary.hf_torque_ratio);
    checks.push(Check::below(
        "1 ms: RA (physical est.) torque power above 50 Hz (%; a relay limit cycle: tens of %)",
        hf(Controller::RaPhysical),
        1.0,
    ));
    // RA's loop has the velocity gain K + D + Λ̂Λ_g where PD's has K + D (the model term
    // M̂ ẍ_eq holds Λ̂ Λ_g ė): (1 + r) times PD's, with r = Λ_g/ω, on the same velocity noise,
    // so its noise torque power is (1 + r)² PD's (`docs/paper.md`, "Smoothness"). Chatter
    // would be orders of magnitude above that. (1 + r)² is the ratio's expected value, not a
    // bound on it: the gate allows NOISE_GAIN_SCATTER times it (below).
    let budget = setup.budget(&RunSpec::paper_cycle(Controller::RaPhysical, p1, seeds[0]))?;
    let r_conv =
        budget.robust.lambda_g[0] / budget.suited.as_ref().map_or(f64::NAN, |d| d.loop_rate);
    let mut c = Check::below(
        "1 ms: RA (physical est.) torque power above 50 Hz / PD's, over (1 + Λ_g/ω)²",
        hf(Controller::RaPhysical) / hf(Controller::PdGravity) / (1.0 + r_conv).powi(2),
        NOISE_GAIN_SCATTER,
    );
    c.threshold = format!("≤ {NOISE_GAIN_SCATTER}");
    c.pass = c.measured.is_finite() && c.measured <= NOISE_GAIN_SCATTER;
    checks.push(c);
    // rac's design: the wrench estimate takes over the contact force.
    let rw = rows.mean(Controller::RaWrench, p1, pl, &|r| r.summary.rms_mm);
    let mut c = Check::below(
        "1 ms: RA (physical est. + wrench) RMS (mm)",
        rw,
        RMS_GOAL_MM,
    );
    c.threshold = format!("≤ {RMS_GOAL_MM}");
    c.pass = rw.is_finite() && rw <= RMS_GOAL_MM;
    checks.push(c);
    checks.push(Check::below(
        "1 ms: RA (physical est. + wrench) torque power above 50 Hz (%; a relay limit cycle: tens of %)",
        hf(Controller::RaWrench),
        1.0,
    ));
    let rw_peak = rows.mean(Controller::RaWrench, p1, pl, &|r| r.summary.peak_after_mm);
    let ra_peak = rows.mean(Controller::RaPhysical, p1, pl, &|r| r.summary.peak_after_mm);
    let rac_goal = Verdict {
        claim: format!(
            "rac: with its wrench estimate RA tracks the paper cycle within {RMS_GOAL_MM} mm RMS at 1 ms"
        ),
        paper: "(rac's goal; the paper's law has no such term)".into(),
        measured: format!(
            "{} mm RMS (without the wrench estimate {} mm, PD {} mm); peak at the collision {} mm against {} mm without; {} % of the torque power above 50 Hz (PD {} %)",
            sig(rw, 4),
            sig(ra_rms, 4),
            sig(pd_rms, 4),
            sig(rw_peak, 4),
            sig(ra_peak, 4),
            sig(hf(Controller::RaWrench), 3),
            sig(hf(Controller::PdGravity), 3),
        ),
        holds: rw <= RMS_GOAL_MM,
    };
    let ra30 = rows.mean(Controller::RaPhysical, p1, pl, &|r| {
        r.summary.eq30.unwrap_or(f64::NAN)
    });
    let pd30 = rows.mean(Controller::PdGravity, p1, pl, &|r| {
        r.summary.eq30.unwrap_or(f64::NAN)
    });
    verdicts.push(Verdict {
        claim: "Robust adaptive control tracks the tool path with about half of PD's error (Fig. 3: ±4 % against ±8 %)".into(),
        paper: "ratio 0.5".into(),
        measured: format!(
            "RMS tool error {} mm against PD's {} mm (ratio {}); Eq. 30 {} % against {} % (1 ms, 2 kg payload, equal feedback, mean of {} seeds)",
            sig(ra_rms, 4),
            sig(pd_rms, 4),
            sig(ratio, 3),
            sig(ra30, 3),
            sig(pd30, 3),
            seeds.len()
        ),
        holds: ratio <= 0.5,
    });
    let p7 = PERIODS[1];
    let pd7 = rows.mean(Controller::PdGravity, p7, pl, &|r| r.summary.rms_mm);
    let ra7 = rows.mean(Controller::RaPhysical, p7, pl, &|r| r.summary.rms_mm);
    verdicts.push(Verdict {
        claim: "… and at the RV-4F's real 7.1 ms cycle".into(),
        paper: "ratio 0.5".into(),
        measured: format!(
            "RMS {} mm against PD's {} mm (ratio {})",
            sig(ra7, 4),
            sig(pd7, 4),
            sig(ra7 / pd7, 3)
        ),
        holds: ra7 / pd7 <= 0.5,
    });
    let rec_ra = rows.mean(Controller::RaPhysical, p1, pl, &recovery);
    let rec_pd = rows.mean(Controller::PdGravity, p1, pl, &recovery);
    let peak_ra = rows.mean(Controller::RaPhysical, p1, pl, &|r| r.summary.peak_after_mm);
    let peak_pd = rows.mean(Controller::PdGravity, p1, pl, &|r| r.summary.peak_after_mm);
    // Sooner: a shorter recovery; when both stay inside the band throughout (0 = 0), the
    // claim is judged on the peak error in the window instead, and the report says so.
    let sooner = rec_ra < rec_pd || (rec_ra == 0.0 && rec_pd == 0.0 && peak_ra < peak_pd);
    let mut c = Check::below(
        format!("1 ms: RA (physical est.) recovery − PD recovery (s, {RECOVERY_BAND_MM} mm band)"),
        if rec_ra.is_finite() && !rec_pd.is_finite() {
            f64::NEG_INFINITY
        } else {
            rec_ra - rec_pd
        },
        0.0,
    );
    c.pass = sooner;
    c.threshold = "< 0 (or both 0 and a lower peak)".into();
    c.paper = "faster recovery".into();
    checks.push(c);
    verdicts.push(Verdict {
        claim: "After the collision the robust adaptive law recovers faster than PD".into(),
        paper: "faster recovery (Figs. 2–3)".into(),
        measured: format!(
            "back inside {RECOVERY_BAND_MM} mm after {} s against PD's {} s; peak {} mm against {} mm",
            opt(Some(rec_ra).filter(|x| x.is_finite()), "never"),
            opt(Some(rec_pd).filter(|x| x.is_finite()), "never"),
            sig(peak_ra, 4),
            sig(peak_pd, 4)
        ),
        holds: sooner,
    });
    let ra_paper = rows.mean(Controller::RaPaper, p1, pl, &|r| r.summary.rms_mm);
    let ra_nom = rows.mean(Controller::RaNominal, p1, pl, &|r| r.summary.rms_mm);
    let ra_paper7 = rows.mean(Controller::RaPaper, p7, pl, &|r| r.summary.rms_mm);
    let ra_nom7 = rows.mean(Controller::RaNominal, p7, pl, &|r| r.summary.rms_mm);
    verdicts.push(Verdict {
        claim: "The paper's online estimator (Eqs. 18–26) improves tracking over the same law without adaptation".into(),
        paper: "implied by Figs. 3 and 5".into(),
        measured: format!(
            "RMS {} mm with it against {} mm without at 1 ms; {} against {} mm at 7.1 ms",
            sig(ra_paper, 4),
            sig(ra_nom, 4),
            sig(ra_paper7, 4),
            sig(ra_nom7, 4)
        ),
        holds: ra_paper < ra_nom && ra_paper7 < ra_nom7,
    });
    let ad = rows.mean(Controller::AdaptiveOnly, p1, pl, &|r| r.summary.rms_mm);
    verdicts.push(Verdict {
        claim: "The robust term adds accuracy beyond adaptation alone (at equal feedback)".into(),
        paper: "Section 3 (Eq. 14)".into(),
        measured: format!(
            "RMS {} mm with it against {} mm for adaptation with the whole budget as K (1 ms, payload; inside its boundary layer the robust term is the same linear feedback, so the two differ only where s leaves the layer; a difference under 1 % counts as none)",
            sig(ra_rms, 4),
            sig(ad, 4)
        ),
        holds: ra_rms < 0.99 * ad,
    });

    // `--quick` runs what its gates read: the per-axis layer's runs (the chatter's
    // evidence) and Table 1's gains (a finding) gate nothing and are the full run's.
    chatter(
        shared,
        &seeds,
        args.quick,
        &rows,
        &mut report,
        &mut verdicts,
    )?;
    verdicts.push(rac_goal);
    if args.quick {
        writeln!(
            report,
            "\n## Table 1's gains on this model (finding, not a gate)\n\nIn the full run only (`cargo xtask verify`): `--quick` runs what its gates read.\n"
        )?;
    } else {
        table1(shared, &seeds, &mut report)?;
    }
    figures(out, setup, &specs, &records, seeds[0], &mut report)?;
    std::fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&results)?,
    )?;
    writeln!(
        report,
        "\nEvery row as typed JSON (spec, ρ, Λ_g, summary): `results.json`; reproduce one with `rac_experiment::run(&spec)`."
    )?;
    Ok(Outcome {
        name: "paper",
        checks,
        report,
        verdicts,
        headline,
    })
}

/// The robust term's chatter: the per-axis boundary layer (the ablation) against the suited
/// design's layer sized for the coupled in-layer loop (`BoundaryLayer::Coupled`, the rows of
/// the tables above), every controller at its equal-feedback budget, 1 ms with the payload.
/// The smoothness gates are in `run`; this is the evidence and a verdict. `quick` leaves out
/// the per-axis layer's runs (the verdict then rests on the suited rows alone, as it does in
/// the full run; only its evidence is shorter).
fn chatter(
    shared: &Shared,
    seeds: &[u64],
    quick: bool,
    rows: &Rows<'_>,
    report: &mut String,
    verdicts: &mut Vec<Verdict>,
) -> anyhow::Result<()> {
    let (p1, pl) = (1e-3, PAYLOADS[0]);
    let mut specs = Vec::new();
    for ctl in Controller::ALL {
        for &seed in seeds {
            specs.push(RunSpec {
                preset: Preset::SuitedPerAxis,
                ..RunSpec::paper_cycle(ctl, p1, seed)
            });
        }
    }
    let setup = &shared.setup;
    let per_axis_budget = setup.budget(&specs[0])?;
    let coupled = setup.budget(&RunSpec {
        preset: Preset::Suited,
        ..specs[0].clone()
    })?;
    let res = if quick {
        Vec::new()
    } else {
        results_of(shared, &specs, "chatter")?
    };
    let (Some(per_axis), Some(cpl)) = (per_axis_budget.suited.as_ref(), coupled.suited.as_ref())
    else {
        anyhow::bail!("suited budgets carry their derivation")
    };
    writeln!(
        report,
        "\n## The robust term's chatter (1 ms, 2 kg payload)\n\nThe robust term is diagonal but the RV-4F's task inertia is strongly coupled at the flange: a force on one axis alone accelerates it by (Λ̂⁻¹)_kk, {} times 1/Λ̂_kk on [x, y, z, rx, ry, rz]. Sized per axis (β(Δ_k+η)/Φ_k = ω_r Λ̂_kk), the fastest mode of the in-layer robust loop runs at {} 1/s = {}·ω_r, past the sampled loop's stability limit of {} 1/s, so the term acts as a relay: a limit cycle. The suited design sizes the layer for the coupled loop (D shaped by 1/(Λ̂⁻¹)_kk and scaled to λ_max(Λ̂⁻¹D) = ω_r = {} 1/s): the rows of the tables above. {}\n",
        per_axis
            .coupling
            .iter()
            .map(|x| sig(*x, 3))
            .collect::<Vec<_>>()
            .join(", "),
        sig(per_axis.robust_rate, 4),
        sig(per_axis.robust_rate / (per_axis.loop_rate / 2.0), 3),
        sig(per_axis.rate_limit, 4),
        sig(cpl.robust_rate, 4),
        if quick {
            "The per-axis layer's runs are the full run's (`cargo xtask verify`): they gate nothing, and `--quick` runs what its gates read."
        } else {
            "The per-axis layer, every controller again at its equal-feedback budget (PD: K = (ω_K + ω_r) Λ̂):"
        },
    )?;
    let vals = |ctl: Controller, f: &dyn Fn(&RunResult) -> f64| -> Vec<f64> {
        res.iter()
            .filter(|r| r.spec.controller == ctl)
            .map(f)
            .collect()
    };
    if !quick {
        writeln!(
            report,
            "| controller | RMS mm | max deg | saturated % | s sign changes/s | robust-term sign changes/s | torque power > 50 Hz % | torque TV N·m/s |\n|---|---|---|---|---|---|---|---|"
        )?;
        for ctl in Controller::ALL {
            let v = |f: &dyn Fn(&RunResult) -> f64| mean_spread(&vals(ctl, f));
            writeln!(
                report,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                ctl.name(),
                v(&|r| r.summary.rms_mm),
                v(&|r| r.summary.max_deg),
                v(&|r| r.summary.saturated_pct),
                v(&|r| r.summary.chatter),
                v(&|r| r.summary.robust_chatter),
                v(&|r| 100.0 * r.summary.hf_torque_ratio),
                v(&|r| r.summary.torque_tv),
            )?;
        }
    }
    let ra = rows.mean(Controller::RaPhysical, p1, pl, &|r| r.summary.rms_mm);
    let pd = rows.mean(Controller::PdGravity, p1, pl, &|r| r.summary.rms_mm);
    let hf_smooth = rows.mean(Controller::RaPhysical, p1, pl, &|r| {
        r.summary.hf_torque_ratio
    });
    let hf_pd = rows.mean(Controller::PdGravity, p1, pl, &|r| {
        r.summary.hf_torque_ratio
    });
    let hf_chatter = mean(&vals(Controller::RaPhysical, &|r| {
        r.summary.hf_torque_ratio
    }));
    let ra_chatter = mean(&vals(Controller::RaPhysical, &|r| r.summary.rms_mm));
    let coupled_text = format!(
        "the suited (coupled) layer {} % (PD: {} %) and {} mm RMS against PD's {} mm at the same budget: ratio {}.",
        sig(100.0 * hf_smooth, 3),
        sig(100.0 * hf_pd, 3),
        sig(ra, 4),
        sig(pd, 4),
        sig(ra / pd, 3)
    );
    let coupled_measured = format!(
        "RA's RMS is {} mm against PD's {} mm (ratio {}, 1 ms, payload, equal feedback)",
        sig(ra, 4),
        sig(pd, 4),
        sig(ra / pd, 3)
    );
    // The per-axis layer's figures where they were run (not in `--quick`).
    let (text, measured) = if quick {
        (
            format!("With {coupled_text}"),
            format!(
                "sized for the coupled loop (the suited design), {} % of RA's torque power lies above 50 Hz (PD {} %), and {coupled_measured}; the per-axis layer's runs are the full run's",
                sig(100.0 * hf_smooth, 3),
                sig(100.0 * hf_pd, 3),
            ),
        )
    } else {
        (
            format!(
                "With the per-axis layer RA (physical est.) has {} % of its torque power above 50 Hz and {} mm RMS; with {coupled_text}",
                sig(100.0 * hf_chatter, 3),
                sig(ra_chatter, 4),
            ),
            format!(
                "sized per axis, {} % of RA's torque power lies above 50 Hz (PD {} %); sized for the coupled loop (the suited design), {} %, and {coupled_measured}",
                sig(100.0 * hf_chatter, 3),
                sig(100.0 * hf_pd, 3),
                sig(100.0 * hf_smooth, 3),
            ),
        )
    };
    writeln!(report, "\n{text}")?;
    verdicts.push(Verdict {
        claim: "… and it keeps that advantage with a robust term that does not chatter".into(),
        paper: "sat(s/Φ) is there to prevent chattering (Eq. 28)".into(),
        measured,
        holds: ra / pd <= 0.5,
    });
    Ok(())
}

/// Table 1's gains on this model, and PD at the same (equal-feedback) budget: a finding.
fn table1(shared: &Shared, seeds: &[u64], report: &mut String) -> anyhow::Result<()> {
    writeln!(
        report,
        "## Table 1's gains on this model (finding, not a gate)\n"
    )?;
    let mut specs = Vec::new();
    for &period in &PERIODS {
        for ctl in [Controller::RaPaper, Controller::PdGravity] {
            for &seed in seeds {
                specs.push(RunSpec {
                    preset: Preset::Table1,
                    ..RunSpec::paper_cycle(ctl, period, seed)
                });
            }
        }
    }
    for period in [5e-4, 2.5e-4] {
        specs.push(RunSpec {
            preset: Preset::Table1,
            ..RunSpec::paper_cycle(Controller::RaPaper, period, seeds[0])
        });
    }
    let res = results_of(shared, &specs, "table 1")?;
    writeln!(
        report,
        "| period | controller | RMS mm | max deg | saturated % | s sign changes/s | diverged |\n|---|---|---|---|---|---|---|"
    )?;
    let mut rescued = None;
    for period in [1e-3, rac_sim::RV4F_CYCLE, 5e-4, 2.5e-4] {
        for ctl in [Controller::RaPaper, Controller::PdGravity] {
            let rs: Vec<&RunResult> = res
                .iter()
                .filter(|r| r.spec.period == period && r.spec.controller == ctl)
                .collect();
            if rs.is_empty() {
                continue;
            }
            let v = |f: &dyn Fn(&RunResult) -> f64| {
                mean_spread(&rs.iter().map(|r| f(r)).collect::<Vec<_>>())
            };
            let div = rs.iter().filter(|r| r.summary.diverged_s.is_some()).count();
            writeln!(
                report,
                "| {} | {} | {} | {} | {} | {} | {} |",
                period_name(period),
                ctl.name(),
                v(&|r| r.summary.rms_mm),
                v(&|r| r.summary.max_deg),
                v(&|r| r.summary.saturated_pct),
                v(&|r| r.summary.chatter),
                if div == 0 {
                    "none".to_string()
                } else {
                    format!("{div} of {}", rs.len())
                }
            )?;
            if ctl == Controller::RaPaper
                && period < 1e-3
                && rescued.is_none()
                && rs
                    .iter()
                    .all(|r| r.summary.diverged_s.is_none() && r.summary.saturated_pct < 5.0)
            {
                rescued = Some(period);
            }
        }
    }
    match rescued {
        Some(p) => writeln!(
            report,
            "\nTable 1's gains stop saturating (< 5 % of ticks, no divergence) at a control period of {}.",
            period_name(p)
        )?,
        None => writeln!(
            report,
            "\nNo control period down to 0.25 ms keeps Table 1's gains out of saturation."
        )?,
    }
    // Why: the sampled-loop number of Table 1's gains on this robot.
    if let Some(r) = res
        .iter()
        .find(|r| r.spec.period == 1e-3 && r.spec.controller == Controller::RaPaper)
    {
        let worst = r.rho.iter().copied().fold(0.0, f64::max);
        writeln!(
            report,
            "\nAt the start pose Table 1's gains give ρ = (K_k + β(Δ+η)/Φ)·T/Λ̂_kk = [{}] at T = 1 ms for the axes [x, y, z, rx, ry, rz]; a sampled loop needs ρ well below 2, so stability would need T < {} µs. Table 1's Δ = 1269 with β = 1.2 makes a saturated robust force of 1556 (N or N·m) on every axis, beyond the RV-4F's joint torque limits whenever |s| reaches Φ = 0.9. PD here gets the same budget (K_k + β(Δ+η)/Φ_k).",
            r.rho
                .iter()
                .map(|x| sig(*x, 3))
                .collect::<Vec<_>>()
                .join(", "),
            sig(2.0 / worst * 1e3, 3)
        )?;
    }
    Ok(())
}

fn figures(
    out: &std::path::Path,
    setup: &PaperSetup,
    specs: &[RunSpec],
    records: &[Record],
    seed: u64,
    report: &mut String,
) -> anyhow::Result<()> {
    let pick = |ctl: Controller| {
        specs
            .iter()
            .position(|s| *s == RunSpec::paper_cycle(ctl, 1e-3, seed))
            .ok_or_else(|| anyhow::anyhow!("figure run {ctl:?} missing"))
    };
    let ipd = pick(Controller::PdGravity)?;
    let ira = pick(Controller::RaPaper)?;
    let iph = pick(Controller::RaPhysical)?;
    let ict = pick(Controller::ComputedTorque)?;
    let curves = |f: &dyn Fn(&Record) -> Vec<f64>,
                  who: &[(usize, &'static str, usize)]|
     -> Vec<Series<'static>> {
        who.iter()
            .map(|&(i, name, color)| Series {
                name,
                points: records[i].t.iter().copied().zip(f(&records[i])).collect(),
                color,
            })
            .collect()
    };
    let ctl3 = [
        (ipd, "PD + g", 0),
        (ira, "RA (paper est.)", 1),
        (iph, "RA (physical est.)", 2),
    ];
    let n = setup.truth.nv();
    let eff = setup.efforts();
    let floor = rac_experiment::FLOOR;
    let marker = vec![(T_HIT, "collision")];
    save(
        &out.join("fig2_joint_relative_error"),
        &Chart {
            title: "Fig. 2 - averaged relative joint tracking error (Eq. 29, signed)",
            x_label: "t (s)",
            y_label: "%",
            series: curves(
                &|r| metrics::relative_error_series(&r.q_ref, &r.q, n, floor),
                &ctl3,
            ),
            markers: marker.clone(),
            log: false,
        },
    )?;
    save(
        &out.join("fig3_tool_relative_error"),
        &Chart {
            title: "Fig. 3 - averaged relative tool tracking error (Eq. 30, signed)",
            x_label: "t (s)",
            y_label: "%",
            series: curves(
                &|r| metrics::relative_error_series(&r.x_ref, &r.x, 6, floor),
                &ctl3,
            ),
            markers: marker.clone(),
            log: false,
        },
    )?;
    save(
        &out.join("fig4_normalised_control"),
        &Chart {
            title: "Fig. 4 - normalised average control signals (Eq. 31, |tau|/tau_max)",
            x_label: "t (s)",
            y_label: "%",
            series: curves(&|r| metrics::normalised_control_series(&r.tau, &eff), &ctl3),
            markers: marker.clone(),
            log: false,
        },
    )?;
    let theta_max: Vec<f64> = {
        let sc = setup.scenario(&specs[ira])?;
        match sc.estimator {
            rac_sim::EstimatorChoice::Paper(c) => c
                .upper
                .iter()
                .flat_map(|v| v.iter().copied().collect::<Vec<_>>())
                .collect(),
            _ => vec![1.0; 18],
        }
    };
    save(
        &out.join("fig5_normalised_estimates"),
        &Chart {
            title: "Fig. 5 - normalised average parameter estimates (Eq. 32)",
            x_label: "t (s)",
            y_label: "% of bound",
            series: curves(
                &|r| metrics::normalised_estimates_series(&r.estimates, &theta_max),
                &[(ira, "RA (paper est.)", 1)],
            ),
            markers: marker.clone(),
            log: false,
        },
    )?;
    save(
        &out.join("tool_error_mm"),
        &Chart {
            title: "Tool position error (equal feedback)",
            x_label: "t (s)",
            y_label: "mm",
            series: curves(
                &|r| r.pos_err_mm.clone(),
                &[
                    (ipd, "PD + g", 0),
                    (ira, "RA (paper est.)", 1),
                    (iph, "RA (physical est.)", 2),
                    (ict, "computed torque", 3),
                ],
            ),
            markers: marker.clone(),
            log: false,
        },
    )?;
    let path_series = |i: usize, name: &'static str, color: usize, reference: bool| Series {
        name,
        points: records[i]
            .t
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let x = if reference {
                    &records[i].x_ref
                } else {
                    &records[i].x
                };
                (*t, x[6 * k + 2])
            })
            .collect(),
        color,
    };
    save(
        &out.join("tool_path_z"),
        &Chart {
            title: "Tool height against the reference",
            x_label: "t (s)",
            y_label: "z (m)",
            series: vec![
                path_series(ira, "reference", 5, true),
                path_series(ipd, "PD + g", 0, false),
                path_series(iph, "RA (physical est.)", 2, false),
            ],
            markers: marker.clone(),
            log: false,
        },
    )?;
    save(
        &out.join("contact_force"),
        &Chart {
            title: "Contact force of the second robot",
            x_label: "t (s)",
            y_label: "N",
            series: curves(&|r| r.contact_force.clone(), &ctl3),
            markers: vec![],
            log: false,
        },
    )?;
    for ctl in Controller::ALL {
        let i = pick(ctl)?;
        std::fs::write(
            out.join(format!("series_{}.csv", ctl.key())),
            records[i].to_csv(),
        )?;
    }
    writeln!(
        report,
        "\n## Figures (seed {seed}, suited gains, 1 ms, payload)\n"
    )?;
    for f in [
        "fig2_joint_relative_error",
        "fig3_tool_relative_error",
        "fig4_normalised_control",
        "fig5_normalised_estimates",
        "tool_error_mm",
        "tool_path_z",
        "contact_force",
    ] {
        writeln!(report, "![{f}]({f}.png)")?;
    }
    writeln!(
        report,
        "\nTime series of every controller: `series_<controller>.csv` ({}).",
        Controller::ALL.map(|c| c.key()).join(", ")
    )?;
    Ok(())
}

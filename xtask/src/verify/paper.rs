//! Scenario `paper`: the pick-and-place on the RV-4F with an unknown payload, a perturbed model,
//! sensor noise and the second robot's collision near t = 4 s; PD vs robust adaptive (paper
//! estimator) vs robust adaptive (physical estimator) vs computed torque; three tests with
//! different seeds as in Table 2; the suited and the Table 1 gains; control at 1 ms and 7.1 ms.

use std::fmt::Write as _;

use rac_sim::Perturbation;

use super::common::{Ctl, Preset, RunSpec, Setup, Summary, efforts, run_all, summarise};
use super::metrics;
use super::plot::{Chart, Series, save};
use super::{Args, Check, Outcome};

/// Collision time (s), during the hold that starts at 4 s.
pub const T_HIT: f64 = 4.2;
/// Payload mass (kg).
pub const PAYLOAD: f64 = 2.0;

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or("never".into(), |v| format!("{v:.3}"))
}

/// Runs the scenario.
pub fn run(args: &Args, out: &std::path::Path) -> anyhow::Result<Outcome> {
    let setup = Setup::new()?;
    let seeds: Vec<u64> = if args.quick {
        vec![args.seed]
    } else {
        (0..3).map(|k| args.seed + k).collect()
    };
    let duration = setup.cycle.path.duration();
    let mut specs = Vec::new();
    for &period in &[1e-3, 7.1e-3] {
        for &preset in &[Preset::Suited, Preset::Paper] {
            let ctls: &[Ctl] = if preset == Preset::Suited {
                &[Ctl::Pd, Ctl::RaPaper, Ctl::RaPhysical, Ctl::Ct]
            } else {
                &[Ctl::Pd, Ctl::RaPaper]
            };
            for &ctl in ctls {
                for &seed in &seeds {
                    specs.push(RunSpec {
                        ctl,
                        preset,
                        period,
                        seed,
                        payload: PAYLOAD,
                        perturbation: Perturbation::default(),
                        noise: 1.0,
                        collision: Some((0.01, T_HIT)),
                        duration,
                    });
                }
            }
        }
    }
    let records = run_all(&setup, &specs, "paper")?;
    let eff = efforts(&setup.truth);
    let sums: Vec<Summary> = records
        .iter()
        .map(|r| summarise(r, &eff, Some(T_HIT)))
        .collect();

    let mut report = String::new();
    writeln!(
        report,
        "RV-4F (`models/rv4f.urdf`), tool `tcp`; cycle of {duration} s (pick at {} s, hold from {} s, release at {} s); unknown payload {PAYLOAD} kg; controller model perturbed (mass ±15 %, COM ±1 cm, inertia ±20 %); encoder 2^18 counts/rev, torque noise 0.2 N·m; a second RV-4F hits the gripper at t ≈ {T_HIT} s (1 cm overlap, penalty contact 2e4 N/m). Seeds: {seeds:?}. Eq. 29/30 leave out samples with |reference| < {} (counted).\n",
        setup.cycle.pick,
        setup.cycle.hold_start,
        setup.cycle.release,
        super::common::FLOOR
    )?;
    writeln!(
        report,
        "| period | gains | controller | seed | RMS mm | max mm | max deg | Eq.29 % (left out) | Eq.30 % (left out) | range-norm % | Eq.31 % | peak at collision mm | recovery s | saturated % | s sign changes/s | contact N | diverged |"
    )?;
    writeln!(
        report,
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    )?;
    for (sp, s) in specs.iter().zip(&sums) {
        writeln!(
            report,
            "| {:.1} ms | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} ({}) | {:.3} ({}) | {:.4} | {:.2} | {:.3} | {} | {:.1} | {:.1} | {:.1} | {} |",
            sp.period * 1e3,
            sp.preset.name(),
            sp.ctl.name(),
            sp.seed,
            s.rms_mm,
            s.max_mm,
            s.max_deg,
            s.eq29.0,
            s.eq29.1,
            s.eq30.0,
            s.eq30.1,
            s.range_norm,
            s.eq31,
            s.peak_after_mm,
            fmt_opt(s.recovery),
            s.saturated,
            s.chatter,
            s.contact_n,
            fmt_opt(s.diverged)
        )?;
    }
    // Gates on the suited gains at 1 ms, averaged over the seeds.
    let mean = |ctl: Ctl, period: f64, preset: Preset, f: &dyn Fn(&Summary) -> f64| -> f64 {
        let v: Vec<f64> = specs
            .iter()
            .zip(&sums)
            .filter(|(sp, _)| sp.ctl == ctl && sp.period == period && sp.preset == preset)
            .map(|(_, s)| f(s))
            .collect();
        v.iter().sum::<f64>() / v.len().max(1) as f64
    };
    let mut checks = Vec::new();
    let pd_rms = mean(Ctl::Pd, 1e-3, Preset::Suited, &|s| s.rms_mm);
    for ctl in [Ctl::RaPaper, Ctl::RaPhysical] {
        let ra = mean(ctl, 1e-3, Preset::Suited, &|s| s.rms_mm);
        let mut c = Check::below(
            format!("1 ms suited: {} RMS / PD RMS", ctl.name()),
            ra / pd_rms,
            0.5,
        );
        c.paper = "±4 % vs ±8 % (ratio 0.5)".into();
        checks.push(c);
        let ra30 = mean(ctl, 1e-3, Preset::Suited, &|s| s.eq30.0);
        let pd30 = mean(Ctl::Pd, 1e-3, Preset::Suited, &|s| s.eq30.0);
        let mut c = Check::below(
            format!("1 ms suited: {} Eq.30 / PD Eq.30", ctl.name()),
            ra30 / pd30,
            0.5,
        );
        c.paper = "Fig. 3: ±4 % vs ±8 %".into();
        checks.push(c);
        let rec_ra = mean(ctl, 1e-3, Preset::Suited, &|s| {
            s.recovery.unwrap_or(f64::INFINITY)
        });
        let rec_pd = mean(Ctl::Pd, 1e-3, Preset::Suited, &|s| {
            s.recovery.unwrap_or(f64::INFINITY)
        });
        let mut c = Check::below(
            format!(
                "1 ms suited: {} recovery − PD recovery (s, band {} mm)",
                ctl.name(),
                super::common::RECOVERY_BAND_MM
            ),
            rec_ra - rec_pd,
            0.0,
        );
        if rec_ra.is_finite() && !rec_pd.is_finite() {
            c.measured = f64::NEG_INFINITY;
            c.pass = true;
        }
        c.paper = "faster recovery after the collision".into();
        checks.push(c);
    }
    let diverged_suited = specs
        .iter()
        .zip(&sums)
        .filter(|(sp, s)| sp.preset == Preset::Suited && s.diverged.is_some())
        .count();
    checks.push(Check::below(
        "suited gains: runs diverged",
        diverged_suited as f64,
        0.5,
    ));

    // Findings on Table 1's gains (not gates).
    writeln!(
        report,
        "\n## Table 1's gains on this model (finding, not a gate)\n"
    )?;
    for &period in &[1e-3, 7.1e-3] {
        let sat = mean(Ctl::RaPaper, period, Preset::Paper, &|s| s.saturated);
        let chat = mean(Ctl::RaPaper, period, Preset::Paper, &|s| s.chatter);
        let rms = mean(Ctl::RaPaper, period, Preset::Paper, &|s| s.rms_mm);
        let div: Vec<String> = specs
            .iter()
            .zip(&sums)
            .filter(|(sp, s)| {
                sp.preset == Preset::Paper && sp.period == period && s.diverged.is_some()
            })
            .map(|(sp, s)| {
                format!(
                    "{} seed {} at {:.2} s",
                    sp.ctl.name(),
                    sp.seed,
                    s.diverged.unwrap_or(0.0)
                )
            })
            .collect();
        writeln!(
            report,
            "- {:.1} ms: RA with Table 1 saturates a joint in {sat:.1} % of ticks, s changes sign {chat:.1} times per second, RMS tool error {rms:.3} mm; diverged: {}.",
            period * 1e3,
            if div.is_empty() {
                "none".into()
            } else {
                div.join(", ")
            }
        )?;
    }
    // Would a faster loop rescue Table 1? Sweep the control period (first seed).
    let sweep: Vec<f64> = vec![5e-4, 2.5e-4];
    let sweep_specs: Vec<RunSpec> = sweep
        .iter()
        .map(|&period| RunSpec {
            ctl: Ctl::RaPaper,
            preset: Preset::Paper,
            period,
            seed: seeds[0],
            payload: PAYLOAD,
            perturbation: Perturbation::default(),
            noise: 1.0,
            collision: Some((0.01, T_HIT)),
            duration,
        })
        .collect();
    let sweep_recs = run_all(&setup, &sweep_specs, "table 1")?;
    let mut rescued: Option<f64> = None;
    for (period, r) in sweep.iter().zip(&sweep_recs) {
        let s = summarise(r, &eff, Some(T_HIT));
        writeln!(
            report,
            "- {:.2} ms: saturated {:.1} % of ticks, RMS {:.3} mm, diverged: {}.",
            period * 1e3,
            s.saturated,
            s.rms_mm,
            fmt_opt(s.diverged)
        )?;
        // "Stable" here: bounded, no divergence, saturated less than 5 % of the time.
        if rescued.is_none() && s.diverged.is_none() && s.saturated < 5.0 {
            rescued = Some(*period);
        }
    }
    match rescued {
        Some(p) => writeln!(
            report,
            "\nTable 1's gains stop saturating (< 5 % of ticks, no divergence) at a control period of {:.2} ms.",
            p * 1e3
        )?,
        None => writeln!(
            report,
            "\nNo control period down to {:.2} ms keeps Table 1's gains out of saturation.",
            sweep.last().copied().unwrap_or(0.0) * 1e3
        )?,
    }
    // Why: inside the boundary layer the robust term is a gain β(Δ+η)/Φ per axis; a sampled
    // loop needs (K_k + β(Δ+η)/Φ)·T/Λ_kk well below 2 (DESIGN.md §4).
    {
        let tcp = setup.truth.frame_id("tcp")?;
        let mut d = rac_dynamics::Data::new(&setup.truth);
        let t = rac_dynamics::task_space(
            &setup.truth,
            &mut d,
            tcp,
            &setup.cycle.q0,
            &[0.0; 6],
            &rac_dynamics::TaskSpaceConfig::default(),
        )?;
        let g = rac_control::RobustGains::paper();
        let rac_control::FeedbackGain::Diagonal(k) = g.k else {
            anyhow::bail!("Table 1's K is diagonal")
        };
        let mut worst = f64::INFINITY;
        let mut cells = Vec::new();
        for a in 0..6 {
            let gain = k[a] + g.beta * (g.delta[a] + g.eta) / g.phi[a];
            let lam = t.lambda[(a, a)];
            cells.push(format!("{:.3}", gain * 1e-3 / lam));
            worst = worst.min(2.0 * lam / gain);
        }
        writeln!(
            report,
            "\nAt the start pose, (K_k + β(Δ+η)/Φ)·T/Λ_kk at T = 1 ms is [{}] for the axes [x, y, z, rx, ry, rz]: stability of the sampled loop would need T < {:.1} µs.",
            cells.join(", "),
            worst * 1e6
        )?;
    }
    writeln!(
        report,
        "\nTable 1's Δ = 1269 with β = 1.2 makes a saturated robust force of 1556 (N or N·m) on every axis; on the RV-4F this exceeds the joint torque limits whenever |s| reaches Φ = 0.9, and Φ = 0.9 is a boundary layer of 0.9 m/s (or rad/s) in s: inside it the robust term acts as a gain of 1730 per unit s whatever the task inertia of the axis."
    )?;

    // Figures from the first seed, suited gains, 1 ms.
    let pick = |ctl: Ctl| {
        specs.iter().position(|sp| {
            sp.ctl == ctl && sp.preset == Preset::Suited && sp.period == 1e-3 && sp.seed == seeds[0]
        })
    };
    let (Some(ipd), Some(ira), Some(iph), Some(ict)) = (
        pick(Ctl::Pd),
        pick(Ctl::RaPaper),
        pick(Ctl::RaPhysical),
        pick(Ctl::Ct),
    ) else {
        anyhow::bail!("figure runs missing")
    };
    let curves = |f: &dyn Fn(&rac_sim::Record) -> Vec<f64>,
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
        (ipd, "PD", 0),
        (ira, "RA (paper est.)", 1),
        (iph, "RA (physical est.)", 2),
    ];
    let n = setup.truth.nv();
    let marker = vec![(T_HIT, "collision")];
    save(
        &out.join("fig2_joint_relative_error"),
        &Chart {
            title: "Fig. 2 - averaged relative joint tracking error (Eq. 29, signed)",
            x_label: "t (s)",
            y_label: "%",
            series: curves(
                &|r| metrics::relative_error_series(&r.q_ref, &r.q, n, super::common::FLOOR),
                &ctl3,
            ),
            markers: marker.clone(),
        },
    )?;
    save(
        &out.join("fig3_tool_relative_error"),
        &Chart {
            title: "Fig. 3 - averaged relative tool tracking error (Eq. 30, signed)",
            x_label: "t (s)",
            y_label: "%",
            series: curves(
                &|r| metrics::relative_error_series(&r.x_ref, &r.x, 6, super::common::FLOOR),
                &ctl3,
            ),
            markers: marker.clone(),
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
        },
    )?;
    let theta_max: Vec<f64> = {
        // The paper estimator's upper bounds, read back from its configuration.
        let sc = super::common::scenario(&setup, &specs[ira])?;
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
        },
    )?;
    save(
        &out.join("tool_error_mm"),
        &Chart {
            title: "Tool position error",
            x_label: "t (s)",
            y_label: "mm",
            series: curves(
                &|r| r.pos_err_mm.clone(),
                &[
                    (ipd, "PD", 0),
                    (ira, "RA (paper est.)", 1),
                    (iph, "RA (physical est.)", 2),
                    (ict, "CT", 3),
                ],
            ),
            markers: marker.clone(),
        },
    )?;
    let path_series = |i: usize, name: &'static str, color: usize, reference: bool| Series {
        name,
        points: records[i]
            .t
            .iter()
            .enumerate()
            .map(|(k, t)| {
                (
                    *t,
                    if reference {
                        records[i].x_ref[6 * k + 2]
                    } else {
                        records[i].x[6 * k + 2]
                    },
                )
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
                path_series(ipd, "PD", 0, false),
                path_series(ira, "RA (paper est.)", 1, false),
            ],
            markers: marker.clone(),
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
        },
    )?;
    for (i, name) in [
        (ipd, "pd"),
        (ira, "ra_paper"),
        (iph, "ra_physical"),
        (ict, "ct"),
    ] {
        std::fs::write(out.join(format!("series_{name}.csv")), records[i].to_csv())?;
    }
    writeln!(
        report,
        "\n## Figures (seed {}, suited gains, 1 ms)\n",
        seeds[0]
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
        "\nTime series: `series_pd.csv`, `series_ra_paper.csv`, `series_ra_physical.csv`, `series_ct.csv`."
    )?;
    Ok(Outcome {
        name: "paper",
        checks,
        report,
    })
}

//! Scenario `robustness`: Monte Carlo over parameter error, payload (0–4 kg), sensor noise,
//! collision size and timing; robust adaptive (physical estimator) against PD with the same
//! suited gains, at 1 ms.

use std::fmt::Write as _;

use rac_sim::Perturbation;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::common::{Ctl, Preset, RunSpec, Setup, efforts, run_all, summarise};
use super::{Args, Check, Outcome};

/// Runs the scenario.
pub fn run(args: &Args, _out: &std::path::Path) -> anyhow::Result<Outcome> {
    let setup = Setup::new()?;
    let runs = if args.quick { 16 } else { 200 };
    let mut rng = ChaCha8Rng::seed_from_u64(args.seed ^ 0xB0B);
    let mut specs = Vec::new();
    let duration = 8.0;
    for k in 0..runs {
        let spread: f64 = rng.random_range(0.0..=1.0);
        let p = Perturbation {
            mass: 0.3 * spread,
            com: 0.02 * spread,
            inertia: 0.4 * spread,
        };
        let payload = rng.random_range(0.0..=4.0);
        let noise = rng.random_range(0.5..=2.0);
        let overlap = rng.random_range(0.0..=0.02);
        let t_hit = rng.random_range(3.5..=5.0);
        for ctl in [Ctl::RaPhysical, Ctl::Pd] {
            specs.push(RunSpec {
                ctl,
                preset: Preset::Suited,
                period: 1e-3,
                seed: args.seed + 1000 + k as u64,
                payload,
                perturbation: p,
                noise,
                collision: Some((overlap, t_hit)),
                duration,
            });
        }
    }
    let records = run_all(&setup, &specs, "robustness")?;
    let eff = efforts(&setup.truth);
    let mut bounded = 0;
    let mut better = 0;
    let mut ra_rms = Vec::new();
    let mut pd_rms = Vec::new();
    for k in 0..runs {
        let (ra, pd) = (&records[2 * k], &records[2 * k + 1]);
        let (sr, sp) = (summarise(ra, &eff, None), summarise(pd, &eff, None));
        // Bounded: not diverged and the tool never more than 50 mm off.
        if sr.diverged.is_none() && sr.max_mm < 50.0 {
            bounded += 1;
        }
        if sr.rms_mm < sp.rms_mm {
            better += 1;
        }
        ra_rms.push(sr.rms_mm);
        pd_rms.push(sp.rms_mm);
    }
    let pct = |v: &mut Vec<f64>, p: f64| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[((v.len() - 1) as f64 * p).round() as usize]
    };
    let mut report = String::new();
    writeln!(
        report,
        "{runs} draws (seeded): parameter error up to mass ±30 %, COM ±2 cm, inertia ±40 %; payload 0–4 kg; noise ×0.5–2; collision overlap 0–2 cm at 3.5–5 s; {duration} s of the cycle at 1 ms.\n"
    )?;
    writeln!(
        report,
        "| controller | RMS p10 mm | median mm | p90 mm | max mm |\n|---|---|---|---|---|"
    )?;
    for (name, v) in [("RA (physical est.)", &mut ra_rms), ("PD", &mut pd_rms)] {
        writeln!(
            report,
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} |",
            pct(v, 0.1),
            pct(v, 0.5),
            pct(v, 0.9),
            pct(v, 1.0)
        )?;
    }
    let fb = bounded as f64 / runs as f64;
    let fw = better as f64 / runs as f64;
    writeln!(
        report,
        "\nRA bounded in {bounded}/{runs} runs; RA's RMS below PD's in {better}/{runs}."
    )?;
    let mut c1 = Check::below(
        "share of runs where RA is not bounded",
        1.0 - fb,
        0.01 + 1e-12,
    );
    c1.paper = "stable regardless of uncertainty".into();
    let mut c2 = Check::below(
        "share of runs where RA does not beat PD",
        1.0 - fw,
        0.1 + 1e-12,
    );
    c2.paper = "RA better than PD".into();
    Ok(Outcome {
        name: "robustness",
        checks: vec![c1, c2],
        report,
    })
}

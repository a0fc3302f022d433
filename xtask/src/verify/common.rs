//! What the closed-loop scenarios share: parallel runs with a progress bar, number
//! formatting for people, means and spreads over seeds.

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use rac_experiment::{PaperSetup, Record, RunResult, RunSpec};
use rayon::prelude::*;

/// The progress bars of the scenarios that run side by side, drawn together.
fn bars() -> &'static MultiProgress {
    static BARS: std::sync::OnceLock<MultiProgress> = std::sync::OnceLock::new();
    BARS.get_or_init(MultiProgress::new)
}

/// Prints with `f` above the running scenarios' progress bars (which are redrawn after).
pub fn above_bars(f: impl FnOnce()) {
    bars().suspend(f);
}

/// A progress bar of `runs` runs among the scenarios' bars.
fn new_bar(label: &str, runs: usize) -> ProgressBar {
    let bar = bars().add(ProgressBar::new(runs as u64));
    bar.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} runs ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(label.to_string());
    bar
}

/// Maps `f` over `specs` on the worker pool with a progress bar; keeps the order.
fn par_with_bar<T: Send>(
    specs: &[RunSpec],
    label: &str,
    f: impl Fn(&RunSpec) -> Result<T, rac_experiment::Error> + Sync,
) -> anyhow::Result<Vec<T>> {
    let bar = new_bar(label, specs.len());
    // One run a job: rayon otherwise hands each worker a few long chunks of runs, and a
    // worker whose chunk ends first has nothing left to take while the other works through
    // its own (the full robustness study ran on one core for its last 17 s of 75).
    let out: Vec<anyhow::Result<T>> = specs
        .par_iter()
        .with_max_len(1)
        .map(|spec| {
            let r = f(spec).map_err(anyhow::Error::from);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    bars().remove(&bar);
    out.into_iter().collect()
}

/// The bundled RV-4F's setup, built once per process and shared by the scenarios, with the
/// results of the runs made on it so far.
///
/// Scenarios that run the same spec share its result: the period sweep's suited design at 1
/// and 7.1 ms is the paper ablation's 2 kg rows (36 runs of 12 s in the full run). A run
/// depends on nothing but its spec and the setup, so the shared result is the one the
/// scenario would have computed; two scenarios that reach a spec at the same time both run
/// it and get the same numbers.
pub struct Shared {
    /// The setup every run uses.
    pub setup: PaperSetup,
    /// Results by spec (its JSON).
    done: std::sync::Mutex<std::collections::HashMap<String, RunResult>>,
}

/// The process's [`Shared`] setup (built on first use).
pub fn rv4f() -> anyhow::Result<&'static Shared> {
    static SHARED: std::sync::OnceLock<Shared> = std::sync::OnceLock::new();
    if let Some(s) = SHARED.get() {
        return Ok(s);
    }
    let built = Shared {
        setup: PaperSetup::rv4f()?,
        done: Default::default(),
    };
    Ok(SHARED.get_or_init(|| built))
}

impl Shared {
    fn key(spec: &RunSpec) -> Option<String> {
        serde_json::to_string(spec).ok()
    }

    fn known(&self, key: &Option<String>) -> Option<RunResult> {
        let key = key.as_ref()?;
        self.done.lock().ok()?.get(key).cloned()
    }

    fn remember(&self, key: Option<String>, result: &RunResult) {
        if let (Some(key), Ok(mut done)) = (key, self.done.lock()) {
            done.entry(key).or_insert_with(|| result.clone());
        }
    }

    /// `spec`'s result: the one already computed, or a new run.
    fn run(&self, spec: &RunSpec) -> Result<RunResult, rac_experiment::Error> {
        let key = Self::key(spec);
        if let Some(r) = self.known(&key) {
            return Ok(r);
        }
        let r = self.setup.run(spec)?;
        self.remember(key, &r);
        Ok(r)
    }
}

/// Runs every spec with its record, the specs that differ only in their payload as one
/// group: the part
/// of the cycle before the pick, where nothing depends on the payload, is simulated once
/// and the group's runs continue from there in parallel
/// (`PaperSetup::payload_simulations`, bit for bit their runs from the start). The same
/// results and records as each spec run alone (`PaperSetup::run_with_record`), in `specs`'
/// order; each result is remembered for the other scenarios.
pub fn run_all_sharing_the_pick(
    shared: &Shared,
    specs: &[RunSpec],
    label: &str,
) -> anyhow::Result<Vec<(RunResult, Record)>> {
    // Groups by the spec without its payload, in the order of their first spec.
    let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
    for (i, spec) in specs.iter().enumerate() {
        let key = serde_json::to_string(&RunSpec {
            payload: 0.0,
            ..spec.clone()
        })?;
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, members)) => members.push(i),
            None => groups.push((key, vec![i])),
        }
    }
    let bar = new_bar(label, specs.len());
    let grouped: Vec<anyhow::Result<Vec<(usize, RunResult, Record)>>> = groups
        .par_iter()
        .with_max_len(1) // one group a job (see `par_with_bar`)
        .map(|(_, members)| {
            let payloads: Vec<f64> = members.iter().map(|&i| specs[i].payload).collect();
            let sims = shared
                .setup
                .payload_simulations(&specs[members[0]], &payloads)?;
            members
                .iter()
                .copied()
                .zip(sims)
                .collect::<Vec<_>>()
                .into_par_iter()
                .with_max_len(1)
                .map(|(i, (spec, mut sim))| {
                    while !sim.is_done() {
                        sim.step()?;
                    }
                    let rec = sim.finish();
                    let r = shared.setup.result(&spec, &rec)?;
                    shared.remember(Shared::key(&spec), &r);
                    bar.inc(1);
                    Ok((i, r, rec))
                })
                .collect()
        })
        .collect();
    bar.finish_and_clear();
    bars().remove(&bar);
    let mut out: Vec<Option<(RunResult, Record)>> = specs.iter().map(|_| None).collect();
    for group in grouped {
        for (i, r, rec) in group? {
            out[i] = Some((r, rec));
        }
    }
    out.into_iter()
        .map(|x| x.ok_or_else(|| anyhow::anyhow!("a run of the group is missing")))
        .collect()
}

/// Every spec's result (records dropped as soon as summarised; a spec another scenario ran
/// already is not run again).
pub fn results_of(
    shared: &Shared,
    specs: &[RunSpec],
    label: &str,
) -> anyhow::Result<Vec<RunResult>> {
    par_with_bar(specs, label, |s| shared.run(s))
}

/// `x` with `digits` significant digits, plain notation where it reads well (`0.2635`,
/// `12.94`, `1556`), scientific only for very large or small magnitudes.
pub fn sig(x: f64, digits: usize) -> String {
    if !x.is_finite() {
        return if x.is_nan() {
            "n/a".into()
        } else if x > 0.0 {
            "∞".into()
        } else {
            "−∞".into()
        };
    }
    if x == 0.0 {
        return "0".into();
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{:.*e}", digits.saturating_sub(1), x);
    }
    let decimals = (digits as i32 - 1 - mag).max(0) as usize;
    format!("{x:.decimals$}")
}

/// `Some(x)` as [`sig`] with 4 digits, `None` as `never`.
pub fn opt(x: Option<f64>, none: &str) -> String {
    x.map_or(none.into(), |v| sig(v, 4))
}

/// Mean of the values.
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// `mean (min–max)` over seeds, 4 significant digits, or the single value.
pub fn mean_spread(v: &[f64]) -> String {
    if v.len() <= 1 {
        return v.first().map_or("n/a".into(), |x| sig(*x, 4));
    }
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    format!("{} ({}–{})", sig(mean(v), 4), sig(lo, 3), sig(hi, 3))
}

/// The `p`-quantile (nearest rank) of `v`.
pub fn quantile(v: &[f64], p: f64) -> f64 {
    let mut s: Vec<f64> = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    if s.is_empty() {
        return f64::NAN;
    }
    s[((s.len() - 1) as f64 * p).round() as usize]
}

#[cfg(test)]
mod tests {
    use rac_experiment::Controller;

    use super::*;

    #[test]
    fn significant_digits_read_as_people_write_them() {
        assert_eq!(sig(0.27836, 4), "0.2784");
        assert_eq!(sig(12.9437, 4), "12.94");
        assert_eq!(sig(1556.2, 4), "1556");
        assert_eq!(sig(-0.0012345, 3), "-0.00123");
        assert_eq!(sig(3.2e-9, 3), "3.20e-9");
        assert_eq!(sig(f64::INFINITY, 3), "∞");
        assert_eq!(mean_spread(&[1.0, 2.0, 3.0]), "2.000 (1.00–3.00)");
        assert_eq!(quantile(&[3.0, 1.0, 2.0], 0.5), 2.0);
    }

    fn short(seed: u64) -> RunSpec {
        RunSpec {
            duration: 0.2,
            ..RunSpec::paper_cycle(Controller::RaPhysical, 1e-3, seed)
        }
    }

    #[test]
    fn a_shared_result_is_the_run_it_stands_for_and_only_that_one() -> anyhow::Result<()> {
        let shared = rv4f()?;
        let (a, b) = (short(7), short(8));
        assert_eq!(shared.known(&Shared::key(&a)), None);
        let first = results_of(shared, std::slice::from_ref(&a), "test")?;
        // Remembered, and what a fresh run of the spec gives.
        assert_eq!(shared.known(&Shared::key(&a)), Some(first[0].clone()));
        assert_eq!(first[0], shared.setup.run(&a)?);
        let again = results_of(shared, std::slice::from_ref(&a), "test")?;
        assert_eq!(again, first);
        // Another seed is another run.
        assert_eq!(shared.known(&Shared::key(&b)), None);
        let other = results_of(shared, &[b], "test")?;
        assert_ne!(other[0], first[0]);
        // A run with its record is remembered too, with the same result.
        let c = short(9);
        let mut with_record = run_all_sharing_the_pick(shared, std::slice::from_ref(&c), "test")?;
        let (r, _) = with_record.remove(0);
        assert_eq!(shared.known(&Shared::key(&c)), Some(r));
        Ok(())
    }

    #[test]
    fn runs_sharing_the_pick_are_the_runs_alone_in_order() -> anyhow::Result<()> {
        let shared = rv4f()?;
        let past_pick = |controller, seed, payload| RunSpec {
            duration: shared.setup.cycle.pick + 0.3,
            payload,
            ..RunSpec::paper_cycle(controller, 1e-3, seed)
        };
        // Two groups interleaved, one of them of three payloads, and a spec alone.
        let specs = [
            past_pick(Controller::RaPhysical, 21, 2.0),
            past_pick(Controller::PdGravity, 21, 2.0),
            past_pick(Controller::RaPhysical, 21, 0.0),
            past_pick(Controller::PdGravity, 21, 0.0),
            past_pick(Controller::RaPhysical, 21, 1.0),
            past_pick(Controller::RaPhysical, 22, 2.0),
        ];
        let shared_runs = run_all_sharing_the_pick(shared, &specs, "test")?;
        assert_eq!(shared_runs.len(), specs.len());
        for (spec, (r, rec)) in specs.iter().zip(&shared_runs) {
            let (alone, alone_rec) = shared.setup.run_with_record(spec)?;
            assert_eq!(r, &alone, "{spec:?}");
            assert!(rec.same_bits(&alone_rec), "{spec:?}: record");
            assert_eq!(shared.known(&Shared::key(spec)).as_ref(), Some(r));
        }
        assert_ne!(shared_runs[0].0.summary, shared_runs[2].0.summary);
        Ok(())
    }
}

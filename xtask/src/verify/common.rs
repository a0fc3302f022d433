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

/// Maps `f` over `specs` on the worker pool with a progress bar; keeps the order.
fn par_with_bar<T: Send>(
    specs: &[RunSpec],
    label: &str,
    f: impl Fn(&RunSpec) -> Result<T, rac_experiment::Error> + Sync,
) -> anyhow::Result<Vec<T>> {
    let bar = bars().add(ProgressBar::new(specs.len() as u64));
    bar.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} runs ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(label.to_string());
    let out: Vec<anyhow::Result<T>> = specs
        .par_iter()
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

/// Runs every spec with its record.
pub fn run_all(
    setup: &PaperSetup,
    specs: &[RunSpec],
    label: &str,
) -> anyhow::Result<Vec<(RunResult, Record)>> {
    par_with_bar(specs, label, |s| setup.run_with_record(s))
}

/// Runs every spec, keeping only the results (records dropped as soon as summarised).
pub fn results_of(
    setup: &PaperSetup,
    specs: &[RunSpec],
    label: &str,
) -> anyhow::Result<Vec<RunResult>> {
    par_with_bar(specs, label, |s| setup.run(s))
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
}

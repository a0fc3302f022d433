//! The figures of one run, computed from its record: the paper's metrics (Eqs. 29–31), the
//! tool error in mm and degrees, the collision peak and recovery, saturation and chatter.

use rac_sim::Record;
use serde::{Deserialize, Serialize};

use crate::metrics;

/// Band for the recovery time (mm), stated a priori: what a pick-and-place of soft parts
/// tolerates (twice the RV-4F's 0.02 mm repeatability would be too tight for a model with
/// estimated parameters).
pub const RECOVERY_BAND_MM: f64 = 1.0;

/// Floor below which Eq. 29/30 leave a sample out: 0.05 rad for joints, 0.05 (m or rad) for
/// tool pose components.
pub const FLOOR: f64 = 0.05;

/// The frequency above which torque power counts as high-frequency (Hz): well above the
/// cycle's content (< 5 Hz) and the loop bandwidth at 1 ms (≈ 40 Hz), below the 167 Hz
/// limit cycle of a chattering robust term.
pub const HF_CUTOFF_HZ: f64 = 50.0;

/// The collision window starts this long before the hit (s): the other robot's approach.
pub const WINDOW_BEFORE: f64 = 0.6;

/// The figures of one run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// RMS tool position error (mm).
    pub rms_mm: f64,
    /// Max tool position error (mm).
    pub max_mm: f64,
    /// RMS tool orientation error (deg).
    pub rms_deg: f64,
    /// Max tool orientation error (deg).
    pub max_deg: f64,
    /// Eq. 29 (%), `None` when every sample was below the floor.
    pub eq29: Option<f64>,
    /// Samples Eq. 29 left out.
    pub eq29_left_out: usize,
    /// Eq. 30 (%).
    pub eq30: Option<f64>,
    /// Samples Eq. 30 left out.
    pub eq30_left_out: usize,
    /// Range-normalised tool error (%).
    pub range_norm: f64,
    /// Eq. 31 (%).
    pub eq31: f64,
    /// Peak tool error in the collision window (mm); 0 without a collision.
    pub peak_after_mm: f64,
    /// RMS tool error (mm) over the ticks without contact: how well the law tracks when no
    /// one pushes the tool (the recovery after a contact included). Without contacts it is
    /// `rms_mm`. (During a contact the tool deflects by force over the loop's stiffness,
    /// which the equal-feedback budget fixes for every controller.)
    #[serde(default)]
    pub rms_free_mm: f64,
    /// Time from the start of the collision window until the error is back inside
    /// [`RECOVERY_BAND_MM`] for good (s); `Some(0)`: never left; `None`: never came back.
    pub recovery_s: Option<f64>,
    /// Share of ticks with a saturated joint torque (%).
    pub saturated_pct: f64,
    /// Sign changes of s per second, averaged over the axes (chatter indicator).
    pub chatter: f64,
    /// Sign changes of s per second per axis `[x, y, z, rx, ry, rz]`.
    pub chatter_axes: [f64; 6],
    /// Sign changes of the robust term per second, averaged over the axes.
    pub robust_chatter: f64,
    /// Share of the joint torques' variance above [`HF_CUTOFF_HZ`] (real FFT), in [0, 1].
    pub hf_torque_ratio: f64,
    /// Total variation of the joint torques per second, summed over the joints (N·m/s).
    pub torque_tv: f64,
    /// Peak contact force (N).
    pub contact_n: f64,
    /// Ticks recorded.
    pub ticks: usize,
    /// Controller errors (bad input answered with the safe torque).
    pub controller_errors: usize,
    /// Time the run was stopped as diverged (s).
    pub diverged_s: Option<f64>,
}

/// Summarises a record; `efforts` are the joint effort limits (Eq. 31), `t_hit` the
/// collision time, if any.
pub fn summarise(rec: &Record, efforts: &[f64], t_hit: Option<f64>) -> Summary {
    let n = rec.nv;
    let q_ref = &rec.q_ref[..rec.q.len().min(rec.q_ref.len())];
    let x_ref = &rec.x_ref[..rec.x.len().min(rec.x_ref.len())];
    let (eq29, eq29_left_out) = metrics::relative_error(q_ref, &rec.q, n, FLOOR);
    let (eq30, eq30_left_out) = metrics::relative_error(x_ref, &rec.x, 6, FLOOR);
    let duration = rec.t.last().copied().unwrap_or(1.0);
    let dt = if rec.t.len() >= 2 {
        rec.t[1] - rec.t[0]
    } else {
        duration
    };
    let axes = metrics::sign_changes_per_axis(&rec.s, 6, duration);
    let robust = metrics::sign_changes_per_axis(&rec.robust_force, 6, duration);
    let mut s = Summary {
        chatter_axes: std::array::from_fn(|k| axes.get(k).copied().unwrap_or(0.0)),
        robust_chatter: robust.iter().sum::<f64>() / 6.0,
        hf_torque_ratio: metrics::high_frequency_ratio(&rec.tau, n, dt, HF_CUTOFF_HZ),
        torque_tv: metrics::total_variation_per_second(&rec.tau, n, duration),
        rms_mm: metrics::rms(&rec.pos_err_mm),
        rms_free_mm: metrics::rms(
            &rec.pos_err_mm
                .iter()
                .zip(&rec.contact_force)
                .filter(|(_, f)| **f <= 0.0)
                .map(|(e, _)| *e)
                .collect::<Vec<f64>>(),
        ),
        max_mm: metrics::max(&rec.pos_err_mm),
        rms_deg: metrics::rms(&rec.rot_err_deg),
        max_deg: metrics::max(&rec.rot_err_deg),
        eq29: eq29.is_finite().then_some(eq29),
        eq29_left_out,
        eq30: eq30.is_finite().then_some(eq30),
        eq30_left_out,
        range_norm: metrics::range_normalised_error(x_ref, &rec.x, 6),
        eq31: metrics::normalised_control(&rec.tau, efforts),
        saturated_pct: 100.0 * rec.torque_saturated.iter().filter(|m| **m != 0).count() as f64
            / rec.len().max(1) as f64,
        chatter: metrics::sign_changes_per_second(&rec.s, 6, rec.t.last().copied().unwrap_or(1.0)),
        contact_n: metrics::max(&rec.contact_force),
        ticks: rec.len(),
        controller_errors: rec.controller_errors,
        diverged_s: rec.diverged.as_ref().map(|(t, _)| *t),
        ..Default::default()
    };
    if let Some(th) = t_hit {
        let window: Vec<f64> = rec
            .t
            .iter()
            .zip(&rec.pos_err_mm)
            .filter(|(t, _)| **t >= th - WINDOW_BEFORE && **t <= th + 1.5)
            .map(|(_, e)| *e)
            .collect();
        s.peak_after_mm = metrics::max(&window);
        let (tw, ew): (Vec<f64>, Vec<f64>) = rec
            .t
            .iter()
            .zip(&rec.pos_err_mm)
            .filter(|(t, _)| **t >= th - WINDOW_BEFORE && **t <= th + 2.5)
            .map(|(t, e)| (*t, *e))
            .unzip();
        s.recovery_s = metrics::recovery_time(&tw, &ew, th - WINDOW_BEFORE, RECOVERY_BAND_MM);
    }
    s
}

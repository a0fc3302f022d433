//! The fault suite of `cargo xtask verify`'s `faults` scenario: each fault injected into the
//! paper cycle, and a fault run scored against the same run without the fault.

use rac_sim::{Fault, Record, Simulation};
use serde::{Deserialize, Serialize};

use crate::robot::PaperSetup;
use crate::spec::{Collision, RunSpec, T_HIT};

/// How long after a fault ends the tool must be back within [`RECOVERY_MARGIN_MM`] of the
/// healthy run (s), stated before measuring.
pub const RECOVERY_LIMIT_S: f64 = 1.0;
/// The margin over the healthy run's tool error that counts as recovered (mm).
pub const RECOVERY_MARGIN_MM: f64 = 1.0;
/// When the faults strike (s): during the lift, with the payload in the gripper.
pub const FAULT_AT: f64 = 3.0;
/// How long a fault run lasts (s): past the collision at 4.2 s and its retreat.
pub const FAULT_RUN_S: f64 = 8.0;

/// One case of the suite.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultCase {
    /// Name for reports.
    pub name: String,
    /// The faults injected.
    pub faults: Vec<Fault>,
    /// The collision, when the case changes it (a harder hit).
    pub collision: Option<Collision>,
    /// When the fault's effect ends (s): recovery is measured from here.
    pub end: f64,
}

impl FaultCase {
    /// The spec of this case for `base` (the healthy run).
    pub fn spec(&self, base: &RunSpec) -> RunSpec {
        RunSpec {
            faults: self.faults.clone(),
            collision: self.collision.or(base.collision),
            ..base.clone()
        }
    }
}

/// The suite for control period `period` (s): an encoder glitch (4096 wrong counts on J2
/// for 5 ticks), a 20 ms sensor dropout, a torque-sensor spike (3× J2's effort limit) and a
/// NaN, ±20 % tick jitter from 2 to 6 s, a missed tick, the payload falling off, and a
/// collision twice as hard (2 cm overlap instead of 1 cm).
pub fn suite(period: f64) -> Vec<FaultCase> {
    let at = FAULT_AT;
    let one = |name: &str, f: Fault| FaultCase {
        name: name.into(),
        end: f.end(period),
        faults: vec![f],
        collision: None,
    };
    let dropout_ticks = ((0.02 / period).round() as usize).max(1);
    vec![
        one(
            "encoder glitch",
            Fault::EncoderGlitch {
                at,
                ticks: 5,
                joint: 1,
                counts: 4096.0,
            },
        ),
        one(
            "sensor dropout (20 ms)",
            Fault::Dropout {
                at,
                ticks: dropout_ticks,
            },
        ),
        one(
            "torque-sensor spike",
            Fault::TorqueSpike {
                at,
                joint: 1,
                value: 3.0 * 244.0,
            },
        ),
        one("torque-sensor NaN", Fault::TorqueNan { at, joint: 2 }),
        one(
            "tick jitter ±20 %",
            Fault::Jitter {
                from: 2.0,
                to: 6.0,
                fraction: 0.2,
            },
        ),
        one("missed tick", Fault::MissedTick { at }),
        one("payload drop", Fault::PayloadDrop { at }),
        FaultCase {
            name: "collision twice as hard".into(),
            faults: vec![],
            collision: Some(Collision {
                overlap: 0.02,
                t_hit: T_HIT,
            }),
            end: T_HIT + 0.75,
        },
    ]
}

/// The healthy run of `base` and the run of every case of `cases` on it (`case.spec(base)`),
/// as simulations to be stepped to their ends, which give bit for bit the records of
/// running each spec from the start. A case that differs from `base` in its faults only
/// starts as a fork of the healthy run at the first tick one of its faults reaches
/// ([`Simulation::fork_with_faults`]): the ticks before it, which are the healthy run's, are
/// simulated once for all such cases (with the suite's faults at 2 and 3 s of an 8 s run,
/// 28 % of the suite's simulated time). A case with its own collision starts from tick
/// zero. The healthy simulation is returned stepped as far as the last fork; the cases'
/// come in `cases`' order. Nothing here runs in parallel: the caller steps them as it likes.
pub fn suite_simulations(
    setup: &PaperSetup,
    base: &RunSpec,
    cases: &[FaultCase],
) -> Result<(Simulation, Vec<Simulation>), crate::Error> {
    let healthy = setup.scenario(base)?;
    let period = healthy.control_period;
    let mut sim = Simulation::new(&healthy)?;
    let mut order: Vec<usize> = (0..cases.len()).collect();
    // Forks in the order of their first faults, the healthy run stepped forward between.
    let first = |c: &FaultCase| {
        c.faults
            .iter()
            .map(|f| f.start())
            .fold(f64::INFINITY, f64::min)
    };
    order.sort_by(|&a, &b| first(&cases[a]).total_cmp(&first(&cases[b])));
    let mut out: Vec<Option<Simulation>> = (0..cases.len()).map(|_| None).collect();
    for i in order {
        let case = &cases[i];
        if case.collision.is_some() || case.faults.is_empty() {
            out[i] = Some(Simulation::new(&setup.scenario(&case.spec(base))?)?);
            continue;
        }
        while !sim.is_done() && !case.faults.iter().any(|f| f.reached(sim.tick(), period)) {
            sim.step()?;
        }
        out[i] = Some(sim.fork_with_faults(&case.faults)?);
    }
    let forks = out.into_iter().flatten().collect();
    Ok((sim, forks))
}

/// How a run survived a fault.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultOutcome {
    /// Every applied torque finite (no NaN ever reached the plant).
    pub torque_finite: bool,
    /// Every estimate finite.
    pub estimates_finite: bool,
    /// The run was stopped as diverged.
    pub diverged: bool,
    /// Time from the fault's end until the tool error stays within
    /// [`RECOVERY_MARGIN_MM`] of the healthy run's for the rest of the run (s); `None`:
    /// it never does.
    pub recovery_s: Option<f64>,
    /// Largest excess of the tool error over the healthy run's (mm).
    pub peak_excess_mm: f64,
    /// All of the above within limits: finite, bounded, recovered within
    /// [`RECOVERY_LIMIT_S`].
    pub survived: bool,
}

/// Scores a fault run against the healthy run of the same spec.
pub fn score(healthy: &Record, faulty: &Record, end: f64) -> FaultOutcome {
    let torque_finite = faulty.tau.iter().all(|x| x.is_finite());
    let estimates_finite = faulty.estimates.iter().all(|x| x.is_finite());
    let diverged = faulty.diverged.is_some();
    let rows = healthy.len().min(faulty.len());
    let mut last_out: Option<f64> = None;
    let mut peak: f64 = 0.0;
    for k in 0..rows {
        let excess = faulty.pos_err_mm[k] - healthy.pos_err_mm[k];
        peak = peak.max(excess);
        if faulty.t[k] >= end - 1e-12 && excess > RECOVERY_MARGIN_MM {
            last_out = Some(faulty.t[k]);
        }
    }
    let recovery_s = if diverged || rows < healthy.len() {
        None
    } else {
        match last_out {
            None => Some(0.0),
            Some(t) if faulty.t.last().is_some_and(|e| t < *e) => Some(t - end),
            Some(_) => None,
        }
    };
    let survived = torque_finite
        && estimates_finite
        && !diverged
        && recovery_s.is_some_and(|r| r <= RECOVERY_LIMIT_S);
    FaultOutcome {
        torque_finite,
        estimates_finite,
        diverged,
        recovery_s,
        peak_excess_mm: peak,
        survived,
    }
}

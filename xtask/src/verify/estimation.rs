//! Scenario `estimation`: the RV-4F follows a finite-Fourier-series exciting trajectory under a
//! joint-space computed-torque controller (nominal model) with a 2 kg payload it is not told
//! about; the physical estimators (payload only, and all 60 parameters) run on the measured,
//! noisy signals. Reported: parameter convergence and the RAE of the torque prediction per
//! joint per test (Table 2's layout).

use std::fmt::Write as _;

use nalgebra::DVector;
use rac_dynamics::{Data, rnea};
use rac_estimation::{
    PhysicalEstimator, PhysicalEstimatorConfig, PhysicalMode, relative_absolute_error,
};
use rac_sim::{
    FourierTrajectory, Perturbation, Plant, PlantConfig, SensorConfig, Sensors, perturbed,
};

use super::common::{Setup, payload};
use super::plot::{Chart, Series, save};
use super::{Args, Check, Outcome};

struct Test {
    rae_payload: Vec<f64>,
    rae_full: Vec<f64>,
    mass: Vec<(f64, f64)>,
    mass_end: f64,
    mass_drift: f64,
    com_err: f64,
}

fn one(setup: &Setup, seed: u64, duration: f64) -> anyhow::Result<Test> {
    let truth = &setup.truth;
    let tcp = truth.frame_id("tcp")?;
    let pl = payload(2.0);
    let loaded = truth.clone().with_payload(tcp, &pl)?;
    let nominal = perturbed(
        truth,
        &Perturbation {
            mass: 0.05,
            com: 0.003,
            inertia: 0.05,
        },
        seed,
    )?;
    let dt = 1e-3;
    let mut plant = Plant::new(truth, &loaded, &setup.cycle.q0, PlantConfig::default())?;
    plant.set_carrying(true);
    let substeps = 2;
    let mut sensors = Sensors::new(6, SensorConfig::default(), seed);
    let speed: Vec<f64> = truth
        .joints()
        .iter()
        .map(|j| 0.5 * j.limits.velocity.min(8.0))
        .collect();
    let range = [1.0, 0.5, 0.5, 1.0, 0.7, 1.5];
    let traj = FourierTrajectory::exciting(&setup.cycle.q0, &range, &speed, 8.0, 4);
    let base = PhysicalEstimatorConfig {
        dt,
        cutoff_hz: 20.0,
        alpha: 0.05,
        forgetting: 0.0,
        gamma0: 1e3,
        rho_max: 1e6,
        excitation_window: 2.0,
        mode: PhysicalMode::Payload {
            frame: tcp,
            mass_max: 4.0,
            com_max: 0.2,
        },
        friction: true,
        velocity_filter_hz: Some(100.0),
    };
    // The payload estimator is given the robot's own model (only the payload is unknown);
    // the full estimator starts from the perturbed one.
    let mut est_p = PhysicalEstimator::new(truth, &base)?;
    let mut est_f = PhysicalEstimator::new(
        &nominal,
        &PhysicalEstimatorConfig {
            mode: PhysicalMode::Full { spread: 1.0 },
            alpha: 0.0,
            gamma0: 100.0,
            ..base
        },
    )?;
    let mut d = Data::new(&nominal);
    let (mut q, mut v, mut a) = (vec![0.0; 6], vec![0.0; 6], vec![0.0; 6]);
    let (kp, kd) = (400.0, 40.0);
    let ticks = (duration / dt) as usize;
    let (mut pred_p, mut pred_f) = (DVector::zeros(6), DVector::zeros(6));
    let mut series: Vec<[Vec<f64>; 3]> = (0..6)
        .map(|_| [Vec::new(), Vec::new(), Vec::new()])
        .collect();
    let mut mass = Vec::new();
    for k in 0..ticks {
        let t = k as f64 * dt;
        traj.sample(t, &mut q, &mut v, &mut a);
        sensors.sample_motion(plant.q.as_slice(), plant.v.as_slice(), dt);
        // Computed torque on the nominal model: τ = rnea(q_d, v_d, a_d + Kp e + Kd ė).
        let acc: Vec<f64> = (0..6)
            .map(|i| a[i] + kp * (q[i] - sensors.q[i]) + kd * (v[i] - sensors.v[i]))
            .collect();
        let mut tau = rnea(&nominal, &mut d, &sensors.q, &sensors.v, &acc)?.clone();
        for (i, j) in truth.joints().iter().enumerate() {
            tau[i] = tau[i].clamp(-j.limits.effort, j.limits.effort);
        }
        sensors.sample_torque(tau.as_slice());
        est_p.update(&sensors.q, &sensors.v, &sensors.tau)?;
        est_f.update(&sensors.q, &sensors.v, &sensors.tau)?;
        est_p.predicted_torque(&mut pred_p);
        est_f.predicted_torque(&mut pred_f);
        if t > duration / 2.0 {
            for i in 0..6 {
                series[i][0].push(est_p.filtered_torque()[i]);
                series[i][1].push(pred_p[i]);
                series[i][2].push(pred_f[i]);
            }
        }
        if k % 20 == 0 {
            mass.push((t, est_p.payload().map_or(0.0, |p| p.mass)));
        }
        for _ in 0..substeps {
            plant.step(&tau, &mut |_, _, _, _, _| {})?;
        }
    }
    let rae = |col: usize| -> Vec<f64> {
        (0..6)
            .map(|i| relative_absolute_error(&series[i][col], &series[i][0]).unwrap_or(f64::NAN))
            .collect()
    };
    let p = est_p
        .payload()
        .ok_or_else(|| anyhow::anyhow!("payload mode"))?;
    let at = |frac: f64| {
        mass.iter()
            .find(|(t, _)| *t >= frac * duration)
            .map_or(0.0, |(_, m)| *m)
    };
    Ok(Test {
        rae_payload: rae(1),
        rae_full: rae(2),
        mass_end: p.mass,
        mass_drift: (p.mass - at(0.8)).abs(),
        com_err: (p.com - pl.com).norm(),
        mass,
    })
}

/// Runs the scenario.
pub fn run(args: &Args, out: &std::path::Path) -> anyhow::Result<Outcome> {
    let setup = Setup::new()?;
    let duration = if args.quick { 16.0 } else { 32.0 };
    let seeds: Vec<u64> = (0..3).map(|k| args.seed + k).collect();
    use rayon::prelude::*;
    let tests: Vec<anyhow::Result<Test>> = seeds
        .par_iter()
        .map(|&s| one(&setup, s, duration))
        .collect();
    let tests: Vec<Test> = tests.into_iter().collect::<anyhow::Result<_>>()?;
    let mut report = String::new();
    writeln!(
        report,
        "Exciting trajectory: 4-harmonic Fourier series, period 8 s, speeds up to half the joint limits, {duration} s per test; joint computed torque (Kp 400, Kd 40) on a nominal model with 5 % parameter error; payload 2 kg unknown. The payload estimator knows the robot (only the payload is unknown); the full estimator starts from the perturbed model; sensors as in `paper`. RAE (Eq. 33 corrected) of the predicted joint torque against the filtered measured torque over the second half of each test.\n"
    )?;
    for (title, pick) in [
        ("payload estimator (10 parameters)", 0usize),
        ("full estimator (60 parameters)", 1),
    ] {
        writeln!(
            report,
            "### RAE, {title}\n\n| Test | Joint 1 | Joint 2 | Joint 3 | Joint 4 | Joint 5 | Joint 6 |\n|---|---|---|---|---|---|---|"
        )?;
        let mut means = [0.0; 6];
        for (k, t) in tests.iter().enumerate() {
            let r = if pick == 0 {
                &t.rae_payload
            } else {
                &t.rae_full
            };
            writeln!(
                report,
                "| {} | {} |",
                k + 1,
                r.iter()
                    .map(|x| format!("{x:.4}"))
                    .collect::<Vec<_>>()
                    .join(" | ")
            )?;
            for i in 0..6 {
                means[i] += r[i] / tests.len() as f64;
            }
        }
        writeln!(
            report,
            "| Means | {} |",
            means
                .iter()
                .map(|x| format!("{x:.4}"))
                .collect::<Vec<_>>()
                .join(" | ")
        )?;
        writeln!(
            report,
            "| Paper (Table 2) | 0.0349 | 0.0615 | 0.0438 | 0.0587 | 0.0799 | 0.0906 |\n"
        )?;
    }
    let mut checks = Vec::new();
    let worst_rae = tests
        .iter()
        .flat_map(|t| t.rae_payload.iter().copied())
        .fold(0.0, f64::max);
    let mut c = Check::below("payload estimator: worst per-joint RAE", worst_rae, 0.10);
    c.paper = "[0.03, 0.10]".into();
    checks.push(c);
    let worst_full = tests
        .iter()
        .flat_map(|t| t.rae_full.iter().copied())
        .fold(0.0, f64::max);
    let mut c = Check::below("full estimator: worst per-joint RAE", worst_full, 0.10);
    c.paper = "[0.03, 0.10]".into();
    checks.push(c);
    let mass_err = tests
        .iter()
        .map(|t| (t.mass_end - 2.0).abs() / 2.0)
        .fold(0.0, f64::max);
    checks.push(Check::below(
        "payload mass relative error at the end",
        mass_err,
        0.05,
    ));
    checks.push(Check::below(
        "payload mass settled: change over the last 20 % (kg)",
        tests.iter().map(|t| t.mass_drift).fold(0.0, f64::max),
        0.02,
    ));
    checks.push(Check::below(
        "payload COM error (m)",
        tests.iter().map(|t| t.com_err).fold(0.0, f64::max),
        0.01,
    ));
    let series: Vec<Series<'static>> = tests
        .iter()
        .enumerate()
        .map(|(k, t)| Series {
            name: ["test 1", "test 2", "test 3"][k.min(2)],
            points: t.mass.clone(),
            color: k,
        })
        .collect();
    save(
        &out.join("payload_mass_estimate"),
        &Chart {
            title: "Payload mass estimate (true 2 kg)",
            x_label: "t (s)",
            y_label: "kg",
            series,
            markers: vec![],
        },
    )?;
    writeln!(report, "![payload mass](payload_mass_estimate.png)")?;
    Ok(Outcome {
        name: "estimation",
        checks,
        report,
    })
}

//! Simulated seconds per wall second: the paper's 12 s pick-and-place cycle on the RV-4F as
//! `cargo xtask verify` runs it (the Rosenbrock–W plant at 1 ms, control at 1 kHz, payload,
//! sensors, the second robot's contacts, the controller's estimator). Criterion's throughput line
//! ("elem/s") is simulated seconds per second. The scenario carries its joint reference (the
//! IK of the path at every tick, computed once by `PaperSetup` and shared by every run that
//! follows the path, as in `cargo xtask verify`), so an iteration is the closed loop alone.
//!
//! `rv4f/plant_step/*`: one plant step of 1 ms alone (no contact, zero torque, from the same
//! moving state every iteration), per integrator: the share of a simulated tick that is the
//! plant's integration.

use std::path::Path;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::DVector;
use rac_experiment::{Controller, PaperSetup, RunSpec};
use rac_kinematics::Model;
use rac_sim::{Integrator, Plant, PlantConfig};

fn sim(c: &mut Criterion) {
    let setup = PaperSetup::rv4f().expect("setup");
    let mut g = c.benchmark_group("sim/paper_cycle_seconds_per_second");
    g.sample_size(10);
    for (name, ctl) in [
        ("pd_gravity", Controller::PdGravity),
        ("ra_paper_estimator", Controller::RaPaper),
        ("ra_physical_estimator", Controller::RaPhysical),
    ] {
        let spec = RunSpec::paper_cycle(ctl, 1e-3, 1);
        let sc = setup.scenario(&spec).expect("scenario");
        g.throughput(Throughput::Elements(sc.duration.round() as u64));
        g.bench_function(name, |b| b.iter(|| rac_sim::run(&sc).expect("run")));
    }
    g.finish();
}

fn plant_step(c: &mut Criterion) {
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/rv4f.urdf");
    let model = Model::from_urdf_path(&urdf).expect("rv4f");
    let n = model.nv();
    // Mid-range joints, moving at 0.3 rad/s: friction and the stage algebra at work, no
    // limit stop touched.
    let q0: Vec<f64> = model
        .joints()
        .iter()
        .map(|j| 0.5 * (j.limits.lower + j.limits.upper) + 0.1)
        .collect();
    let v0 = DVector::from_element(n, 0.3);
    let tau = DVector::zeros(n);
    let mut g = c.benchmark_group("rv4f/plant_step");
    for (name, integrator) in [
        ("rosenbrock_w", Integrator::RosenbrockW),
        ("rk4", Integrator::Rk4),
    ] {
        let cfg = PlantConfig {
            integrator,
            ..PlantConfig::default()
        };
        let mut plant = Plant::new(&model, &model, &q0, cfg).expect("plant");
        g.bench_function(name, |b| {
            b.iter(|| {
                plant.q.as_mut_slice().copy_from_slice(&q0);
                plant.v.copy_from(&v0);
                plant.step(&tau, &mut |_, _, _, _| {}).expect("plant step");
            })
        });
    }
    g.finish();
}

criterion_group!(benches, sim, plant_step);
criterion_main!(benches);

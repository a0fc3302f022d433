//! Simulated seconds per wall second: the paper's 12 s pick-and-place cycle on the RV-4F as
//! `cargo xtask verify` runs it (the Rosenbrock–W plant at 1 ms, control at 1 kHz, payload,
//! sensors, the second robot's contacts, the controller's estimator). Criterion's throughput line
//! ("elem/s") is simulated seconds per second. The scenario carries its joint reference (the
//! IK of the path at every tick, computed once by `PaperSetup` and shared by every run that
//! follows the path, as in `cargo xtask verify`), so an iteration is the closed loop alone.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rac_experiment::{Controller, PaperSetup, RunSpec};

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

criterion_group!(benches, sim);
criterion_main!(benches);

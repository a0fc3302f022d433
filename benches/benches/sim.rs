//! Simulated seconds per wall second: the paper scenario (RV-4F, plant RK4 at 0.5 ms,
//! controller at 1 kHz, payload, sensors, the second robot's contacts) over its collision
//! window. Criterion reports the time for one simulated second; its throughput line gives
//! simulated seconds per second.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Vector3;
use rac_control::{Law, RobustGains, SuitedSpec};
use rac_dynamics::TaskSpaceConfig;
use rac_kinematics::{Inertia, Model};
use rac_sim::{
    EstimatorChoice, PlantConfig, Scenario, SensorConfig, Tracking, paper_cycle, paper_intruder,
    perturbed, run,
};

fn sim(c: &mut Criterion) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/rv4f.urdf");
    let truth = Model::from_urdf_path(root).expect("rv4f");
    let cyc = paper_cycle(&truth, "tcp").expect("cycle");
    let tcp = truth.frame_id("tcp").expect("tcp");
    let (gains, _) =
        RobustGains::suited(&truth, tcp, &cyc.q0, &SuitedSpec::default()).expect("gains");
    let hold = cyc.path.sample(cyc.hold_start + 0.1).pose.translation;
    let intruder = paper_intruder(&truth, "tcp", &hold, 4.2, 0.01).expect("intruder");
    let payload = Inertia::point_mass(2.0, Vector3::new(0.0, 0.0, 0.05));
    let sc = Scenario {
        controller_model: perturbed(&truth, &Default::default(), 1).expect("perturbed"),
        truth,
        tip: "tcp".into(),
        tracking: Tracking::Tool {
            path: cyc.path,
            law: Law::RobustAdaptive(gains),
            state: rac_control::StateEstimate::Measured,
        },
        task: TaskSpaceConfig::default(),
        torque_limits: true,
        estimator: EstimatorChoice::None,
        q0: cyc.q0,
        payload: Some((payload, cyc.pick, cyc.release)),
        intruder: Some(intruder),
        plant: PlantConfig::default(),
        sensors: SensorConfig::default(),
        control_period: 1e-3,
        duration: 1.0,
        seed: 1,
        faults: Vec::new(),
    };
    let mut g = c.benchmark_group("rv4f/paper_scenario");
    g.throughput(Throughput::Elements(1));
    g.sample_size(10);
    g.bench_function("one_simulated_second", |b| {
        b.iter(|| run(&sc).expect("run"))
    });
    g.finish();
}

criterion_group!(benches, sim);
criterion_main!(benches);

//! One full control tick on the RV-4F (FK, Jacobian, task-space bundle, the robust adaptive
//! law) and the estimator updates that go with it.

mod common;

use std::hint::black_box;

use common::subjects;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector6;
use rac_control::{ControllerConfig, Law, ModelSource, RobustGains, TaskController, TaskReference};
use rac_dynamics::{TaskSpaceConfig, TaskSpaceModel};
use rac_estimation::{
    PaperEstimator, PaperEstimatorConfig, PhysicalEstimator, PhysicalEstimatorConfig, PhysicalMode,
};
use rac_kinematics::{Data, forward_kinematics};

fn control(c: &mut Criterion) {
    let Some(s) = subjects().into_iter().find(|s| s.name == "rv4f") else {
        return;
    };
    let model = &s.model;
    let tcp = model.frame_id("tcp").expect("tcp");
    let q = [0.0, 0.3, 1.5, 0.0, 0.9, 0.0];
    let v = [0.1, -0.1, 0.2, 0.0, 0.3, -0.2];
    let mut kin = Data::new(model);
    forward_kinematics(model, &mut kin, &q).expect("fk");
    let mut target = *kin.world_from_frame(tcp);
    target.translation.x += 0.01;
    let reference = TaskReference::hold(target);
    let cfg = ControllerConfig {
        law: Law::RobustAdaptive(RobustGains::paper()),
        task: TaskSpaceConfig::default(),
        torque_limits: true,
        state: Default::default(),
    };
    let mut ctl = TaskController::new(model, tcp, cfg).expect("controller");
    let nominal = TaskSpaceModel {
        lambda: nalgebra::Matrix6::identity() * 5.0,
        mu: nalgebra::Matrix6::zeros(),
        p: Vector6::zeros(),
    };
    let mut paper = PaperEstimator::new(&PaperEstimatorConfig::around(&nominal, 1e-3, 10.0, 50.0))
        .expect("paper");
    let mut g = c.benchmark_group("rv4f/control_tick");
    g.bench_function("law_only_nominal", |b| {
        b.iter(|| {
            ctl.step(black_box(&q), &v, &reference, ModelSource::Nominal)
                .expect("step");
        })
    });
    g.bench_function("law_plus_paper_estimator", |b| {
        b.iter(|| {
            let m = paper.model();
            ctl.step(black_box(&q), &v, &reference, ModelSource::Task(&m))
                .expect("step");
            let d = ctl.diagnostics();
            black_box(paper.update(&d.e_dot, &d.force));
        })
    });
    // The settings the controller's estimator runs with (rac-experiment's documented ones).
    let pcfg = rac_experiment::estimators::payload(tcp, 1e-3);
    let mut payload = PhysicalEstimator::new(model, &pcfg).expect("payload");
    // The joint torques of the robot carrying the runs' 2 kg payload at this state, so that
    // the estimate is a real payload (a zero-mass estimate would skip its projection onto
    // physical inertias, an eigen-decomposition, and time a tick that never happens).
    let loaded = model
        .clone()
        .with_payload(tcp, &rac_experiment::payload_inertia(2.0))
        .expect("loaded model");
    let mut loaded_data = rac_dynamics::Data::new(&loaded);
    let tau_loaded =
        rac_dynamics::rnea(&loaded, &mut loaded_data, &q, &v, &[0.0; 6]).expect("rnea");
    let tau: [f64; 6] = std::array::from_fn(|i| tau_loaded[i]);
    let mut wrench = PhysicalEstimator::new(
        model,
        &rac_experiment::estimators::payload_with_wrench(tcp, 1e-3),
    )
    .expect("payload with wrench");
    for (name, est) in [
        ("law_plus_payload_estimator", &mut payload),
        ("law_plus_payload_and_wrench_estimator", &mut wrench),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                // As rac-sim feeds it: the estimate's bodies, friction and wrench.
                let source = rac_sim::physical_model_source(est);
                ctl.step(black_box(&q), &v, &reference, source)
                    .expect("step");
                black_box(est.update(&q, &v, &tau).expect("update"));
            })
        });
    }
    // The discrete design's observer (the model integrated over the period, RK4 steps of at
    // most 0.5 ms): at 1 ms and at the RV-4F's 7.1 ms.
    for (name, period) in [
        ("discrete_observer_1ms", 1e-3),
        ("discrete_observer_7_1ms", 7.1e-3),
    ] {
        let mut discrete = TaskController::new(
            model,
            tcp,
            ControllerConfig {
                law: Law::RobustAdaptive(RobustGains::paper()),
                task: TaskSpaceConfig::default(),
                torque_limits: true,
                state: rac_control::StateEstimate::Reconstructed {
                    period,
                    delay_ticks: 0,
                },
            },
        )
        .expect("controller");
        g.bench_function(name, |b| {
            b.iter(|| {
                discrete
                    .step(black_box(&q), &v, &reference, ModelSource::Nominal)
                    .expect("step");
            })
        });
    }
    g.finish();
    let mut g = c.benchmark_group("rv4f/estimator_update");
    g.bench_function("paper_18", |b| {
        b.iter(|| black_box(paper.update(&Vector6::from_element(0.1), &Vector6::from_element(1.0))))
    });
    g.bench_function("payload_10", |b| {
        b.iter(|| black_box(payload.update(black_box(&q), &v, &tau).expect("update")))
    });
    let mut full = PhysicalEstimator::new(
        model,
        &PhysicalEstimatorConfig {
            mode: PhysicalMode::Full { spread: 0.5 },
            ..pcfg
        },
    )
    .expect("full");
    g.bench_function("full_60", |b| {
        b.iter(|| black_box(full.update(black_box(&q), &v, &tau).expect("update")))
    });
    g.finish();
}

criterion_group!(benches, control);
criterion_main!(benches);

//! No heap allocation inside any algorithm after `Data::new` (counting allocator).

use nalgebra::Matrix6xX;
use rac_dynamics::{
    TaskSpaceConfig, aba, coriolis_matrix, crba, factorize_mass_matrix,
    factorize_mass_matrix_plus_diagonal, gravity, joint_torque_regressor, mass_matrix_inverse,
    nonlinear_effects, rnea, solve_mass_matrix, task_space,
};
use rac_kinematics::{
    Data, Model, forward_kinematics, forward_kinematics_with_velocity, frame_acceleration_bias,
    frame_jacobian, frame_jacobian_time_variation,
};
use rac_tests::alloc::{CountingAllocator, allocations_in};
use rac_tests::model_path;

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[test]
fn the_counter_sees_allocations() {
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 16]))) >= 1);
}

#[test]
fn kinematics_does_not_allocate() {
    let model = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    let mut data = Data::new(&model);
    let tip = model.frame_id("tcp").expect("tcp");
    let mut j = Matrix6xX::zeros(6);
    let mut dj = Matrix6xX::zeros(6);
    let q = [0.1, -0.4, 1.2, 0.3, 0.8, -0.2];
    let v = [0.5, -0.3, 0.2, 1.0, -0.7, 0.4];
    let n = allocations_in(|| {
        for _ in 0..1000 {
            forward_kinematics(&model, &mut data, &q).expect("fk");
            frame_jacobian(&model, &data, tip, &mut j).expect("J");
            forward_kinematics_with_velocity(&model, &mut data, &q, &v).expect("fkv");
            frame_jacobian_time_variation(&model, &data, tip, &mut dj).expect("dJ");
            std::hint::black_box(frame_acceleration_bias(&model, &data, tip, &v).expect("bias"));
        }
    });
    assert_eq!(n, 0, "kinematics allocated {n} times in 1000 ticks");
}

#[test]
fn dynamics_does_not_allocate() {
    for file in ["rv4f.urdf", "test_tree.urdf"] {
        let model = Model::from_urdf_path(model_path(file)).expect("model");
        let n = model.nv();
        let mut d = rac_dynamics::Data::new(&model);
        let tip = rac_kinematics::FrameId(model.frames().len() - 1);
        let q: Vec<f64> = (0..n).map(|i| 0.1 + 0.2 * i as f64).collect();
        let v: Vec<f64> = (0..n).map(|i| 0.3 - 0.1 * i as f64).collect();
        let a: Vec<f64> = (0..n).map(|i| -0.2 + 0.15 * i as f64).collect();
        let mut b = nalgebra::DVector::from_element(n, 1.0);
        let shift: Vec<f64> = v.iter().map(|x| x.abs()).collect();
        let cfg = TaskSpaceConfig::default();
        let exact = TaskSpaceConfig {
            exact_singular_values: true,
            ..cfg
        };
        // Warm up once (nothing is lazily allocated, but be fair).
        rnea(&model, &mut d, &q, &v, &a).expect("rnea");
        let count = allocations_in(|| {
            for _ in 0..200 {
                rnea(&model, &mut d, &q, &v, &a).expect("rnea");
                gravity(&model, &mut d, &q).expect("g");
                nonlinear_effects(&model, &mut d, &q, &v).expect("h");
                crba(&model, &mut d, &q).expect("crba");
                factorize_mass_matrix(&model, &mut d).expect("ltdl");
                b.fill(1.0);
                solve_mass_matrix(&model, &d, &mut b).expect("solve");
                factorize_mass_matrix_plus_diagonal(&model, &mut d, &shift).expect("shifted");
                mass_matrix_inverse(&model, &mut d, &q).expect("minv");
                coriolis_matrix(&model, &mut d, &q, &v).expect("C");
                aba(&model, &mut d, &q, &v, &a).expect("aba");
                joint_torque_regressor(&model, &mut d, &q, &v, &a).expect("Y");
                task_space(&model, &mut d, tip, &q, &v, &cfg).expect("task");
                task_space(&model, &mut d, tip, &q, &v, &exact).expect("task exact");
                rac_dynamics::task_space_without_coriolis(&model, &mut d, tip, &q, &v, &cfg)
                    .expect("task without C");
            }
        });
        assert_eq!(count, 0, "{file}: dynamics allocated {count} times");
    }
}

#[test]
fn estimator_updates_do_not_allocate() {
    use nalgebra::Vector6;
    use rac_estimation::{
        PaperEstimator, PaperEstimatorConfig, PhysicalEstimator, PhysicalEstimatorConfig,
        PhysicalMode,
    };
    let model = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    let tcp = model.frame_id("tcp").expect("tcp");
    let nominal = rac_dynamics::TaskSpaceModel {
        lambda: nalgebra::Matrix6::identity() * 5.0,
        mu: nalgebra::Matrix6::zeros(),
        p: Vector6::zeros(),
    };
    let mut paper = PaperEstimator::new(&PaperEstimatorConfig::around(&nominal, 1e-3, 10.0, 50.0))
        .expect("paper");
    // The settings the controller's estimator runs with (rac-experiment's documented ones).
    let base = rac_experiment::estimators::payload(tcp, 1e-3);
    let mut payload = PhysicalEstimator::new(&model, &base).expect("payload");
    let mut full = PhysicalEstimator::new(
        &model,
        &PhysicalEstimatorConfig {
            mode: PhysicalMode::Full { spread: 0.5 },
            ..base.clone()
        },
    )
    .expect("full");
    let mut wrench = PhysicalEstimator::new(
        &model,
        &rac_experiment::estimators::payload_with_wrench(tcp, 1e-3),
    )
    .expect("payload with wrench");
    let q = [0.1, 0.2, 1.3, -0.2, 0.7, 0.1];
    let tau = [1.0, 20.0, 5.0, 0.1, 0.5, 0.01];
    let mut k = 0.0;
    let n = allocations_in(|| {
        for _ in 0..500 {
            k += 1e-3;
            let xd = Vector6::from_fn(|i, _| (k * (1.0 + i as f64)).sin());
            std::hint::black_box(paper.update(&xd, &(xd * 3.0)));
            let v = [k.sin(), k.cos(), 0.1, 0.2, -0.1, 0.3];
            std::hint::black_box(payload.update(&q, &v, &tau).expect("payload"));
            std::hint::black_box(full.update(&q, &v, &tau).expect("full"));
            std::hint::black_box(wrench.update(&q, &v, &tau).expect("wrench"));
        }
    });
    assert_eq!(n, 0, "estimators allocated {n} times");
}

#[test]
fn a_control_tick_with_estimation_does_not_allocate() {
    use nalgebra::Vector6;
    use rac_control::{
        ControllerConfig, Law, ModelSource, RobustGains, TaskController, TaskReference,
    };
    use rac_estimation::{PaperEstimator, PaperEstimatorConfig};
    let model = Model::from_urdf_path(model_path("rv4f.urdf")).expect("rv4f");
    let tcp = model.frame_id("tcp").expect("tcp");
    let cfg = ControllerConfig {
        law: Law::RobustAdaptive(RobustGains::paper()),
        task: TaskSpaceConfig::default(),
        torque_limits: true,
        state: Default::default(),
    };
    let mut ctl = TaskController::new(&model, tcp, cfg).expect("controller");
    let q = [0.0, 0.3, 1.5, 0.0, 0.9, 0.0];
    let mut kin = Data::new(&model);
    forward_kinematics(&model, &mut kin, &q).expect("fk");
    let reference = TaskReference::hold(*kin.world_from_frame(tcp));
    let nominal = rac_dynamics::TaskSpaceModel {
        lambda: nalgebra::Matrix6::identity() * 5.0,
        mu: nalgebra::Matrix6::zeros(),
        p: Vector6::zeros(),
    };
    let mut est = PaperEstimator::new(&PaperEstimatorConfig::around(&nominal, 1e-3, 10.0, 50.0))
        .expect("estimator");
    let v = [0.1, -0.1, 0.2, 0.0, 0.3, -0.2];
    let n = allocations_in(|| {
        for _ in 0..500 {
            let m = est.model();
            ctl.step(&q, &v, &reference, ModelSource::Task(&m))
                .expect("step");
            let d = ctl.diagnostics();
            let (xdot, f) = (d.e_dot, d.force);
            std::hint::black_box(est.update(&xdot, &f));
            ctl.step(&q, &v, &reference, ModelSource::Nominal)
                .expect("step");
        }
    });
    assert_eq!(n, 0, "a control tick allocated {n} times");
    // The discrete design's observer (the model integrated over the period) does not either.
    let mut discrete = TaskController::new(
        &model,
        tcp,
        ControllerConfig {
            law: Law::RobustAdaptive(RobustGains::paper()),
            task: TaskSpaceConfig::default(),
            torque_limits: true,
            state: rac_control::StateEstimate::Reconstructed {
                period: 7.1e-3,
                delay_ticks: 1,
            },
        },
    )
    .expect("controller");
    let bodies = model.body_inertias().to_vec();
    let n = allocations_in(|| {
        for k in 0..200 {
            let mut qk = q;
            qk[0] += 1e-4 * k as f64;
            discrete
                .step(&qk, &v, &reference, ModelSource::Inertias(&bodies))
                .expect("step");
        }
    });
    assert_eq!(n, 0, "a discrete-design tick allocated {n} times");
}

/// Runs `spec` of the paper cycle to `warm_up` s, then to its end counting allocations:
/// the finished simulation and the count.
fn allocations_after(
    setup: &rac_experiment::PaperSetup,
    spec: &rac_experiment::RunSpec,
    warm_up: f64,
) -> (rac_experiment::Simulation, usize) {
    let mut sim =
        rac_experiment::Simulation::new(&setup.scenario(spec).expect("scenario")).expect("sim");
    while sim.time() < warm_up {
        sim.step().expect("warm-up");
    }
    let n = allocations_in(|| {
        while !sim.is_done() {
            sim.step().expect("step");
        }
    });
    (sim, n)
}

#[test]
fn a_simulation_step_does_not_allocate() {
    // The paper cycle with the physical estimator and the payload: warm up past the pick,
    // then count. The second robot is left out here (the test below has it).
    use rac_experiment::{Controller, PaperSetup, RunSpec};
    let setup = PaperSetup::rv4f().expect("setup");
    // The physical estimator alone and with its wrench estimate; the task-space PD (its
    // bundle without the Coriolis terms).
    for ctl in [
        Controller::RaPhysical,
        Controller::RaWrench,
        Controller::PdGravity,
    ] {
        let spec = RunSpec {
            duration: 5.0,
            collision: None,
            ..RunSpec::paper_cycle(ctl, 1e-3, 1)
        };
        let (sim, n) = allocations_after(&setup, &spec, 3.5);
        assert!(
            sim.record().carrying.iter().any(|c| *c),
            "the payload phase is counted"
        );
        assert_eq!(n, 0, "{ctl:?}: 1500 simulation ticks allocated {n} times");
    }
}

#[test]
fn a_forked_simulation_steps_without_allocating() {
    // The fault suite's forks (`Simulation::fork_with_faults`): a copy of the run at 3.5 s
    // with a torque spike at 3.6 s, stepped to the end. Its record keeps the original's room.
    use rac_experiment::{Controller, Fault, PaperSetup, RunSpec, Simulation};
    let setup = PaperSetup::rv4f().expect("setup");
    let spec = RunSpec {
        duration: 5.0,
        collision: None,
        ..RunSpec::paper_cycle(Controller::RaWrench, 1e-3, 1)
    };
    let mut sim = Simulation::new(&setup.scenario(&spec).expect("scenario")).expect("sim");
    while sim.time() < 3.5 {
        sim.step().expect("warm-up");
    }
    let spike = [Fault::TorqueSpike {
        at: 3.6,
        joint: 1,
        value: 600.0,
    }];
    let mut fork = sim.fork_with_faults(&spike).expect("fork");
    let n = allocations_in(|| {
        while !fork.is_done() {
            fork.step().expect("step");
        }
    });
    assert_eq!(fork.record().len(), 5000, "the fork ran to the end");
    assert_eq!(
        n, 0,
        "1500 ticks of a forked simulation allocated {n} times"
    );
    // A run without the payload forked before the pick into one with it
    // (`Simulation::fork_with_payload`), stepped through the pick to the end.
    let bare = RunSpec {
        payload: 0.0,
        ..spec.clone()
    };
    let mut sim = Simulation::new(&setup.scenario(&bare).expect("scenario")).expect("sim");
    while sim.time() < setup.cycle.pick - 0.01 {
        sim.step().expect("warm-up");
    }
    let payload = Some((
        rac_experiment::payload_inertia(rac_experiment::PAYLOAD_KG),
        setup.cycle.pick,
        setup.cycle.release,
    ));
    let mut fork = sim.fork_with_payload(payload).expect("fork");
    let n = allocations_in(|| {
        while !fork.is_done() {
            fork.step().expect("step");
        }
    });
    assert!(
        fork.record().carrying.iter().any(|c| *c),
        "the fork carried the payload"
    );
    assert_eq!(n, 0, "a payload fork's ticks allocated {n} times");
}

#[test]
fn a_simulation_step_in_contact_does_not_allocate() {
    // The collision of the paper cycle (from about 4.08 s): parry's queries run in the
    // simulation's kept scratch (`rac_sim::NarrowPhase`), whose buffers have mostly grown by
    // the contact's first 0.1 s; the rest of the contact is counted.
    use rac_experiment::{Controller, PaperSetup, RunSpec};
    let setup = PaperSetup::rv4f().expect("setup");
    let spec = RunSpec {
        duration: 5.0,
        ..RunSpec::paper_cycle(Controller::RaPhysical, 1e-3, 1)
    };
    let (sim, n) = allocations_after(&setup, &spec, 4.2);
    let touching = sim
        .record()
        .contact_force
        .iter()
        .zip(&sim.record().t)
        .filter(|(f, t)| **f > 0.0 && **t > 4.2)
        .count();
    assert!(touching > 100, "the contact is counted ({touching} ticks)");
    // EPA's buffers (vertices, faces, silhouette, heap) double when they grow, so after the
    // warm-up only a query larger than every one before it allocates, a few times at most
    // (measured: once in these 800 ticks). parry's own query, with a new EPA each time,
    // allocates 11 times a penetrating query, about 50 times a tick in contact.
    assert!(
        n <= 8,
        "800 ticks with {touching} in contact allocated {n} times"
    );
}

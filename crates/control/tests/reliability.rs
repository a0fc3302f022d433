//! Regression tests for the controller's reliability defects: no rejected tick returns `Ok`,
//! every rejected tick leaves the safe torque in `torque()`, and a resting arm at a
//! singularity gets pure gravity compensation.

use nalgebra::Vector6;
use rac_control::{
    ControllerConfig, Error, Law, ModelSource, RobustGains, SuitedSpec, TaskController,
    TaskReference,
};
use rac_dynamics::{Data, TaskSpaceConfig, gravity};
use rac_kinematics::{Data as KinData, Inertia, Model, forward_kinematics};

fn rv4f() -> Model {
    Model::from_urdf_path(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/rv4f.urdf"
    ))
    .expect("rv4f")
}

const Q: [f64; 6] = [0.0, 0.3, 1.5, 0.0, 0.9, 0.0];

fn controller(model: &Model, law: Law, task: TaskSpaceConfig) -> Result<TaskController, Error> {
    let tcp = model.frame_id("tcp").expect("tcp");
    TaskController::new(
        model,
        tcp,
        ControllerConfig {
            law,
            task,
            torque_limits: true,
            state: Default::default(),
        },
    )
}

fn suited(model: &Model) -> RobustGains {
    let tcp = model.frame_id("tcp").expect("tcp");
    RobustGains::suited(model, tcp, &Q, &SuitedSpec::default())
        .expect("gains")
        .0
}

fn hold_at(model: &Model, q: &[f64]) -> TaskReference {
    let mut kin = KinData::new(model);
    forward_kinematics(model, &mut kin, q).expect("fk");
    TaskReference::hold(*kin.world_from_frame(model.frame_id("tcp").expect("tcp")))
}

fn g_of(model: &Model, q: &[f64]) -> nalgebra::DVector<f64> {
    gravity(model, &mut Data::new(model), q).expect("g").clone()
}

#[test]
fn a_task_space_config_with_nan_threshold_or_zero_damping_is_refused_at_construction() {
    let m = rv4f();
    for task in [
        TaskSpaceConfig {
            singular_threshold: f64::NAN,
            ..Default::default()
        },
        TaskSpaceConfig {
            max_damping: 0.0,
            ..Default::default()
        },
        TaskSpaceConfig {
            max_damping: f64::INFINITY,
            ..Default::default()
        },
    ] {
        let r = controller(&m, Law::RobustAdaptive(suited(&m)), task);
        assert!(
            matches!(r, Err(Error::Dynamics(rac_dynamics::Error::Config { .. }))),
            "{task:?}: {r:?}"
        );
    }
}

#[test]
fn at_an_exact_singularity_at_rest_the_law_is_pure_gravity_compensation() {
    let m = rv4f();
    // q5 = 0: the wrist is singular (J4 and J6 aligned); the inverse is damped there.
    let q = [0.2, 0.3, 1.5, 0.4, 0.0, -0.3];
    for law in [
        Law::RobustAdaptive(suited(&m)),
        Law::TaskPd {
            gains: suited(&m),
            gravity_compensation: true,
        },
    ] {
        let mut c = controller(&m, law, TaskSpaceConfig::default()).expect("controller");
        let tau = c
            .step(&q, &[0.0; 6], &hold_at(&m, &q), ModelSource::Nominal)
            .expect("step")
            .clone();
        assert!(c.diagnostics().damped, "the pose is singular");
        let g = g_of(&m, &q);
        assert!((&tau - &g).amax() < 1e-9, "τ − g = {}", (&tau - &g).amax());
    }
}

#[test]
fn after_a_wrong_length_input_torque_is_the_safe_torque_not_the_last_tick() {
    let m = rv4f();
    let mut c = controller(
        &m,
        Law::RobustAdaptive(suited(&m)),
        TaskSpaceConfig::default(),
    )
    .expect("controller");
    // A tick far from the reference: a large torque.
    let far = hold_at(&m, &[0.5, 0.6, 1.2, 0.3, 0.5, 0.2]);
    c.step(&Q, &[0.0; 6], &far, ModelSource::Nominal)
        .expect("tick");
    assert!(!c.diagnostics().safe_output);
    let r = c.step(&Q[..5], &[0.0; 6], &far, ModelSource::Nominal);
    assert!(matches!(r, Err(Error::Dimension { .. })), "{r:?}");
    assert!(c.diagnostics().safe_output);
    let g = g_of(&m, &Q);
    assert!(
        (c.torque() - &g).amax() < 1e-12,
        "gravity hold at the last valid q"
    );
    // Before any valid tick there is no q to hold: zero.
    let mut fresh = controller(
        &m,
        Law::RobustAdaptive(suited(&m)),
        TaskSpaceConfig::default(),
    )
    .expect("controller");
    assert!(
        fresh
            .step(&[0.0; 3], &[0.0; 6], &far, ModelSource::Nominal)
            .is_err()
    );
    assert!(fresh.torque().iter().all(|x| *x == 0.0));
}

#[test]
fn an_implausible_velocity_is_rejected_with_the_gravity_hold_not_every_joint_at_its_limit() {
    let m = rv4f();
    for law in [
        Law::RobustAdaptive(suited(&m)),
        Law::TaskPd {
            gains: suited(&m),
            gravity_compensation: true,
        },
    ] {
        let mut c = controller(&m, law, TaskSpaceConfig::default()).expect("controller");
        let r = c.step(
            &Q,
            &[1e300, 0.0, 0.0, 0.0, 0.0, 0.0],
            &hold_at(&m, &Q),
            ModelSource::Nominal,
        );
        assert!(matches!(r, Err(Error::Implausible { .. })), "{r:?}");
        assert!((c.torque() - g_of(&m, &Q)).amax() < 1e-12);
        let r = c.step(
            &[9.0, 0.3, 1.5, 0.0, 0.9, 0.0],
            &[0.0; 6],
            &hold_at(&m, &Q),
            ModelSource::Nominal,
        );
        assert!(matches!(r, Err(Error::Implausible { .. })), "{r:?}");
    }
}

#[test]
fn estimated_bodies_that_are_not_finite_give_an_error_and_the_nominal_gravity_hold() {
    let m = rv4f();
    let mut c = controller(
        &m,
        Law::RobustAdaptive(suited(&m)),
        TaskSpaceConfig::default(),
    )
    .expect("controller");
    let mut bodies: Vec<Inertia> = m.body_inertias().to_vec();
    bodies[2].mass = f64::NAN;
    let r = c.step(
        &Q,
        &[0.0; 6],
        &hold_at(&m, &Q),
        ModelSource::Inertias(&bodies),
    );
    assert!(matches!(r, Err(Error::NonFinite { .. })), "{r:?}");
    assert!((c.torque() - g_of(&m, &Q)).amax() < 1e-12);
}

#[test]
fn joint_computed_torque_answers_a_non_finite_result_with_the_gravity_hold() {
    let m = rv4f();
    let mut c = rac_control::JointComputedTorque::new(&m, 400.0, 40.0).expect("controller");
    // A normal tick far from the reference leaves a large torque ...
    c.step(
        &Q,
        &[0.0; 6],
        &[0.5, 0.6, 1.2, 0.3, 0.5, 0.2],
        &[0.0; 6],
        &[0.0; 6],
    )
    .expect("tick");
    // ... and a velocity of 1e160 (finite, but RNEA's result is not) must not keep it.
    let r = c.step(&Q, &[1e160; 6], &Q, &[0.0; 6], &[0.0; 6]);
    assert!(matches!(r, Err(Error::NonFinite { .. })), "{r:?}");
    assert!((c.torque() - g_of(&m, &Q)).amax() < 1e-12);
}

/// A reference `hold` moved by `dx` along world x (a tracking error of `dx`).
fn offset(r: &TaskReference, dx: f64) -> TaskReference {
    let mut r = *r;
    r.pose.translation.x += dx;
    r
}

#[test]
fn an_estimated_model_changes_the_feedforward_never_the_feedback() {
    // At rest with a 2 mm error and a reference at rest, the law's torque is feedback plus
    // gravity. An estimate that triples every inertia may change the gravity it compensates
    // but not the feedback: τ(estimate) − ĝ(estimate) = τ(nominal) − g(nominal).
    let m = rv4f();
    let reference = offset(&hold_at(&m, &Q), 0.002);
    let heavy: Vec<Inertia> = m
        .body_inertias()
        .iter()
        .map(|b| Inertia::new(3.0 * b.mass, b.com, 3.0 * b.rot_inertia))
        .collect();
    let heavy_model = m.clone().with_body_inertias(&heavy).expect("heavy");
    for law in [Law::RobustAdaptive(suited(&m)), Law::Adaptive(suited(&m))] {
        let mut c = controller(&m, law, TaskSpaceConfig::default()).expect("ctl");
        let nominal = c
            .step(&Q, &[0.0; 6], &reference, ModelSource::Nominal)
            .expect("nominal")
            .clone();
        let estimated = c
            .step(&Q, &[0.0; 6], &reference, ModelSource::Inertias(&heavy))
            .expect("estimated")
            .clone();
        let fb_nominal = &nominal - g_of(&m, &Q);
        let fb_estimated = &estimated - g_of(&heavy_model, &Q);
        assert!(fb_nominal.norm() > 1.0, "the error must produce feedback");
        assert!(
            (&fb_nominal - &fb_estimated).norm() < 1e-9 * fb_nominal.norm(),
            "{fb_nominal} vs {fb_estimated}"
        );
    }
}

#[test]
fn an_estimated_wrench_is_fed_forward_through_the_jacobian_and_a_bad_one_is_refused() {
    // At rest on the reference: the model-based laws add Jᵀ ŵ; PD + g ignores it.
    let m = rv4f();
    let reference = hold_at(&m, &Q);
    let bodies = m.body_inertias().to_vec();
    let (damping, coulomb): (Vec<f64>, Vec<f64>) =
        m.joints().iter().map(|j| (j.damping, j.friction)).unzip();
    let w = Vector6::new(30.0, -20.0, 50.0, 1.0, -2.0, 0.5);
    let bad = Vector6::new(f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0);
    let source = |wrench| ModelSource::Estimated {
        bodies: &bodies,
        damping: &damping,
        coulomb: &coulomb,
        wrench,
    };
    for law in [
        Law::RobustAdaptive(suited(&m)),
        Law::Adaptive(suited(&m)),
        Law::TaskPd {
            gains: suited(&m),
            gravity_compensation: true,
        },
    ] {
        let fed = !matches!(law, Law::TaskPd { .. });
        let mut c = controller(&m, law, TaskSpaceConfig::default()).expect("ctl");
        let without = c
            .step(&Q, &[0.0; 6], &reference, source(None))
            .expect("no wrench")
            .clone();
        let with = c
            .step(&Q, &[0.0; 6], &reference, source(Some(&w)))
            .expect("wrench")
            .clone();
        let expected = if fed {
            Vector6::from_column_slice((c.task_space().jacobian.transpose() * w).as_slice())
        } else {
            Vector6::zeros()
        };
        let change = Vector6::from_column_slice((&with - &without).as_slice());
        assert!(
            (change - expected).norm() < 1e-9 * (1.0 + expected.norm()),
            "fed {fed}: {change} vs {expected}"
        );
        // A wrench that is not finite: a rejected tick with the gravity hold.
        assert!(
            c.step(&Q, &[0.0; 6], &reference, source(Some(&bad)))
                .is_err()
        );
        assert!(c.diagnostics().safe_output);
        assert!((c.torque() - g_of(&m, &Q)).norm() < 1e-9);
    }
}

#[test]
fn friction_is_fed_forward_at_the_desired_velocity_from_the_source_given() {
    // A reference moving at 0.1 m/s along x with the arm on it: the law adds
    // b q̇_d + F tanh(q̇_d / v_s); with an estimate's friction, that friction.
    let m = rv4f();
    let mut reference = hold_at(&m, &Q);
    reference.twist[0] = 0.1;
    let mut c = controller(
        &m,
        Law::RobustAdaptive(suited(&m)),
        TaskSpaceConfig::default(),
    )
    .expect("ctl");
    let bodies = m.body_inertias().to_vec();
    let zero = [0.0; 6];
    let double_b: Vec<f64> = m.joints().iter().map(|j| 2.0 * j.damping).collect();
    let coulomb: Vec<f64> = m.joints().iter().map(|j| j.friction).collect();
    let as_model = c
        .step(&Q, &zero, &reference, ModelSource::Inertias(&bodies))
        .expect("model friction")
        .clone();
    let none = c
        .step(
            &Q,
            &zero,
            &reference,
            ModelSource::Estimated {
                bodies: &bodies,
                damping: &zero,
                coulomb: &zero,
                wrench: None,
            },
        )
        .expect("no friction")
        .clone();
    let doubled = c
        .step(
            &Q,
            &zero,
            &reference,
            ModelSource::Estimated {
                bodies: &bodies,
                damping: &double_b,
                coulomb: &coulomb,
                wrench: None,
            },
        )
        .expect("doubled viscous")
        .clone();
    let qd = c.task_space().j_inv * reference.twist;
    for (i, j) in m.joints().iter().enumerate() {
        let ff = rac_dynamics::friction_torque(j.damping, j.friction, qd[i]);
        assert!((as_model[i] - none[i] - ff).abs() < 1e-9, "joint {i}");
        assert!(
            (doubled[i] - as_model[i] - j.damping * qd[i]).abs() < 1e-9,
            "joint {i}"
        );
    }
    assert!(qd.norm() > 0.01, "the reference must move the joints");
    // Bad friction is a rejected tick with the gravity hold.
    let bad = [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0];
    let err = c.step(
        &Q,
        &zero,
        &reference,
        ModelSource::Estimated {
            bodies: &bodies,
            damping: &bad,
            coulomb: &zero,
            wrench: None,
        },
    );
    assert!(err.is_err());
    assert!(c.diagnostics().safe_output);
    assert!((c.torque() - g_of(&m, &Q)).norm() < 1e-9);
}

#[test]
fn the_gains_derivation_refuses_a_period_or_a_rate_its_sampled_loop_cannot_carry() {
    let m = rv4f();
    let tcp = m.frame_id("tcp").expect("tcp");
    let at = |period: f64, min_loop_rate: f64, fixed: Option<f64>| {
        RobustGains::suited(
            &m,
            tcp,
            &Q,
            &SuitedSpec {
                period,
                min_loop_rate,
                fixed_loop_number: fixed,
                ..SuitedSpec::default()
            },
        )
    };
    // 1 ms carries a loop rate of 300 1/s, 10 ms does not (its limit is about 96 1/s).
    let (_, r) = at(1e-3, 300.0, None).expect("1 ms");
    assert!(r.loop_rate >= 300.0 && r.loop_rate < r.rate_limit);
    let err = at(10e-3, 300.0, None).expect_err("10 ms");
    assert!(err.to_string().contains("below the 300"), "{err}");
    // A fixed loop number past the sampled loop's limit is refused, one below it is not.
    assert!(at(1e-3, 0.0, Some(2.0)).is_err());
    assert!(at(1e-3, 0.0, Some(0.25)).is_ok());
    // A gain margin below 1 is refused.
    assert!(
        RobustGains::suited(
            &m,
            tcp,
            &Q,
            &SuitedSpec {
                gain_margin: 0.5,
                ..SuitedSpec::default()
            }
        )
        .is_err()
    );
}

//! The simulator's physics and plumbing: energy balance, friction, contact forces, sampling,
//! determinism, and the closed-loop claim on the RV-4F.

use nalgebra::{DVector, Vector3};
use rac_control::{Law, RobustGains, SuitedSpec};
use rac_dynamics::TaskSpaceConfig;
use rac_kinematics::{Data, Force, Inertia, Model, Se3, forward_kinematics_with_velocity};
use rac_sim::*;

fn model(file: &str) -> Model {
    Model::from_urdf_path(format!(
        "{}/../../models/{file}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("model")
}

fn free_plant(m: &Model, q0: &[f64], integrator: Integrator, friction: bool) -> Plant {
    let cfg = PlantConfig {
        dt: 5e-4,
        integrator,
        friction,
        limit_stiffness: 0.0,
        limit_damping: 0.0,
        ..Default::default()
    };
    Plant::new(m, m, q0, cfg).expect("plant")
}

/// The planar arm and the RV-4F with a start pose each, for the plant's tests.
fn arms() -> [(&'static str, Vec<f64>); 2] {
    [
        ("planar2.urdf", vec![0.3, -0.5]),
        ("rv4f.urdf", vec![0.2, 0.4, 1.2, 0.3, 0.8, 0.1]),
    ]
}

#[test]
fn energy_drift_with_rk4_is_below_1e_6_joule_per_second() {
    for (file, q0) in arms() {
        let m = model(file);
        let mut p = free_plant(&m, &q0, Integrator::Rk4, false);
        let zero = DVector::zeros(m.nv());
        let e0 = p.energy().expect("energy");
        let mut worst = 0.0f64;
        for _ in 0..4000 {
            p.step(&zero, &mut |_, _, _, _| false).expect("step");
            worst = worst.max((p.energy().expect("energy") - e0).abs());
        }
        // 2 s of free fall at 0.5 ms steps: RK4's local error is O(dt⁵).
        assert!(
            worst / 2.0 < 1e-6,
            "{file}: energy drift {worst:e} J over 2 s"
        );
        assert!(p.v.norm() > 0.5, "{file}: the arm should be swinging");
    }
}

/// A torque of the wrong length or not finite, or a step that is not positive, is refused
/// with a typed error before anything moves: the state, bit for bit, and the next step are as if the
/// refused call had not been made (every integrator; the planar arm and the RV-4F).
#[test]
fn a_bad_torque_or_step_is_refused_and_leaves_the_plant_as_it_was() {
    for (file, q0) in arms() {
        let m = model(file);
        for integrator in [
            Integrator::RosenbrockW,
            Integrator::Rk4,
            Integrator::SemiImplicitEuler,
        ] {
            let mut refused = free_plant(&m, &q0, integrator, true);
            let mut plain = refused.clone();
            let tau = DVector::from_element(m.nv(), 0.5);
            let mut nan = DVector::zeros(m.nv());
            nan[m.nv() - 1] = f64::NAN;
            let mut inf = DVector::zeros(m.nv());
            inf[0] = f64::INFINITY;
            for bad in [
                DVector::zeros(m.nv() + 1),
                DVector::zeros(m.nv() - 1),
                nan,
                inf,
            ] {
                let e = refused.step(&bad, &mut |_, _, _, _| false);
                assert!(
                    matches!(e, Err(Error::Config(ref s)) if s.contains("torque")),
                    "{file} {integrator:?}: {e:?}"
                );
            }
            for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
                let e = refused.step_by(dt, &tau, &mut |_, _, _, _| false);
                assert!(
                    matches!(e, Err(Error::Config(_))),
                    "{file} {integrator:?}: {dt}"
                );
            }
            for p in [&mut refused, &mut plain] {
                p.step(&tau, &mut |_, _, _, _| false).expect("step");
            }
            let bits = |p: &Plant| -> Vec<u64> {
                p.q.iter().chain(p.v.iter()).map(|x| x.to_bits()).collect()
            };
            assert_eq!(bits(&refused), bits(&plain), "{file} {integrator:?}");
        }
    }
}

/// A callback that answers `false` at a step's first stage is not asked again within the
/// step, and the step is the same, bit for bit, as with one that answers `true` and adds no
/// force: the later stages' leaner kinematics (joints only) change nothing the dynamics
/// read. One that answers `true` is asked at every stage. Every integrator; the RV-4F
/// swinging from rest under a torque, with friction.
#[test]
fn a_step_without_later_forces_asks_once_and_changes_nothing() {
    let m = model("rv4f.urdf");
    for (integrator, stages) in [
        (Integrator::RosenbrockW, 4),
        (Integrator::Rk4, 4),
        (Integrator::SemiImplicitEuler, 1),
    ] {
        let cfg = PlantConfig {
            integrator,
            ..Default::default()
        };
        let mut lean = Plant::new(&m, &m, &[0.3; 6], cfg.clone()).expect("plant");
        let mut full = Plant::new(&m, &m, &[0.3; 6], cfg).expect("plant");
        let tau = DVector::from_element(6, 4.0);
        let (mut asked_lean, mut asked_full) = (Vec::new(), 0usize);
        for _ in 0..300 {
            lean.step(&tau, &mut |_, _, t, _| {
                asked_lean.push(t);
                false
            })
            .expect("step");
            full.step(&tau, &mut |_, _, _, _| {
                asked_full += 1;
                true
            })
            .expect("step");
        }
        let bits =
            |p: &Plant| -> Vec<u64> { p.q.iter().chain(p.v.iter()).map(|x| x.to_bits()).collect() };
        assert_eq!(bits(&lean), bits(&full), "{integrator:?}");
        assert!(lean.v.norm() > 0.1, "{integrator:?}: the arm should move");
        assert_eq!(asked_lean.len(), 300, "{integrator:?}: once a step");
        assert!(
            asked_lean.iter().all(|&t| t == 0.0),
            "{integrator:?}: at the first stage"
        );
        assert_eq!(asked_full, 300 * stages, "{integrator:?}: at every stage");
    }
}

/// The RV-4F from `q = 0.3` under a constant torque of 0.5 N·m per joint for 0.2 s: the
/// final state `(q, q̇)` at step `dt`.
fn pushed_state(m: &Model, integrator: Integrator, dt: f64, coulomb_speed: f64) -> DVector<f64> {
    let cfg = PlantConfig {
        dt,
        integrator,
        coulomb_speed,
        ..Default::default()
    };
    let mut p = Plant::new(m, m, &[0.3; 6], cfg).expect("plant");
    let tau = DVector::from_element(6, 0.5);
    for _ in 0..(0.2 / dt).round() as usize {
        p.step(&tau, &mut |_, _, _, _| false).expect("step");
    }
    DVector::from_iterator(12, p.q.iter().chain(p.v.iter()).copied())
}

#[test]
fn the_rosenbrock_plant_is_third_order_and_stable_where_rk4_is_not() {
    let m = model("rv4f.urdf");
    // A mild Coulomb slope (v_s = 0.5 rad/s) and the plant's own (0.02 rad/s, where M⁻¹D
    // reaches about 3600 /s at rest).
    for vs in [0.5, rac_dynamics::COULOMB_SPEED] {
        let truth = pushed_state(&m, Integrator::Rk4, 1e-6, vs);
        let err = |integ, dt| (pushed_state(&m, integ, dt, vs) - &truth).norm();
        // Halving the step divides the error by 2³ = 8 (measured 7.97–8.62).
        let errors: Vec<f64> = [1e-3, 5e-4, 2.5e-4]
            .iter()
            .map(|&dt| err(Integrator::RosenbrockW, dt))
            .collect();
        for w in errors.windows(2) {
            let ratio = w[0] / w[1];
            assert!(
                (7.0..10.0).contains(&ratio),
                "v_s {vs}: error ratio {ratio} for a halved step (errors {errors:?})"
            );
        }
        if vs == rac_dynamics::COULOMB_SPEED {
            // At 2 ms, h λ ≈ 7: RK4 is unstable there (its error was 1.4e-2, bounded only by
            // the tanh), the L-stable method is not (4.7e-5).
            let rk4 = err(Integrator::Rk4, 2e-3);
            let rosw = err(Integrator::RosenbrockW, 2e-3);
            assert!(
                rk4 > 1e-3 && rosw < 1e-4,
                "at 2 ms: RK4 {rk4:e}, ROS34PW2 {rosw:e}"
            );
        }
    }
}

#[test]
fn friction_never_increases_energy() {
    let m = model("rv4f.urdf");
    for integ in [
        Integrator::Rk4,
        Integrator::SemiImplicitEuler,
        Integrator::RosenbrockW,
    ] {
        let mut p = free_plant(&m, &[0.2, 0.4, 1.2, 0.3, 0.8, 0.1], integ, true);
        let zero = DVector::zeros(6);
        let mut e = p.energy().expect("energy");
        let e0 = e;
        for _ in 0..4000 {
            p.step(&zero, &mut |_, _, _, _| false).expect("step");
            let e1 = p.energy().expect("energy");
            // Allow the integrator's own error (measured < 1e-6 J per step above).
            assert!(e1 <= e + 1e-6, "{integ:?}: energy rose from {e} to {e1}");
            e = e1;
        }
        assert!(
            e < e0 - 1.0,
            "{integ:?}: friction should dissipate ({e0} → {e})"
        );
    }
}

fn obstacle(radius: f64) -> Model {
    Model::from_urdf_str(&format!(
        r#"<robot name="ball"><link name="ball"><collision><geometry><sphere radius="{radius}"/></geometry></collision></link></robot>"#
    ))
    .expect("obstacle")
}

/// The RV-4F at its start pose, at rest, and a 2 cm ball of its own (a kinematic "robot"
/// without joints) to press against the side of its gripper cylinder.
struct BallAtGripper {
    m: Model,
    body: CollisionBody,
    kin: Data,
    /// A point on the gripper cylinder's axis (the tool z axis), 3 cm behind the tool point.
    centre: Vector3<f64>,
    ball: Model,
    ball_kin: Data,
    ball_body: CollisionBody,
}

fn ball_at_gripper() -> BallAtGripper {
    let m = model("rv4f.urdf");
    let body = CollisionBody::from_model(&m, 0.04);
    let mut kin = Data::new(&m);
    forward_kinematics_with_velocity(&m, &mut kin, &rac_sim::RV4F_START, &[0.0; 6]).expect("fk");
    let tcp = m.frame_id("tcp").expect("tcp");
    let centre = kin
        .world_from_frame(tcp)
        .transform_point(&Vector3::new(0.0, 0.0, -0.03));
    let ball = obstacle(0.02);
    let mut ball_kin = Data::new(&ball);
    forward_kinematics_with_velocity(&ball, &mut ball_kin, &[], &[]).expect("fk");
    let ball_body = CollisionBody::from_model(&ball, 0.0);
    BallAtGripper {
        m,
        body,
        kin,
        centre,
        ball,
        ball_kin,
        ball_body,
    }
}

#[test]
fn contact_force_grows_with_penetration_along_the_normal() {
    let BallAtGripper {
        m,
        body,
        kin,
        centre,
        ball,
        ball_kin,
        ball_body,
    } = ball_at_gripper();
    // Approach the gripper cylinder sideways along world +y.
    let cfg = ContactConfig::default();
    let mut last = 0.0;
    for depth in [-0.005, 0.001, 0.003, 0.006] {
        let at = Se3::new(
            nalgebra::Matrix3::identity(),
            centre + Vector3::new(0.0, 0.03 + 0.02 - depth, 0.0),
        );
        let placed = ball_body.placed(&ball_kin, &at);
        let other = OtherRobot {
            model: &ball,
            kin: &ball_kin,
            world_from_base: &at,
            body: &ball_body,
            placed: &placed,
        };
        let mut out = vec![Force::zero(); 6];
        let r = contact_forces(
            &m,
            &kin,
            &body,
            &other,
            &cfg,
            &mut NarrowPhase::default(),
            &mut out,
        );
        if depth < 0.0 {
            assert_eq!(r.pairs, 0, "no contact → no pair");
            assert!(
                out.iter().all(|f| f.to_vector().norm() == 0.0),
                "no contact → zero force"
            );
            continue;
        }
        assert!(
            (r.depth - depth).abs() < 1e-6,
            "depth {} vs {depth}",
            r.depth
        );
        assert!(
            (r.force - cfg.stiffness * depth).abs() < 1e-6 * r.force,
            "at rest f = k δ"
        );
        assert!(r.force > last, "force grows with penetration");
        last = r.force;
        // The force on the tool body (joint 6) points away from the ball: −y in world.
        let f_world = kin.world_from_joint(5).act_force(&out[5]).linear;
        // The load cell between flange and gripper reads the same force.
        assert!((r.tool_force - f_world).norm() < 1e-9 * r.force.max(1.0));
        assert!(
            f_world.y < 0.0 && f_world.x.abs() < 1e-6 * f_world.norm() + 1e-9,
            "{f_world:?}"
        );
    }
}

/// The anchored contacts of a refined step's middle stages against parry's exact answer: the
/// same forces at the anchor, and within the shapes' curvature error after the ball has slid
/// 0.1 mm and pressed on (further than the robots move in a refined step), including a
/// contact that only begins after the anchor.
#[test]
fn anchored_contacts_follow_the_exact_ones() {
    let BallAtGripper {
        m,
        body,
        kin,
        centre,
        ball,
        ball_kin,
        ball_body,
    } = ball_at_gripper();
    let cfg = ContactConfig::default();
    let place = |depth: f64, slide: f64| {
        Se3::new(
            nalgebra::Matrix3::identity(),
            centre + Vector3::new(slide, 0.03 + 0.02 - depth, 0.5 * slide),
        )
    };
    let mut narrow = NarrowPhase::default();
    let mut forces = |at: &Se3, anchors: Option<(&mut ContactAnchors, bool)>| {
        let placed = ball_body.placed(&ball_kin, at);
        let other = OtherRobot {
            model: &ball,
            kin: &ball_kin,
            world_from_base: at,
            body: &ball_body,
            placed: &placed,
        };
        let mut out = vec![Force::zero(); 6];
        let r = match anchors {
            None => contact_forces(&m, &kin, &body, &other, &cfg, &mut narrow, &mut out),
            Some((a, true)) => contact_forces_at(
                &m,
                &kin,
                &body,
                &other,
                &cfg,
                &mut narrow,
                ContactStage::Anchoring(a),
                &mut out,
            ),
            Some((a, false)) => {
                contact_forces_from_anchors(&m, &kin, &body, &other, &cfg, a, &mut out)
            }
        };
        (r, out)
    };
    let mut anchors = ContactAnchors::with_capacity(body.shapes.len() * ball_body.shapes.len());
    // (depth at the anchor, then depth and slide later): pressing on and sliding 0.1 mm, and
    // a contact that begins after an anchor 0.4 mm apart.
    for (d0, d1, slide) in [
        (0.003, 0.0032, 1e-4),
        (0.001, 0.0009, -1e-4),
        (-4e-4, 1e-4, 5e-5),
    ] {
        let (exact0, out_exact0) = forces(&place(d0, 0.0), None);
        let (anch0, out_anch0) = forces(&place(d0, 0.0), Some((&mut anchors, true)));
        assert_eq!(exact0, anch0, "the anchoring stage is the exact one");
        assert_eq!(out_exact0, out_anch0);
        assert!(!anchors.is_empty(), "a pair within the margin is anchored");
        // At the anchor's own placement the moved witnesses give parry's depth back.
        let (same, _) = forces(&place(d0, 0.0), Some((&mut anchors, false)));
        assert!(
            (same.depth - exact0.depth).abs() < 1e-12,
            "{same:?} vs {exact0:?}"
        );
        assert!((same.force - exact0.force).abs() < 1e-9 * exact0.force.max(1.0));
        // Later in the step.
        let (exact1, out_exact1) = forces(&place(d1, slide), None);
        let (moved, out_moved) = forces(&place(d1, slide), Some((&mut anchors, false)));
        assert!(exact1.force > 0.0, "still in contact");
        // A slide `d` over the ball's 2 cm radius `R` moves the true contact off the anchored
        // witnesses by a second-order `d²/2R`; allowed: twice that.
        let d2 = slide * slide * 1.25;
        assert!(
            (moved.depth - exact1.depth).abs() <= d2 / 0.02,
            "depth {} vs exact {} (anchored at {d0})",
            moved.depth,
            exact1.depth
        );
        assert!(
            (moved.force - exact1.force).abs() < 1e-3 * exact1.force,
            "force {} vs exact {}",
            moved.force,
            exact1.force
        );
        // The normal stays with the cylinder, while sliding over the ball turns the true one by
        // `d/R`: a first-order error in the force's direction, `d/R` of the force.
        for (a, b) in out_moved.iter().zip(&out_exact1) {
            assert!(
                (a.to_vector() - b.to_vector()).norm() <= d2.sqrt() / 0.02 * exact1.force,
                "joint force {a:?} vs {b:?}"
            );
        }
    }
    // A placement that is not a number (a diverging run) gives no force, not a NaN one.
    let nan = Se3::new(
        nalgebra::Matrix3::identity(),
        Vector3::from_element(f64::NAN),
    );
    let (r, out) = forces(&nan, Some((&mut anchors, false)));
    assert_eq!(r.pairs, 0);
    assert!(
        out.iter()
            .all(|f| f.to_vector() == nalgebra::Vector6::zeros())
    );
}

fn quick_scenario(law: Law, period: f64, duration: f64, seed: u64) -> Scenario {
    let truth = model("rv4f.urdf");
    let cyc = paper_cycle(&truth, "tcp").expect("cycle");
    let ctl = perturbed(&truth, &Perturbation::default(), seed).expect("perturbed");
    let payload = Inertia::new(
        2.0,
        Vector3::new(0.0, 0.0, 0.05),
        nalgebra::Matrix3::from_diagonal(&Vector3::new(0.002, 0.002, 0.002)),
    );
    Scenario {
        truth,
        tip: "tcp".into(),
        controller_model: ctl,
        tracking: Tracking::Tool {
            path: cyc.path,
            law,
            state: StateEstimate::Measured,
        },
        task: TaskSpaceConfig::default(),
        torque_limits: true,
        estimator: EstimatorChoice::None,
        q0: cyc.q0,
        payload: Some((payload, cyc.pick, cyc.release)),
        intruder: None,
        plant: PlantConfig::default(),
        sensors: SensorConfig::default(),
        control_period: period,
        duration,
        seed,
        faults: Vec::new(),
        joint_reference: None,
    }
}

/// The physical payload estimator at 1 kHz (rac-sim cannot use rac-experiment's settings).
fn payload_estimator(tcp: rac_kinematics::FrameId) -> EstimatorChoice {
    EstimatorChoice::Physical(Box::new(rac_estimation::PhysicalEstimatorConfig {
        dt: 1e-3,
        cutoff_hz: 20.0,
        alpha: 0.4,
        forgetting: 0.0,
        gamma0: 100.0,
        rho_max: 1e4,
        excitation_window: 1.0,
        mode: rac_estimation::PhysicalMode::Payload {
            frame: tcp,
            mass_max: 4.0,
            com_max: 0.15,
        },
        friction: true,
        velocity_filter_hz: Some(100.0),
        wrench: None,
    }))
}

fn suited(period: f64) -> RobustGains {
    let truth = model("rv4f.urdf");
    let tcp = truth.frame_id("tcp").expect("tcp");
    RobustGains::suited(
        &truth,
        tcp,
        &rac_sim::RV4F_START,
        &SuitedSpec {
            period,
            ..Default::default()
        },
    )
    .expect("gains")
    .0
}

#[test]
fn a_controller_at_7_1_ms_sees_each_measurement_once_per_period() {
    let sc = quick_scenario(Law::RobustAdaptive(suited(7.1e-3)), 7.1e-3, 1.0, 1);
    let r = run(&sc).expect("run");
    assert_eq!(r.len(), (1.0f64 / 7.1e-3).round() as usize);
    for w in r.t.windows(2) {
        assert!(
            (w[1] - w[0] - 7.1e-3).abs() < 1e-12,
            "period {}",
            w[1] - w[0]
        );
    }
    // The torque is held: one value per period by construction; the plant step divides it.
    assert!(r.diverged.is_none());
}

#[test]
fn same_seed_same_record() {
    let a = run(&quick_scenario(
        Law::RobustAdaptive(suited(1e-3)),
        1e-3,
        0.5,
        7,
    ))
    .expect("run");
    let b = run(&quick_scenario(
        Law::RobustAdaptive(suited(1e-3)),
        1e-3,
        0.5,
        7,
    ))
    .expect("run");
    assert_eq!(a.q, b.q);
    assert_eq!(a.tau_meas, b.tau_meas);
    assert!(a.same_bits(&b), "every column, bit for bit");
    // One bit of one entry, a NaN against the same NaN and against another, a count.
    let mut d = b.clone();
    let k = d.q.len() / 2;
    d.q[k] = f64::from_bits(d.q[k].to_bits() ^ 1);
    assert!(!a.same_bits(&d), "a flipped last bit is a difference");
    let (mut e, mut f) = (a.clone(), a.clone());
    e.sigma_min[0] = f64::NAN;
    f.sigma_min[0] = f64::NAN;
    assert!(e.same_bits(&f), "the same NaN is the same bits");
    f.sigma_min[0] = -f64::NAN;
    assert!(!e.same_bits(&f), "another NaN is not");
    let mut g = a.clone();
    g.controller_errors += 1;
    assert!(!a.same_bits(&g), "the counts are compared too");
    let c = run(&quick_scenario(
        Law::RobustAdaptive(suited(1e-3)),
        1e-3,
        0.5,
        8,
    ))
    .expect("run");
    assert_ne!(a.tau_meas, c.tau_meas, "another seed, another noise draw");
}

#[test]
fn stepping_to_the_end_gives_the_record_of_run_bit_for_bit() {
    // Contacts, an estimator and the payload switch all in the window.
    let truth = model("rv4f.urdf");
    let mut sc = quick_scenario(Law::RobustAdaptive(suited(1e-3)), 1e-3, 0.8, 5);
    let tcp = truth.frame_id("tcp").expect("tcp");
    let at = match &sc.tracking {
        Tracking::Tool { path, .. } => path.sample(0.4).pose.translation,
        Tracking::Joint { .. } => unreachable!(),
    };
    sc.intruder = Some(paper_intruder(&truth, "tcp", &at, 0.4, 0.01).expect("intruder"));
    sc.payload = sc.payload.map(|(p, _, _)| (p, 0.2, 0.7));
    sc.estimator = payload_estimator(tcp);
    let whole = run(&sc).expect("run");
    let mut sim = Simulation::new(&sc).expect("new");
    assert_eq!(sim.ticks(), 800);
    let mut steps = 0;
    loop {
        match sim.step().expect("step") {
            StepStatus::Running => steps += 1,
            StepStatus::Finished => {
                steps += 1;
                break;
            }
            other => panic!("unexpected {other:?} after {steps} steps"),
        }
        // The state between steps is readable and consistent with the record.
        assert_eq!(sim.record().len(), steps);
        assert_eq!(
            sim.record().q[6 * (steps - 1)..6 * steps],
            *sim.plant().q.as_slice()
        );
    }
    assert_eq!(steps, 800);
    assert!(sim.is_done());
    assert_eq!(sim.step().expect("after the end"), StepStatus::Done);
    assert!(
        sim.record().contact_force.iter().any(|f| *f > 0.0),
        "the hit is in the window"
    );
    let stepped = sim.finish();
    assert!(whole.same_bits(&stepped));
    assert_eq!(whole.to_csv(), stepped.to_csv());
    for (a, b) in [
        (&whole.q, &stepped.q),
        (&whole.tau, &stepped.tau),
        (&whole.estimates, &stepped.estimates),
        (&whole.pos_err_mm, &stepped.pos_err_mm),
    ] {
        assert!(a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()) && a.len() == b.len());
    }
}

#[test]
fn joint_tracking_follows_an_exciting_trajectory() {
    let truth = model("rv4f.urdf");
    let mut sc = quick_scenario(Law::RobustAdaptive(suited(1e-3)), 1e-3, 2.0, 2);
    let speed = [1.0; 6];
    let range = [0.5, 0.3, 0.3, 0.5, 0.4, 0.5];
    sc.tracking = Tracking::Joint {
        trajectory: FourierTrajectory::exciting(&sc.q0, &range, &speed, 4.0, 3),
        kp: 400.0,
        kd: 40.0,
    };
    sc.controller_model = truth;
    // Computed torque knows no friction: without it in the plant, only the unknown payload
    // and the sensors stand between the reference and the joints.
    sc.plant.friction = false;
    sc.payload = None;
    let r = run(&sc).expect("run");
    assert_eq!(r.len(), 2000);
    assert!(r.diverged.is_none() && r.controller_errors == 0);
    // The trajectory starts at the rest pose but with a velocity: the first ~0.3 s are the
    // transient of Kd = 40 /s. Afterwards the model is exact and the error is the sensors'.
    let worst = r.q[6 * 1000..]
        .iter()
        .zip(&r.q_ref[6 * 1000..])
        .map(|(q, d)| (q - d).abs())
        .fold(0.0, f64::max);
    assert!(worst < 2e-3, "worst joint error {worst:.4} rad");
    let bad = Tracking::Joint {
        trajectory: FourierTrajectory::exciting(&[0.0; 3], &[0.1; 3], &[0.1; 3], 4.0, 2),
        kp: 1.0,
        kd: 1.0,
    };
    sc.tracking = bad;
    assert!(matches!(Simulation::new(&sc), Err(Error::Config(_))));
}

#[test]
fn a_diverging_run_is_stopped_and_reported_not_crashed() {
    // Table 1's gains without actuator limits at the RV-4F's 7.1 ms cycle: the wrist axes'
    // sampled loop is far beyond its stability limit.
    let mut sc = quick_scenario(Law::RobustAdaptive(RobustGains::paper()), 7.1e-3, 3.0, 1);
    sc.torque_limits = false;
    let r = run(&sc).expect("a diverging run is a result, not an error");
    let (t, why) = r.diverged.clone().expect("should diverge");
    assert!(t < 3.0 && !why.is_empty());
    assert!(r.len() < (3.0f64 / 7.1e-3) as usize, "stopped early");
    assert!(
        r.q.iter().all(|x| x.is_finite()),
        "no NaN reaches the record"
    );
}

#[test]
fn injected_faults_do_what_they_say_and_no_nan_reaches_the_plant() {
    let truth = model("rv4f.urdf");
    let tcp = truth.frame_id("tcp").expect("tcp");
    let mut sc = quick_scenario(Law::RobustAdaptive(suited(1e-3)), 1e-3, 3.0, 4);
    sc.estimator = payload_estimator(tcp);
    let healthy = run(&sc).expect("healthy");
    // Jitter splits a period at its delay only where it acts: a window past the end, or no
    // delay at all, leaves the run as it was, bit for bit.
    for (from, fraction) in [(100.0, 0.2), (0.0, 0.0)] {
        sc.faults = vec![Fault::Jitter {
            from,
            to: from + 1.0,
            fraction,
        }];
        assert_eq!(run(&sc).expect("no jitter").to_csv(), healthy.to_csv());
    }
    sc.faults = vec![
        Fault::EncoderGlitch {
            at: 0.5,
            ticks: 3,
            joint: 1,
            counts: 5000.0,
        },
        Fault::Dropout { at: 0.8, ticks: 10 },
        Fault::TorqueNan { at: 1.0, joint: 2 },
        Fault::TorqueSpike {
            at: 1.1,
            joint: 0,
            value: 1e6,
        },
        Fault::MissedTick { at: 1.2 },
        Fault::Jitter {
            from: 1.5,
            to: 2.0,
            fraction: 0.2,
        },
        Fault::PayloadDrop { at: 2.5 },
    ];
    let r = run(&sc).expect("faulty");
    assert!(r.diverged.is_none());
    assert!(
        r.tau.iter().all(|x| x.is_finite()),
        "no NaN reaches the plant"
    );
    assert!(
        r.estimates.iter().all(|x| x.is_finite()),
        "estimates stay finite"
    );
    let n = 6;
    let row = |v: &[f64], k: usize, j: usize| v[k * n + j];
    // Ticks are recorded at the end of their period: tick k's sample is row k.
    let res = 2.0 * std::f64::consts::PI / sc.sensors.counts_per_rev;
    let d = row(&r.q_meas, 500, 1) - row(&r.q, 499, 1);
    assert!((d - 5000.0 * res).abs() < 10.0 * res, "glitch {d}");
    for k in 801..810 {
        assert_eq!(
            row(&r.q_meas, k, 0),
            row(&r.q_meas, 800, 0),
            "dropout holds the sample"
        );
    }
    assert!(row(&r.tau_meas, 1000, 2).is_nan());
    assert_eq!(row(&r.tau_meas, 1100, 0), 1e6);
    for j in 0..n {
        assert_eq!(
            row(&r.tau, 1200, j),
            row(&r.tau, 1199, j),
            "missed tick holds τ"
        );
    }
    assert!(r.carrying[2400] && !r.carrying[2600], "payload dropped");
    // Before the first fault the runs are identical; the jitter is seeded.
    assert_eq!(healthy.q[..6 * 499], r.q[..6 * 499]);
    let again = run(&sc).expect("again");
    assert_eq!(again.q, r.q, "faulty runs are deterministic too");
    // A fault naming a joint the robot does not have is refused.
    sc.faults = vec![Fault::TorqueNan { at: 1.0, joint: 9 }];
    assert!(matches!(Simulation::new(&sc), Err(Error::Config(_))));
}

#[test]
fn the_controller_model_has_perturbed_friction_within_its_bound_and_the_same_bodies() {
    let truth = model("rv4f.urdf");
    let p = Perturbation::default();
    let a = perturbed(&truth, &p, 7).expect("perturbed");
    let none =
        perturbed(&truth, &Perturbation { friction: 0.0, ..p }, 7).expect("no friction error");
    let mut moved = 0;
    for ((t, x), n) in truth.joints().iter().zip(a.joints()).zip(none.joints()) {
        for (tv, xv, nv) in [
            (t.damping, x.damping, n.damping),
            (t.friction, x.friction, n.friction),
        ] {
            assert!((xv - tv).abs() <= p.friction * tv + 1e-12, "{xv} vs {tv}");
            assert_eq!(nv, tv, "σ_f = 0 keeps the URDF's friction");
            if (xv - tv).abs() > 1e-9 {
                moved += 1;
            }
        }
    }
    assert!(moved >= 6, "friction perturbed: {moved} of 12 values");
    // The bodies of a seed do not depend on σ_f.
    assert_eq!(a.body_inertias(), none.body_inertias());
    // Negative friction is refused.
    assert!(truth.clone().with_friction(&[-1.0; 6], &[0.0; 6]).is_err());
}

/// The RV-4F, its tool frame and the suited gains at its start pose.
fn rv4f_suited() -> (Model, rac_kinematics::FrameId, RobustGains) {
    let m = model("rv4f.urdf");
    let tcp = m.frame_id("tcp").expect("tcp");
    let gains = RobustGains::suited(&m, tcp, &RV4F_START, &SuitedSpec::default())
        .expect("gains")
        .0;
    (m, tcp, gains)
}

/// The discrete design's controller at period `t` with the exact model, and the plant at
/// the RV-4F start pose stepping `substeps` times per period.
fn discrete_rig(
    m: &Model,
    tcp: rac_kinematics::FrameId,
    gains: &RobustGains,
    t: f64,
    substeps: usize,
) -> (rac_control::TaskController, Plant) {
    let ctl = rac_control::TaskController::new(
        m,
        tcp,
        rac_control::ControllerConfig {
            law: Law::RobustAdaptive(gains.clone()),
            task: TaskSpaceConfig::default(),
            torque_limits: true,
            state: StateEstimate::Reconstructed {
                period: t,
                delay_ticks: 0,
            },
        },
    )
    .expect("controller");
    let plant = Plant::new(
        m,
        m,
        &RV4F_START,
        PlantConfig {
            dt: t / substeps as f64,
            ..Default::default()
        },
    )
    .expect("plant");
    (ctl, plant)
}

#[test]
fn the_discrete_designs_reconstruction_recovers_the_velocity_at_the_sample() {
    // The exact model, no noise, friction on both sides: the controller is told the true
    // positions at two ticks 7.1 ms apart and applies its own torque in between, held. The
    // velocity it reconstructs for the second tick must match the plant's to integration
    // accuracy; the bare position difference (the mean velocity of the period) is far off.
    let (m, tcp, gains) = rv4f_suited();
    let (t, substeps) = (7.1e-3, 71);
    for scale in [0.1, 1.0] {
        let (mut ctl, mut plant) = discrete_rig(&m, tcp, &gains, t, substeps);
        // Slow joints (friction's steep Coulomb region, where the velocity sticks within the
        // period) and fast ones.
        plant.v = DVector::from_vec(vec![0.3, -0.2, 0.25, 0.4, -0.3, 0.5]) * scale;
        // Hold the start pose: the law pushes back, so the acceleration over the period is large.
        let mut kin = Data::new(&m);
        forward_kinematics_with_velocity(&m, &mut kin, &RV4F_START, &[0.0; 6]).expect("fk");
        let reference = rac_control::TaskReference::hold(*kin.world_from_frame(tcp));
        let mut worst_rec: f64 = 0.0;
        let mut worst_diff: f64 = 0.0;
        let mut worst_acc: f64 = 0.0;
        let mut q_prev = plant.q.clone();
        for tick in 0..6 {
            let q = plant.q.clone();
            let v = plant.v.clone();
            // The measured velocity seeds the observer at the first tick and is wrong (zero)
            // afterwards: the law must not use it.
            let measured = if tick == 0 {
                v.clone()
            } else {
                DVector::zeros(6)
            };
            let tau = ctl
                .step(
                    q.as_slice(),
                    measured.as_slice(),
                    &reference,
                    rac_control::ModelSource::Nominal,
                )
                .expect("tick")
                .clone();
            if tick > 0 {
                let rec = ctl.diagnostics().velocity;
                for i in 0..6 {
                    let diff = (q[i] - q_prev[i]) / t;
                    worst_rec = worst_rec.max((rec[i] - v[i]).abs());
                    worst_diff = worst_diff.max((diff - v[i]).abs());
                }
            }
            q_prev = q;
            let v0 = plant.v.clone();
            for _ in 0..substeps {
                plant.step(&tau, &mut |_, _, _, _| false).expect("step");
            }
            worst_acc = worst_acc.max(((&plant.v - &v0) / t).amax());
        }
        assert!(
            worst_acc > 1.0,
            "the test needs real accelerations: {worst_acc} rad/s²"
        );
        assert!(
            worst_diff > 1e-2,
            "the position difference lags: {worst_diff} rad/s"
        );
        // The observer integrates with 0.5 ms steps, the plant with 0.1 ms: what is left is
        // that integration error.
        assert!(
            worst_rec < 1e-3 * worst_diff,
            "scale {scale}: reconstructed {worst_rec} rad/s off, the difference {worst_diff}"
        );
    }
}

#[test]
fn with_a_push_on_the_tool_the_observer_needs_the_wrench_estimate() {
    // The exact model, no noise; the environment pushes the tool with a constant wrench.
    // Told the wrench (as the drives' counter-wrench ŵ = −F, which the law also feeds
    // forward), the discrete design's observer reconstructs the velocity to integration
    // accuracy; without it, its model reads the unbalanced drive torque as acceleration and
    // is off by about (T/2) M⁻¹ Jᵀ F.
    let (m, tcp, gains) = rv4f_suited();
    let (t, substeps) = (7.1e-3, 71);
    let push = nalgebra::Vector6::new(60.0, -40.0, 30.0, 1.0, -1.5, 0.5);
    let counter = -push;
    let bodies = m.body_inertias().to_vec();
    let (damping, coulomb): (Vec<f64>, Vec<f64>) =
        m.joints().iter().map(|j| (j.damping, j.friction)).unzip();
    let joint = m.frame(tcp).parent.expect("tcp on a joint").0;
    let mut worst = [0.0f64; 2];
    for (case, told) in [false, true].into_iter().enumerate() {
        let (mut ctl, mut plant) = discrete_rig(&m, tcp, &gains, t, substeps);
        plant.v = DVector::from_vec(vec![0.1, -0.05, 0.08, 0.1, -0.1, 0.15]);
        let mut kin = Data::new(&m);
        forward_kinematics_with_velocity(&m, &mut kin, &RV4F_START, &[0.0; 6]).expect("fk");
        let reference = rac_control::TaskReference::hold(*kin.world_from_frame(tcp));
        // The push at the tool point, in the tool joint's frame.
        let mut fext = |_: &Model, k: &Data, _: f64, out: &mut [Force]| {
            let x = k.world_from_joint(joint);
            let p = k.world_from_frame(tcp).translation;
            let r = x.rotation.transpose();
            let f = r * push.fixed_rows::<3>(0);
            let arm = r * (p - x.translation);
            let n = r * push.fixed_rows::<3>(3) + arm.cross(&f);
            out[joint] += Force::new(f, n);
            true
        };
        for tick in 0..6 {
            let q = plant.q.clone();
            let v = plant.v.clone();
            let measured = if tick == 0 {
                v.clone()
            } else {
                DVector::zeros(6)
            };
            let source = rac_control::ModelSource::Estimated {
                bodies: &bodies,
                damping: &damping,
                coulomb: &coulomb,
                wrench: told.then_some(&counter),
            };
            let tau = ctl
                .step(q.as_slice(), measured.as_slice(), &reference, source)
                .expect("tick")
                .clone();
            if tick > 0 {
                let rec = ctl.diagnostics().velocity;
                for i in 0..6 {
                    worst[case] = worst[case].max((rec[i] - v[i]).abs());
                }
            }
            for _ in 0..substeps {
                plant.step(&tau, &mut fext).expect("step");
            }
        }
    }
    let [without, with] = worst;
    // Told, what is left is the Jacobian held at the last tick's pose over the period (the
    // joints move by ~1e-3 rad in it, and the light wrist joints feel that part of Jᵀ F):
    // a few 1e-3 rad/s, against the better part of 1 rad/s when not told (measured: 2.3e-3
    // and 0.87).
    assert!(with < 5e-3, "told the wrench: {with} rad/s off");
    assert!(
        without > 100.0 * with,
        "not told: {without} rad/s off (told: {with})"
    );
}

#[test]
fn an_intruder_move_that_does_not_fit_its_robot_is_a_config_error() {
    // A move with the wrong number of joints would index past the intruder's state, and a
    // non-finite one would place its shapes at NaN: both are refused before the run starts.
    let truth = model("rv4f.urdf");
    let mut sc = quick_scenario(Law::RobustAdaptive(suited(1e-3)), 1e-3, 0.2, 5);
    let at = match &sc.tracking {
        Tracking::Tool { path, .. } => path.sample(0.1).pose.translation,
        Tracking::Joint { .. } => unreachable!(),
    };
    let good = paper_intruder(&truth, "tcp", &at, 0.1, 0.01).expect("intruder");
    sc.intruder = Some(good.clone());
    assert!(Simulation::new(&sc).is_ok());
    let mut short = good.clone();
    short.moves[0].to.pop();
    sc.intruder = Some(short);
    assert!(matches!(Simulation::new(&sc), Err(Error::Config(_))));
    let mut nan = good.clone();
    nan.moves[0].from[2] = f64::NAN;
    sc.intruder = Some(nan);
    assert!(matches!(Simulation::new(&sc), Err(Error::Config(_))));
    let mut backwards = good;
    backwards.moves[0].t1 = backwards.moves[0].t0 - 1.0;
    sc.intruder = Some(backwards);
    assert!(matches!(Simulation::new(&sc), Err(Error::Config(_))));
}

#[test]
fn refined_steps_are_at_most_the_contact_step_and_at_least_four() {
    // The Rosenbrock–W plant's 1 ms step: eight pieces; RK4's former 0.5 ms: four (as before);
    // the 7.1 ms period's 0.8875 ms steps: eight of 0.111 ms; a step ten times finer keeps
    // four, ten times finer pieces.
    for (dt, pieces) in [
        (1e-3, 8),
        (5e-4, 4),
        (7.1e-3 / 8.0, 8),
        (1e-4, 4),
        (2e-3, 16),
    ] {
        assert_eq!(contact_pieces(dt), pieces, "dt {dt}");
        assert!(dt / pieces as f64 <= CONTACT_STEP * (1.0 + 1e-9));
    }
    // Not a number or not positive: the least refinement, never a panic or zero pieces.
    for dt in [f64::NAN, 0.0, -1.0, f64::INFINITY] {
        assert_eq!(contact_pieces(dt), CONTACT_REFINEMENT, "dt {dt}");
    }
}

/// A tool path's joint reference computed ahead and shared: the run that copies it records
/// exactly what the run that solves the IK itself records.
#[test]
fn a_shared_joint_reference_gives_the_run_bit_for_bit() {
    let mut sc = quick_scenario(Law::RobustAdaptive(suited(1e-3)), 1e-3, 0.6, 3);
    let solved = run(&sc).expect("run");
    let reference = JointReference::of(&sc).expect("reference");
    assert_eq!(reference.ticks(), 600);
    assert_eq!(reference.positions(), &solved.q_ref[..]);
    sc.joint_reference = Some(reference.clone());
    let copied = run(&sc).expect("run with the reference");
    assert_eq!(copied.to_csv(), solved.to_csv());
    // A clone shares the positions (one allocation for every run of a study).
    assert!(std::ptr::eq(
        reference.positions().as_ptr(),
        sc.joint_reference
            .as_ref()
            .map_or(std::ptr::null(), |r| r.positions().as_ptr())
    ));
}

/// A joint reference that belongs to another scenario is refused with an error that says
/// what differs, and nothing runs.
#[test]
fn a_joint_reference_of_another_scenario_is_refused() {
    let sc = quick_scenario(Law::RobustAdaptive(suited(1e-3)), 1e-3, 0.3, 3);
    let reference = JointReference::of(&sc).expect("reference");
    let refused = |other: &Scenario, what: &str| {
        let mut other = other.clone();
        other.joint_reference = Some(reference.clone());
        let err = Simulation::new(&other).expect_err("refused").to_string();
        assert!(err.contains(what), "{what}: {err}");
        assert!(reference.belongs_to(&other).is_err());
    };
    refused(
        &quick_scenario(Law::RobustAdaptive(suited(2e-3)), 2e-3, 0.3, 3),
        "period",
    );
    refused(
        &quick_scenario(Law::RobustAdaptive(suited(1e-3)), 1e-3, 0.4, 3),
        "ticks",
    );
    let mut moved = sc.clone();
    moved.q0[0] += 1e-3;
    refused(&moved, "start");
    let mut path = sc.clone();
    if let Tracking::Tool { path, .. } = &mut path.tracking {
        path.start.x += 1e-3;
    }
    refused(&path, "tool path");
    // The same inputs on a robot whose forearm is 1 mm longer: the tool is elsewhere.
    let urdf = std::fs::read_to_string(format!(
        "{}/../../models/rv4f.urdf",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("urdf");
    let longer = urdf.replacen(
        r#"<origin xyz="0 0 0.275" rpy="0 0 0"/>"#,
        r#"<origin xyz="0 0 0.276" rpy="0 0 0"/>"#,
        1,
    );
    assert_ne!(longer, urdf);
    let mut robot = sc.clone();
    robot.truth = Model::from_urdf_str(&longer).expect("longer forearm");
    refused(&robot, "another robot");
    // Its own scenario takes it, and a joint-tracking scenario takes none.
    assert!(reference.belongs_to(&sc).is_ok());
    let mut joint = sc.clone();
    joint.tracking = Tracking::Joint {
        trajectory: FourierTrajectory {
            omega: 1.0,
            centre: sc.q0.clone(),
            sin: vec![vec![0.0]; 6],
            cos: vec![vec![0.0]; 6],
        },
        kp: 100.0,
        kd: 20.0,
    };
    refused(&joint, "joint trajectory");
}

/// The narrow phase's kept scratch answers exactly as parry's own query, which builds a new
/// EPA every call: for cylinders, boxes and capsules (GJK and EPA with the scratch), balls
/// (parry's dispatcher), penetrating, touching within the prediction and apart, with one
/// scratch reused across all of them in an interleaved order.
#[test]
fn the_narrow_phase_scratch_gives_parrys_contacts_bit_for_bit() {
    use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, SharedShape};
    let shapes = [
        SharedShape::new(Cylinder::new(0.04, 0.03)),
        SharedShape::new(Cylinder::new(0.13, 0.045)),
        SharedShape::new(Cuboid::new(glamx::DVec3::new(0.02, 0.05, 0.03))),
        SharedShape::new(Capsule::new_y(0.05, 0.02)),
        SharedShape::new(Ball::new(0.03)),
    ];
    let pose = |x: f64, y: f64, z: f64, angle: f64| -> parry3d_f64::math::Pose {
        let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 0.5));
        nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(x, y, z),
            nalgebra::UnitQuaternion::from_axis_angle(&axis, angle),
        )
        .into()
    };
    let bits = |c: &parry3d_f64::query::Contact| {
        [
            c.point1.x,
            c.point1.y,
            c.point1.z,
            c.point2.x,
            c.point2.y,
            c.point2.z,
            c.normal1.x,
            c.normal1.y,
            c.normal1.z,
            c.normal2.x,
            c.normal2.y,
            c.normal2.z,
            c.dist,
        ]
        .map(f64::to_bits)
    };
    let mut narrow = NarrowPhase::default();
    let (mut penetrating, mut apart, mut none) = (0, 0, 0);
    for step in 0..400 {
        let k = step as f64;
        let (i, j) = (step % shapes.len(), (step / shapes.len()) % shapes.len());
        let p1 = pose(
            0.01 * (k * 0.37).sin(),
            0.0,
            0.02 * (k * 0.11).cos(),
            0.3 * k,
        );
        // From deep overlap out to beyond the prediction.
        let gap = 0.12 * ((k * 0.173).sin() + 0.6);
        let p2 = pose(gap, 0.01 * (k * 0.29).cos(), 0.005 * k.sin(), -0.7 * k);
        let prediction = if step % 3 == 0 { 0.05 } else { 0.0 };
        let (g1, g2) = (shapes[i].as_ref(), shapes[j].as_ref());
        let want =
            parry3d_f64::query::contact(&p1, g1, &p2, g2, prediction).expect("parry has the pair");
        let got = narrow.contact(&p1, g1, &p2, g2, prediction);
        match (&want, &got) {
            (Some(w), Some(g)) => {
                assert_eq!(bits(w), bits(g), "step {step}: shapes {i} and {j}");
                if w.dist < 0.0 {
                    penetrating += 1;
                } else {
                    apart += 1;
                }
            }
            (None, None) => none += 1,
            _ => panic!("step {step}: parry {want:?}, scratch {got:?}"),
        }
    }
    // Every kind of answer was exercised.
    assert!(
        penetrating > 50 && apart > 10 && none > 50,
        "{penetrating} {apart} {none}"
    );
}

/// A pose of parry's from a rotation and a translation.
fn parry_pose(x: &Se3) -> parry3d_f64::math::Pose {
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(
        &nalgebra::Rotation3::from_matrix_unchecked(x.rotation),
    );
    nalgebra::Isometry3::from_parts(nalgebra::Translation3::from(x.translation), q).into()
}

/// The overlap of two cylinders (parry's: along their local y) along the unit direction `n`,
/// `h_A(n) + h_B(−n)` from their support functions: how far B must move along `n` to part.
fn overlap(
    xa: &Se3,
    a: &parry3d_f64::shape::Cylinder,
    xb: &Se3,
    b: &parry3d_f64::shape::Cylinder,
    n: &Vector3<f64>,
) -> f64 {
    let support = |x: &Se3, c: &parry3d_f64::shape::Cylinder, n: &Vector3<f64>| {
        let along = x.rotation.column(1).dot(n);
        x.translation.dot(n) + c.half_height * along.abs() + c.radius * (1.0 - along * along).sqrt()
    };
    support(xa, a, n) + support(xb, b, &-n)
}

/// The side-to-rim contact solved directly (`side_rim_contact`) against parry's EPA, on 400
/// random pairs of the RV-4F's cylinder sizes in which one's rim dips 0.1–4 mm into the
/// other's side at a known point and normal: it finds that contact (depth to 1e-12 m, normal
/// to 1e-9) from a guess 0.05 rad off, agrees with EPA within EPA's own truncation (EPA's
/// polytope lies inside the shapes' Minkowski difference, so its depth is a lower bound that
/// the direct answer may exceed by a hair), and declines what is not such a contact.
#[test]
fn the_direct_side_to_rim_contact_is_epas_answer_and_declines_the_rest() {
    use parry3d_f64::shape::Cylinder;
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let unit = |rng: &mut rand_chacha::ChaCha8Rng| loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if let Some(u) = v.try_normalize(1e-3).filter(|_| v.norm() <= 1.0) {
            return u;
        }
    };
    // A cylinder pose with its (parry) y axis along `axis`, turned about it by `spin`.
    let placed = |axis: &Vector3<f64>, spin: f64, at: Vector3<f64>| {
        let to = nalgebra::Rotation3::rotation_between(&Vector3::y(), axis).unwrap_or_else(|| {
            nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        let turn = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), spin);
        Se3::new(*(to * turn).matrix(), at)
    };
    let (mut accepted, mut worst_epa) = (0, 0.0f64);
    let total = 400;
    for case in 0..total {
        let side = Cylinder::new(rng.random_range(0.04..0.16), rng.random_range(0.03..0.085));
        let rim = Cylinder::new(rng.random_range(0.01..0.13), rng.random_range(0.03..0.06));
        let s = unit(&mut rng);
        let xs = placed(
            &s,
            rng.random_range(0.0..6.0),
            Vector3::new(
                rng.random_range(-0.1..0.1),
                rng.random_range(-0.1..0.1),
                0.3,
            ),
        );
        let u = unit(&mut rng).cross(&s).normalize();
        let t = rng.random_range(-0.8..0.8) * side.half_height;
        let depth = rng.random_range(1e-4..4e-3);
        // The rim's axis at β = ρ·u of 0.2–0.9 in size, either sign; its deepest point
        // `depth` inside the side at axial position `t`.
        let beta: f64 = rng.random_range(0.2..0.9) * if case % 2 == 0 { 1.0 } else { -1.0 };
        let across = unit(&mut rng).cross(&u).normalize();
        let rho = u * beta + across * (1.0 - beta * beta).sqrt();
        let w = (1.0 - beta * beta).sqrt();
        let deepest = xs.translation + s * t + u * (side.radius - depth);
        let centre =
            deepest + rho * (rim.half_height * beta.signum()) - (rho * beta - u) * (rim.radius / w);
        let xr = placed(&rho, rng.random_range(0.0..6.0), centre);
        let guess = (u + unit(&mut rng) * 0.05).normalize();
        let epa = parry3d_f64::query::contact(&parry_pose(&xs), &side, &parry_pose(&xr), &rim, 0.0)
            .expect("parry has the pair")
            .expect("they penetrate");
        let Some(c) = side_rim_contact((&xs, &side), (&xr, &rim), &guess) else {
            continue;
        };
        accepted += 1;
        assert!(
            (c.depth - depth).abs() < 1e-12,
            "case {case}: depth {} vs {depth}",
            c.depth
        );
        assert!(
            (c.normal - u).norm() < 1e-9,
            "case {case}: normal {:?} vs {u:?}",
            c.normal
        );
        assert!((c.on_rim - deepest).norm() < 1e-10, "case {case}");
        assert!((c.on_side - c.on_rim - c.normal * c.depth).norm() < 1e-15);
        let epa_depth = -epa.dist;
        let epa_normal = Vector3::new(epa.normal1.x, epa.normal1.y, epa.normal1.z);
        assert!(
            epa_depth <= c.depth + 1e-15 && c.depth - epa_depth < 1e-8,
            "case {case}: EPA depth {epa_depth} vs {}",
            c.depth
        );
        // No direction EPA found overlaps less than the direct answer's.
        assert!(overlap(&xs, &side, &xr, &rim, &epa_normal) >= c.depth - 1e-15);
        assert!((epa_normal - c.normal).norm() < 1e-3, "case {case}");
        worst_epa = worst_epa.max(c.depth - epa_depth);

        // What it must decline, from the same pair moved: the rim past the end of the side,
        // the rim's cylinder apart from the side's, a cap lying flat on the side (ρ = u: its
        // deepest point is not unique).
        let shifted = |by: Vector3<f64>| Se3::new(xr.rotation, xr.translation + by);
        let beyond = shifted(s * (side.half_height - t + 0.01));
        assert_eq!(
            side_rim_contact((&xs, &side), (&beyond, &rim), &guess),
            None
        );
        let apart = shifted(u * (depth + 1e-3));
        assert_eq!(side_rim_contact((&xs, &side), (&apart, &rim), &guess), None);
        let flat = placed(&u, 0.0, deepest + u * rim.half_height);
        assert_eq!(side_rim_contact((&xs, &side), (&flat, &rim), &guess), None);
    }
    // Nearly every constructed contact is taken (the rest go to parry in the simulator).
    assert!(accepted >= total * 9 / 10, "{accepted} of {total}");
    assert!(worst_epa < 1e-8, "{worst_epa}");
}

/// The direct side-to-rim contact declines what it cannot stand behind: a non-finite pose or
/// guess, a zero guess, and a guess along the side's axis (no direction on the circle).
#[test]
fn the_direct_contact_declines_non_finite_and_degenerate_input() {
    use parry3d_f64::shape::Cylinder;
    let (side, rim) = (Cylinder::new(0.1, 0.05), Cylinder::new(0.04, 0.03));
    let xs = Se3::identity();
    // The rim's cylinder tilted, its lowest point 1 mm inside the side (along +x).
    let tilt = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.6);
    let xr = Se3::new(*tilt.matrix(), Vector3::new(0.05 + 0.03, 0.0, 0.0));
    let guess = Vector3::x();
    let good = side_rim_contact((&xs, &side), (&xr, &rim), &guess);
    assert!(good.is_some_and(|c| c.depth > 0.0 && c.depth.is_finite()));
    let mut bad = xr;
    bad.translation.y = f64::NAN;
    assert_eq!(side_rim_contact((&xs, &side), (&bad, &rim), &guess), None);
    bad.translation.y = f64::INFINITY;
    assert_eq!(side_rim_contact((&xs, &side), (&bad, &rim), &guess), None);
    let mut spun = xs;
    spun.rotation[(0, 1)] = f64::NAN; // the (parry) axis
    assert_eq!(side_rim_contact((&spun, &side), (&xr, &rim), &guess), None);
    for g in [
        Vector3::new(f64::NAN, 0.0, 0.0),
        Vector3::zeros(),
        Vector3::y(), // the side's (parry) axis
    ] {
        assert_eq!(
            side_rim_contact((&xs, &side), (&xr, &rim), &g),
            None,
            "{g:?}"
        );
    }
}

#[test]
fn a_frame_placement_before_a_step_changes_nothing_and_goes_stale_with_the_state() {
    // `Plant::frame_placement` leaves the placements at `q` for the next step's first stage:
    // the same steps bit for bit as without it, and a `q` moved in between (or the payload
    // switched) is placed again, never read from before.
    let m = model("rv4f.urdf");
    let loaded = m
        .clone()
        .with_payload(
            m.frame_id("tcp").expect("tcp"),
            &Inertia::new(
                2.0,
                Vector3::new(0.0, 0.0, 0.05),
                nalgebra::Matrix3::identity() * 1e-3,
            ),
        )
        .expect("payload");
    let tcp = m.frame_id("tcp").expect("tcp");
    let q0 = [0.2, 0.4, 1.2, 0.3, 0.8, 0.1];
    let tau = DVector::from_column_slice(&[1.0, -2.0, 0.5, 0.1, 0.2, -0.1]);
    for integ in [
        Integrator::RosenbrockW,
        Integrator::Rk4,
        Integrator::SemiImplicitEuler,
    ] {
        let cfg = PlantConfig {
            integrator: integ,
            ..Default::default()
        };
        let mut plain = Plant::new(&m, &loaded, &q0, cfg.clone()).expect("plant");
        let mut placed = plain.clone();
        let mut kin = Data::new(&m);
        for k in 0..200 {
            // Now and then the payload switches, and the state is moved by hand.
            let carrying = (k / 50) % 2 == 1;
            let x = placed.frame_placement(tcp).expect("placement");
            // The placement is the kinematics' own.
            rac_kinematics::forward_kinematics(placed.model(), &mut kin, placed.q.as_slice())
                .expect("fk");
            assert_eq!(
                x,
                *kin.world_from_frame(tcp),
                "{integ:?}, step {k}: the placement"
            );
            if k % 37 == 5 {
                for p in [&mut plain, &mut placed] {
                    p.q[2] += 1e-3;
                }
            }
            if k % 50 == 49 {
                for p in [&mut plain, &mut placed] {
                    p.set_carrying(!carrying);
                }
            }
            plain.step(&tau, &mut |_, _, _, _| false).expect("step");
            placed.step(&tau, &mut |_, _, _, _| false).expect("step");
            assert!(
                plain
                    .q
                    .iter()
                    .zip(placed.q.iter())
                    .all(|(a, b)| a.to_bits() == b.to_bits())
                    && plain
                        .v
                        .iter()
                        .zip(placed.v.iter())
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{integ:?}, step {k}: the placed plant left the plain one"
            );
        }
        // A NaN state is refused and nothing is kept.
        placed.q[0] = f64::NAN;
        assert!(placed.frame_placement(tcp).is_err());
    }
}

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

#[test]
fn energy_drift_with_rk4_is_below_1e_6_joule_per_second() {
    for (file, q0) in [
        ("planar2.urdf", vec![0.3, -0.5]),
        ("rv4f.urdf", vec![0.2, 0.4, 1.2, 0.3, 0.8, 0.1]),
    ] {
        let m = model(file);
        let mut p = free_plant(&m, &q0, Integrator::Rk4, false);
        let zero = DVector::zeros(m.nv());
        let e0 = p.energy().expect("energy");
        let mut worst = 0.0f64;
        for _ in 0..4000 {
            p.step(&zero, &mut |_, _, _, _, _| {}).expect("step");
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

#[test]
fn friction_never_increases_energy() {
    let m = model("rv4f.urdf");
    for integ in [Integrator::Rk4, Integrator::SemiImplicitEuler] {
        let mut p = free_plant(&m, &[0.2, 0.4, 1.2, 0.3, 0.8, 0.1], integ, true);
        let zero = DVector::zeros(6);
        let mut e = p.energy().expect("energy");
        let e0 = e;
        for _ in 0..4000 {
            p.step(&zero, &mut |_, _, _, _, _| {}).expect("step");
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

#[test]
fn contact_force_grows_with_penetration_along_the_normal() {
    let m = model("rv4f.urdf");
    let body = CollisionBody::from_model(&m, 0.04);
    let q = rac_sim::RV4F_START;
    let mut kin = Data::new(&m);
    forward_kinematics_with_velocity(&m, &mut kin, &q, &[0.0; 6]).expect("fk");
    let tcp = m.frame_id("tcp").expect("tcp");
    let x = *kin.world_from_frame(tcp);
    // The gripper cylinder's axis is the tool z axis; approach it sideways along world +y.
    let centre = x.transform_point(&Vector3::new(0.0, 0.0, -0.03));
    let ball = obstacle(0.02);
    let ball_kin = {
        let mut k = Data::new(&ball);
        forward_kinematics_with_velocity(&ball, &mut k, &[], &[]).expect("fk");
        k
    };
    let ball_body = CollisionBody::from_model(&ball, 0.0);
    let cfg = ContactConfig::default();
    let mut last = 0.0;
    for depth in [-0.005, 0.001, 0.003, 0.006] {
        let at = Se3::new(
            nalgebra::Matrix3::identity(),
            centre + Vector3::new(0.0, 0.03 + 0.02 - depth, 0.0),
        );
        let other = OtherRobot {
            model: &ball,
            kin: &ball_kin,
            world_from_base: &at,
            body: &ball_body,
        };
        let mut out = vec![Force::zero(); 6];
        let r = contact_forces(&m, &kin, &body, &other, &cfg, &mut out);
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
        law,
        task: TaskSpaceConfig::default(),
        torque_limits: true,
        estimator: EstimatorChoice::None,
        path: cyc.path,
        q0: cyc.q0,
        payload: Some((payload, cyc.pick, cyc.release)),
        intruder: None,
        plant: PlantConfig::default(),
        sensors: SensorConfig::default(),
        control_period: period,
        duration,
        seed,
    }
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
fn robust_adaptive_tracks_pick_and_place_with_unknown_payload_at_least_twice_as_well_as_pd() {
    let g = suited(1e-3);
    let rms = |law: Law| {
        let r = run(&quick_scenario(law, 1e-3, 12.0, 3)).expect("run");
        assert!(r.diverged.is_none());
        (r.pos_err_mm.iter().map(|x| x * x).sum::<f64>() / r.len() as f64).sqrt()
    };
    let ra = rms(Law::RobustAdaptive(g.clone()));
    let pd = rms(Law::TaskPd {
        gains: g,
        gravity_compensation: true,
    });
    assert!(
        ra <= 0.5 * pd,
        "RMS tool error: robust adaptive {ra:.3} mm vs PD {pd:.3} mm"
    );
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

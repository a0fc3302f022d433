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
//!
//! `rv4f/contact_query/*`: the penetration of the RV-4F's forearm cylinder (radius 6 cm,
//! 32 cm long) by the rim of the other robot's tool cylinder (radius 3 cm, 6 cm long), 2 mm
//! deep, tilted, as in the paper cycle's collision: parry's GJK and EPA on the simulator's
//! kept scratch (`epa`), and the direct side-to-rim solution from a normal 0.01 rad off
//! (`direct`, what the later stages of a plant step take).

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
                plant
                    .step(&tau, &mut |_, _, _, _| false)
                    .expect("plant step");
            })
        });
    }
    g.finish();
}

fn contact_query(c: &mut Criterion) {
    use rac_sim::nalgebra::{Rotation3, Vector3};
    use rac_sim::parry3d_f64::shape::Cylinder;
    use rac_sim::{NarrowPhase, Se3, side_rim_contact};
    let (side, rim) = (Cylinder::new(0.16, 0.06), Cylinder::new(0.03, 0.03));
    let xs = Se3::identity();
    // The rim cylinder's axis 0.5 rad off the side's normal +x; its deepest point 2 mm in.
    let (u, beta) = (Vector3::x(), 0.5f64.cos());
    let rho = Vector3::new(beta, 0.0, (1.0 - beta * beta).sqrt());
    let w = (1.0 - beta * beta).sqrt();
    let deepest = Vector3::new(0.06 - 2e-3, 0.05, 0.0);
    let centre = deepest + rho * rim.half_height - (rho * beta - u) * (rim.radius / w);
    let to_rho = Rotation3::rotation_between(&Vector3::y(), &rho).expect("rotation");
    let xr = Se3::new(*to_rho.matrix(), centre);
    let pose = |x: &Se3| -> rac_sim::parry3d_f64::math::Pose {
        let q = rac_sim::nalgebra::UnitQuaternion::from_rotation_matrix(
            &Rotation3::from_matrix_unchecked(x.rotation),
        );
        rac_sim::nalgebra::Isometry3::from_parts(x.translation.into(), q).into()
    };
    let (ps, pr) = (pose(&xs), pose(&xr));
    let guess = Vector3::new(1.0, 0.0, 0.01).normalize();
    let mut narrow = NarrowPhase::default();
    let epa = narrow
        .contact(&ps, &side, &pr, &rim, 0.0)
        .expect("they penetrate");
    let direct = side_rim_contact((&xs, &side), (&xr, &rim), &guess).expect("side to rim");
    assert!((direct.depth - 2e-3).abs() < 1e-12 && (-epa.dist - 2e-3).abs() < 1e-8);
    let mut g = c.benchmark_group("rv4f/contact_query");
    g.bench_function("epa", |b| {
        b.iter(|| narrow.contact(&ps, &side, &pr, &rim, 0.0).expect("contact"))
    });
    g.bench_function("direct", |b| {
        b.iter(|| side_rim_contact((&xs, &side), (&xr, &rim), &guess).expect("contact"))
    });
    g.finish();
}

criterion_group!(benches, sim, plant_step, contact_query);
criterion_main!(benches);

//! Joint-space and task-space dynamics: rac, with dynibo where it has the same operation.

mod common;

use std::hint::black_box;

use common::{dynibo_robot, subjects};
use criterion::{Criterion, criterion_group, criterion_main};
use rac_dynamics::{
    Data, TaskSpaceConfig, aba, coriolis_matrix, crba, gravity, joint_torque_regressor,
    mass_matrix_inverse, rnea, task_space,
};

fn dynamics(c: &mut Criterion) {
    for s in subjects() {
        let model = &s.model;
        let n = model.nv();
        let tip = model.frame_id(s.tip).expect("tip");
        let mut d = Data::new(model);
        let tau = rnea(model, &mut d, &s.q, &s.v, &s.a).expect("rnea").clone();
        let (mut robot, order) = match dynibo_robot(&s) {
            Some((r, order)) => (Some(r), order),
            None => (None, (0..n).collect()),
        };
        let pick = |x: &[f64]| order.iter().map(|&i| x[i]).collect::<Vec<f64>>();
        let (dq, dv, da, dtau) = (pick(&s.q), pick(&s.v), pick(&s.a), pick(tau.as_slice()));
        let mut out = vec![0.0; n];
        let mut out_m = vec![0.0; n * n];

        let mut g = c.benchmark_group(format!("{}/rnea", s.name));
        g.bench_function("rac", |b| {
            b.iter(|| {
                rnea(model, &mut d, black_box(&s.q), &s.v, &s.a).expect("rnea");
            })
        });
        if let Some(robot) = robot.as_mut() {
            g.bench_function("dynibo", |b| {
                b.iter(|| {
                    robot
                        .inverse_dynamics(black_box(&dq), &dv, &da, &[], &mut out)
                        .expect("id")
                })
            });
        }
        g.finish();
        let mut g = c.benchmark_group(format!("{}/gravity", s.name));
        g.bench_function("rac", |b| {
            b.iter(|| {
                gravity(model, &mut d, black_box(&s.q)).expect("g");
            })
        });
        if let Some(robot) = robot.as_mut() {
            g.bench_function("dynibo", |b| {
                b.iter(|| robot.gravity(black_box(&dq), &[], &mut out).expect("g"))
            });
        }
        g.finish();
        let mut g = c.benchmark_group(format!("{}/crba", s.name));
        g.bench_function("rac", |b| {
            b.iter(|| {
                crba(model, &mut d, black_box(&s.q)).expect("crba");
            })
        });
        if let Some(robot) = robot.as_mut() {
            g.bench_function("dynibo", |b| {
                b.iter(|| robot.mass_matrix(black_box(&dq), &mut out_m).expect("M"))
            });
        }
        g.finish();
        let mut g = c.benchmark_group(format!("{}/coriolis", s.name));
        g.bench_function("rac", |b| {
            b.iter(|| {
                coriolis_matrix(model, &mut d, black_box(&s.q), &s.v).expect("C");
            })
        });
        g.finish();
        let mut g = c.benchmark_group(format!("{}/aba", s.name));
        g.bench_function("rac", |b| {
            b.iter(|| {
                aba(model, &mut d, black_box(&s.q), &s.v, tau.as_slice()).expect("aba");
            })
        });
        if let Some(robot) = robot.as_mut() {
            g.bench_function("dynibo", |b| {
                b.iter(|| {
                    robot
                        .forward_dynamics(black_box(&dq), &dv, &dtau, &[], &mut out)
                        .expect("fd")
                })
            });
        }
        g.finish();
        let mut g = c.benchmark_group(format!("{}/minv", s.name));
        g.bench_function("rac", |b| {
            b.iter(|| {
                mass_matrix_inverse(model, &mut d, black_box(&s.q)).expect("minv");
            })
        });
        g.finish();
        let mut g = c.benchmark_group(format!("{}/regressor", s.name));
        g.bench_function("rac", |b| {
            b.iter(|| {
                joint_torque_regressor(model, &mut d, black_box(&s.q), &s.v, &s.a).expect("Y");
            })
        });
        g.finish();
        let mut g = c.benchmark_group(format!("{}/task_space_bundle", s.name));
        let cfg = TaskSpaceConfig::default();
        g.bench_function("rac", |b| {
            b.iter(|| {
                task_space(model, &mut d, tip, black_box(&s.q), &s.v, &cfg).expect("task");
            })
        });
        let exact = TaskSpaceConfig {
            exact_singular_values: true,
            ..cfg
        };
        g.bench_function("rac_exact_sigma", |b| {
            b.iter(|| {
                task_space(model, &mut d, tip, black_box(&s.q), &s.v, &exact).expect("task");
            })
        });
        g.finish();
    }
}

criterion_group!(benches, dynamics);
criterion_main!(benches);

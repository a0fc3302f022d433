//! Forward kinematics and frame Jacobian: rac vs k vs dynibo on the same URDFs and states.

mod common;

use std::hint::black_box;

use common::{dynibo_robot, subjects};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Matrix6xX;
use rac_kinematics::{Data, forward_kinematics, frame_jacobian, frame_jacobian_at};

fn kinematics(c: &mut Criterion) {
    for s in subjects() {
        let model = &s.model;
        let tip = model.frame_id(s.tip).expect("tip");
        let mut data = Data::new(model);
        let mut j = Matrix6xX::zeros(model.nv());
        let mut g = c.benchmark_group(format!("{}/forward_kinematics", s.name));
        g.bench_function("rac", |b| {
            b.iter(|| forward_kinematics(model, &mut data, black_box(&s.q)).expect("fk"))
        });
        // k: a serial chain from the tip; positions of its own joints.
        let chain = k::Chain::<f64>::from_urdf_file(&s.urdf).expect("k chain");
        let node = chain.find_link(s.tip).expect("k tip");
        let serial = k::SerialChain::from_end(node);
        let kq: Vec<f64> = serial
            .iter_joints()
            .map(|jn| s.q[model.joint_id(&jn.name).expect("joint").0])
            .collect();
        g.bench_function("k", |b| {
            b.iter(|| {
                serial.set_joint_positions_unchecked(black_box(&kq));
                black_box(serial.update_transforms());
            })
        });
        let (mut robot, dyn_in) = match dynibo_robot(&s) {
            Some((robot, order)) => {
                let dq: Vec<f64> = order.iter().map(|&i| s.q[i]).collect();
                let dtip = robot.link_id(s.tip).expect("dynibo tip");
                (Some(robot), Some((dq, dtip)))
            }
            None => (None, None),
        };
        if let (Some(robot), Some((dq, dtip))) = (robot.as_mut(), dyn_in.as_ref()) {
            let mut frames = vec![dynibo::Frame::identity(); robot.link_count()];
            g.bench_function("dynibo_all_links", |b| {
                b.iter(|| {
                    robot
                        .forward_kinematics_all(black_box(dq), &mut frames)
                        .expect("fk")
                })
            });
            g.bench_function("dynibo_tip", |b| {
                b.iter(|| black_box(robot.forward_kinematics(black_box(dq), *dtip).expect("fk")))
            });
        }
        g.finish();

        let mut g = c.benchmark_group(format!("{}/fk_and_jacobian", s.name));
        // As Pinocchio's `computeFrameJacobian`: the joints and the tip, no other frame.
        g.bench_function("rac", |b| {
            b.iter(|| frame_jacobian_at(model, &mut data, black_box(&s.q), tip, &mut j).expect("J"))
        });
        // Every joint and frame placed first, then the Jacobian.
        g.bench_function("rac_all_frames", |b| {
            b.iter(|| {
                forward_kinematics(model, &mut data, black_box(&s.q)).expect("fk");
                frame_jacobian(model, &data, tip, &mut j).expect("J");
            })
        });
        g.bench_function("k", |b| {
            b.iter(|| {
                serial.set_joint_positions_unchecked(black_box(&kq));
                serial.update_transforms();
                black_box(k::jacobian(&serial));
            })
        });
        if let (Some(robot), Some((dq, dtip))) = (robot.as_mut(), dyn_in.as_ref()) {
            let mut dj = vec![0.0; 6 * robot.generalized_count()];
            g.bench_function("dynibo", |b| {
                b.iter(|| robot.jacobian(black_box(dq), *dtip, &mut dj).expect("J"))
            });
        }
        g.finish();
    }
}

criterion_group!(benches, kinematics);
criterion_main!(benches);

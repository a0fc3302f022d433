//! No heap allocation inside any algorithm after `Data::new` (counting allocator).

use nalgebra::Matrix6xX;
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

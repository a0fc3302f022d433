//! # rac-kinematics
//!
//! Spatial algebra, URDF loading into an immutable [`Model`], forward kinematics, frame
//! Jacobians and their time variation, for fixed-base arms.
//!
//! ```
//! use rac_kinematics::{Data, Model, forward_kinematics, frame_jacobian};
//! use rac_kinematics::nalgebra::Matrix6xX;
//!
//! let urdf = r#"<robot name="two_link">
//!   <link name="base"/>
//!   <link name="l1"><inertial><mass value="1"/><origin xyz="0.5 0 0"/>
//!     <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
//!   <link name="tip"/>
//!   <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
//!     <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
//!   <joint name="tool" type="fixed"><parent link="l1"/><child link="tip"/>
//!     <origin xyz="1 0 0"/></joint>
//! </robot>"#;
//! let model = Model::from_urdf_str(urdf)?;
//! let mut data = Data::new(&model);
//! let tip = model.frame_id("tip")?;
//! forward_kinematics(&model, &mut data, &[std::f64::consts::FRAC_PI_2])?;
//! let p = data.world_from_frame(tip).translation;
//! assert!((p.y - 1.0).abs() < 1e-12);
//! let mut j = Matrix6xX::zeros(model.nv());
//! frame_jacobian(&model, &data, tip, &mut j)?;
//! assert!((j[(0, 0)] + 1.0).abs() < 1e-12); // ẋ = -ω·y
//! # Ok::<(), rac_kinematics::Error>(())
//! ```
//!
//! ## Conventions
//! Six-vectors are `[linear; angular]`; Jacobians are world-aligned at the frame origin
//! (Pinocchio's `LOCAL_WORLD_ALIGNED`). Joint order is the depth-first order of the URDF
//! tree with children in file order. Fixed joints are merged into their parent body and
//! their child links stay addressable as frames. See `docs/conventions.md`.
//!
//! ## Limitations / ignored URDF fields
//! Floating, planar and spherical joints are rejected. Mimic joints load as independent
//! joints (with a warning) or locked, see [`LoadOptions`]. `<visual>`, materials,
//! transmissions, Gazebo tags, calibration, safety controllers and URDF 1.2
//! acceleration/jerk limits are ignored. A zero `effort` or `velocity` limit means
//! "unlimited". Mesh files are resolved only on request ([`MeshResolver`]).

mod error;
mod kinematics;
mod model;
pub mod spatial;
mod urdf;

pub use error::{Error, check_finite, check_vector};
pub use kinematics::{
    Data, check_frame, forward_kinematics, forward_kinematics_unchecked,
    forward_kinematics_with_velocity, frame_acceleration_bias, frame_acceleration_bias_unchecked,
    frame_jacobian, frame_jacobian_at, frame_jacobian_time_variation,
    frame_jacobian_time_variation_unchecked, frame_jacobian_unchecked, frame_placement,
    frame_velocity, joint_placements_unchecked, local_placements_unchecked, velocities_unchecked,
};
pub use model::{
    Axis, Collision, Frame, FrameId, Joint, JointId, JointLimits, JointType, Mimic, Model, Shape,
};
/// The linear-algebra crate of every vector and matrix in this API (so that a user needs no
/// direct dependency, and no version of it that could differ).
pub use nalgebra;
pub use spatial::{Force, Inertia, Motion, Se3, check_inertia};
pub use urdf::{LoadOptions, MAX_URDF_BYTES, MAX_URDF_DEPTH, MeshResolver, MimicPolicy};

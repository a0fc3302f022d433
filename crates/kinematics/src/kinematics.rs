//! Forward kinematics, frame Jacobians and the Jacobian's time variation.
//!
//! Every algorithm takes the immutable [`Model`] and writes into a [`Data`] allocated once
//! by [`Data::new`]; none allocates.

use nalgebra::{Matrix6xX, Vector3, Vector6};

use crate::error::{Error, check_vector};
use crate::model::{
    FrameId, JointId, JointType, Model, joint_placement, rotate_axis, rotate_columns,
};
use crate::spatial::Se3;

/// The kinematic workspace of one [`Model`]: joint and frame placements, world joint axes,
/// body velocities. Allocated once; the algorithms overwrite it.
#[derive(Clone, Debug)]
pub struct Data {
    local: Vec<Se3>,
    world: Vec<Se3>,
    /// The placements of the frames FK composes (a frame on its joint's frame reads
    /// `world` instead, a frame of the base is constant and written once, in [`Data::new`]).
    frames: Vec<Se3>,
    /// For each frame, the joint whose frame it is, or `usize::MAX`.
    frame_joint: Vec<usize>,
    /// The model this workspace was built for ([`Data::check`]).
    model_uid: u64,
    axes: Vec<Vector3<f64>>,
    omega: Vec<Vector3<f64>>,
    origin_velocity: Vec<Vector3<f64>>,
    has_velocity: bool,
    /// The world placements, frames and axes belong to the last `q` (false after
    /// [`local_placements_unchecked`]).
    world_valid: bool,
    /// The frame placements belong to the last `q` (false after
    /// [`joint_placements_unchecked`] and [`local_placements_unchecked`]).
    frames_valid: bool,
    /// `sin q_i`, `cos q_i` of the last `q`'s revolute joints (slot `model.trig_slot[i]`),
    /// padded to a multiple of [`LANES`].
    sin: Vec<f64>,
    cos: Vec<f64>,
}

/// How many sines and cosines [`sin_cos_all`] computes at once.
const LANES: usize = 8;

/// `sin` and `cos` of the revolute joints' positions ([`Model::revolute`]'s packing) into
/// `sin`, `cos` (padded to a multiple of [`LANES`]), eight at a time: `wide`'s vectorised
/// sin_cos (Agner Fog's vector class library's reduction and polynomials; within 2 ulp of
/// libm for |q| ≤ 1e3 rad, the plausible range, as the test below checks), a fraction of the
/// cost of eight libm calls. A prismatic joint takes no slot (a 7-joint arm with two finger
/// slides needs one batch, not two).
#[inline]
fn sin_cos_all(model: &Model, q: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    sin_cos_gathered(&model.revolute, q, sin, cos);
}

/// `sin q[joints[k]]`, `cos q[joints[k]]` into slot `k` of `sin`, `cos`, eight at a time.
#[inline]
fn sin_cos_gathered(joints: &[usize], q: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    for (k, chunk) in joints.chunks(LANES).enumerate() {
        // Lane by lane from the positions (zero past the chunk's end): built in registers,
        // where a loop storing into an array that the vector then loads whole would make
        // the load wait for the stores to reach the cache.
        let x: [f64; LANES] = std::array::from_fn(|l| chunk.get(l).map_or(0.0, |&j| q[j]));
        let (s, c) = wide::f64x8::from(x).sin_cos();
        sin[k * LANES..(k + 1) * LANES].copy_from_slice(&s.to_array());
        cos[k * LANES..(k + 1) * LANES].copy_from_slice(&c.to_array());
    }
}

impl Data {
    /// Allocates the workspace for `model`.
    pub fn new(model: &Model) -> Self {
        let n = model.nv();
        Self {
            local: vec![Se3::identity(); n],
            world: vec![Se3::identity(); n],
            frames: model
                .frames()
                .iter()
                .map(|f| match f.parent {
                    None => f.joint_from_frame,
                    Some(_) => Se3::identity(),
                })
                .collect(),
            frame_joint: model
                .frames()
                .iter()
                .enumerate()
                .map(|(k, f)| match f.parent {
                    Some(j) if model.frame_is_joint[k] => j.0,
                    _ => usize::MAX,
                })
                .collect(),
            model_uid: model.uid,
            axes: vec![Vector3::zeros(); n],
            omega: vec![Vector3::zeros(); n],
            origin_velocity: vec![Vector3::zeros(); n],
            has_velocity: false,
            world_valid: true,
            frames_valid: true,
            sin: vec![0.0; model.revolute.len().div_ceil(LANES) * LANES],
            cos: vec![0.0; model.revolute.len().div_ceil(LANES) * LANES],
        }
    }

    /// Placement of joint `j`'s frame in its parent joint's frame, at the last `q`.
    #[inline]
    pub fn parent_from_joint(&self, j: usize) -> &Se3 {
        &self.local[j]
    }

    /// World placement of joint `j`'s frame, at the last `q`.
    #[inline]
    pub fn world_from_joint(&self, j: usize) -> &Se3 {
        debug_assert!(
            self.world_valid,
            "world placements read after local_placements_unchecked"
        );
        &self.world[j]
    }

    /// World placement of frame `f`, at the last `q`.
    #[inline]
    pub fn world_from_frame(&self, f: FrameId) -> &Se3 {
        debug_assert!(
            self.frames_valid,
            "frame placements read after joint_placements_unchecked or local_placements_unchecked"
        );
        self.frame(f.0)
    }

    /// Frame `k`'s world placement (no validity check).
    #[inline]
    fn frame(&self, k: usize) -> &Se3 {
        match self.frame_joint[k] {
            usize::MAX => &self.frames[k],
            j => &self.world[j],
        }
    }

    /// Every joint's world placement ([`Data::world_from_joint`] for each), at the last `q`:
    /// for a loop over the joints that indexes the slice without a check per joint.
    #[inline]
    pub fn world_from_joints(&self) -> &[Se3] {
        debug_assert!(
            self.world_valid,
            "world placements read after local_placements_unchecked"
        );
        &self.world
    }

    /// Every joint's unit axis in world coordinates ([`Data::world_axis`] for each), at the
    /// last `q`.
    #[inline]
    pub fn world_axes(&self) -> &[Vector3<f64>] {
        debug_assert!(
            self.world_valid,
            "world placements read after local_placements_unchecked"
        );
        &self.axes
    }

    /// Joint `j`'s unit axis in world coordinates, at the last `q`.
    #[inline]
    pub fn world_axis(&self, j: usize) -> &Vector3<f64> {
        debug_assert!(
            self.world_valid,
            "world placements read after local_placements_unchecked"
        );
        &self.axes[j]
    }

    /// Angular velocity of body `j` in world axes (after [`forward_kinematics_with_velocity`]).
    #[inline]
    pub fn body_angular_velocity(&self, j: usize) -> &Vector3<f64> {
        &self.omega[j]
    }

    /// Velocity of joint `j`'s frame origin in world axes (after
    /// [`forward_kinematics_with_velocity`]).
    #[inline]
    pub fn joint_origin_velocity(&self, j: usize) -> &Vector3<f64> {
        &self.origin_velocity[j]
    }

    /// Checks that this workspace was built for `model` (as many joints and frames): the
    /// checked entry points call it, so a `Data` of another model is an error, not a panic.
    pub fn check(&self, model: &Model) -> Result<(), Error> {
        if self.world.len() != model.nv() || self.frames.len() != model.frames().len() {
            return Err(Error::DataMismatch {
                data_joints: self.world.len(),
                data_frames: self.frames.len(),
                model_joints: model.nv(),
                model_frames: model.frames().len(),
            });
        }
        if self.model_uid == model.uid || self.same_frame_layout(model) {
            Ok(())
        } else {
            Err(Error::DataOfAnotherModel {
                model: model.name().to_string(),
            })
        }
    }

    /// Whether this workspace's bookkeeping fits `model` (another model of the same size,
    /// e.g. the same URDF loaded twice): room for its revolute joints' sines and cosines, the
    /// same frames on joints, the same base frames.
    fn same_frame_layout(&self, model: &Model) -> bool {
        self.sin.len() >= model.revolute.len()
            && model
                .frames()
                .iter()
                .enumerate()
                .all(|(k, f)| match f.parent {
                    None => {
                        self.frame_joint[k] == usize::MAX && self.frames[k] == f.joint_from_frame
                    }
                    Some(j) if model.frame_is_joint[k] => self.frame_joint[k] == j.0,
                    Some(_) => self.frame_joint[k] == usize::MAX,
                })
    }

    /// Whether the last update computed velocities.
    #[inline]
    pub fn has_velocity(&self) -> bool {
        self.has_velocity
    }
}

/// [`forward_kinematics`] without the input checks, for composed hot paths.
///
/// Precondition: `data` passes [`Data::check`] for `model`, `q.len() == model.nq()` and every
/// entry finite (violations give wrong numbers or a panic on indexing, never undefined
/// behaviour).
#[inline]
pub fn forward_kinematics_unchecked(model: &Model, data: &mut Data, q: &[f64]) {
    joint_placements_unchecked(model, data, q);
    // Only the frames fixed to a joint's body at an offset: a frame on its joint's frame is
    // read from `world`, a frame of the base was set in `Data::new`.
    for &k in &model.composed_frames {
        let f = &model.frames()[k];
        let Some(j) = f.parent else { continue };
        let w = &data.world[j.0];
        data.frames[k] = if model.frame_rotation_identity[k] {
            Se3 {
                rotation: w.rotation,
                translation: w.transform_point(&f.joint_from_frame.translation),
            }
        } else {
            w.compose(&f.joint_from_frame)
        };
    }
    data.frames_valid = true;
}

/// [`forward_kinematics_unchecked`] without the frames: the joints' local and world
/// placements and world axes only, for an algorithm that reads no frame (CRBA, ABA, the
/// Coriolis matrix, the regressor — as Pinocchio's `forwardKinematics`, which leaves the
/// frames to `updateFramePlacements`). The frame placements keep their old values and must
/// not be read until the next [`forward_kinematics`] (debug builds assert it). Same
/// precondition.
#[inline]
pub fn joint_placements_unchecked(model: &Model, data: &mut Data, q: &[f64]) {
    sin_cos_all(model, q, &mut data.sin, &mut data.cos);
    for (i, joint) in model.joints().iter().enumerate() {
        let origin = &joint.parent_from_joint;
        let (local, world) = match joint.kind {
            JointType::Prismatic => {
                let local = joint_placement(joint, q[i]);
                let world = match joint.parent {
                    // A slide along its parent's axes (a gripper finger): the parent's
                    // rotation, no product.
                    Some(p) if model.origin_rotation_identity[i] => {
                        let wp = &data.world[p.0];
                        Se3 {
                            rotation: wp.rotation,
                            translation: wp.transform_point(&local.translation),
                        }
                    }
                    Some(p) => data.world[p.0].compose(&local),
                    None => local,
                };
                (local, world)
            }
            _ => {
                let (s, c) = (data.sin[model.trig_slot[i]], data.cos[model.trig_slot[i]]);
                let local = Se3 {
                    rotation: rotate_columns(&origin.rotation, &joint.axis, s, c),
                    translation: origin.translation,
                };
                let world = match joint.parent {
                    Some(p) => {
                        let wp = &data.world[p.0];
                        let rotation = if model.origin_rotation_identity[i] {
                            rotate_columns(&wp.rotation, &joint.axis, s, c)
                        } else {
                            wp.rotation * local.rotation
                        };
                        Se3 {
                            rotation,
                            translation: wp.rotation * origin.translation + wp.translation,
                        }
                    }
                    None => local,
                };
                (local, world)
            }
        };
        data.axes[i] = rotate_axis(&world.rotation, &joint.axis);
        data.local[i] = local;
        data.world[i] = world;
    }
    data.has_velocity = false;
    data.world_valid = true;
    data.frames_valid = false;
}

/// The joints' placements in their parents' frames only ([`Data::parent_from_joint`]), for
/// an algorithm that needs nothing else (RNEA runs in the joint frames): no world
/// placements, frames or axes — those keep their old values and must not be read until the
/// next [`forward_kinematics`] (debug builds assert it). Same precondition as
/// [`forward_kinematics_unchecked`].
#[inline]
pub fn local_placements_unchecked(model: &Model, data: &mut Data, q: &[f64]) {
    sin_cos_all(model, q, &mut data.sin, &mut data.cos);
    for (i, joint) in model.joints().iter().enumerate() {
        data.local[i] = match joint.kind {
            JointType::Prismatic => joint_placement(joint, q[i]),
            _ => {
                let (s, c) = (data.sin[model.trig_slot[i]], data.cos[model.trig_slot[i]]);
                let origin = &joint.parent_from_joint;
                Se3 {
                    rotation: rotate_columns(&origin.rotation, &joint.axis, s, c),
                    translation: origin.translation,
                }
            }
        };
    }
    data.has_velocity = false;
    data.world_valid = false;
    data.frames_valid = false;
}

/// Computes every joint and frame placement for configuration `q` (length `model.nq()`).
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) -> Result<(), Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    forward_kinematics_unchecked(model, data, q);
    Ok(())
}

/// The velocity half of [`forward_kinematics_with_velocity`] without checks, after
/// [`forward_kinematics_unchecked`] for the same `q`. Precondition: `v.len() == model.nv()`.
#[inline]
pub fn velocities_unchecked(model: &Model, data: &mut Data, v: &[f64]) {
    debug_assert!(
        data.world_valid,
        "world placements read after local_placements_unchecked"
    );
    // The last joint's velocities, kept in registers for a child that comes right after its
    // parent (a chain's every joint): reading them back from `data` would wait for the
    // stores just made. The same numbers either way.
    let (mut w_last, mut v_last) = (Vector3::zeros(), Vector3::zeros());
    for (i, joint) in model.joints().iter().enumerate() {
        let (w_p, v_p) = match joint.parent {
            Some(p) => {
                let p = p.0;
                let (w, o) = if p + 1 == i {
                    (w_last, v_last)
                } else {
                    (data.omega[p], data.origin_velocity[p])
                };
                let lever = data.world[i].translation - data.world[p].translation;
                (w, o + w.cross(&lever))
            }
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        let a = data.axes[i] * v[i];
        (w_last, v_last) = match joint.kind {
            JointType::Prismatic => (w_p, v_p + a),
            _ => (w_p + a, v_p),
        };
        data.omega[i] = w_last;
        data.origin_velocity[i] = v_last;
    }
    data.has_velocity = true;
}

/// Computes placements for `q` and world body velocities for `v` (both length `model.nv()`),
/// as needed by [`frame_jacobian_time_variation`] and [`frame_acceleration_bias`].
pub fn forward_kinematics_with_velocity(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    v: &[f64],
) -> Result<(), Error> {
    check_vector("q", q, model.nq())?;
    check_vector("v", v, model.nv())?;
    data.check(model)?;
    forward_kinematics_unchecked(model, data, q);
    velocities_unchecked(model, data, v);
    Ok(())
}

/// World placement of frame `f` from the last [`forward_kinematics`].
#[inline]
pub fn frame_placement(data: &Data, f: FrameId) -> &Se3 {
    data.world_from_frame(f)
}

/// Checks a frame id against the model.
pub fn check_frame(model: &Model, f: FrameId) -> Result<(), Error> {
    if f.0 < model.frames().len() {
        Ok(())
    } else {
        Err(Error::FrameOutOfRange {
            id: f.0,
            frames: model.frames().len(),
        })
    }
}

fn check_jacobian_shape(model: &Model, out: &Matrix6xX<f64>) -> Result<(), Error> {
    if out.ncols() != model.nv() {
        return Err(Error::DimensionMismatch {
            what: "jacobian columns",
            expected: model.nv(),
            got: out.ncols(),
        });
    }
    Ok(())
}

/// The frame Jacobian of `f` (6 × nv, rows `[linear; angular]`, world-aligned axes at the
/// frame origin: Pinocchio's `LOCAL_WORLD_ALIGNED`), from the last [`forward_kinematics`].
pub fn frame_jacobian(
    model: &Model,
    data: &Data,
    f: FrameId,
    out: &mut Matrix6xX<f64>,
) -> Result<(), Error> {
    check_jacobian_shape(model, out)?;
    check_frame(model, f)?;
    data.check(model)?;
    frame_jacobian_unchecked(model, data, f, out);
    Ok(())
}

/// [`frame_jacobian`] without the shape check (`out` must be 6 × nv).
#[inline]
pub fn frame_jacobian_unchecked(model: &Model, data: &Data, f: FrameId, out: &mut Matrix6xX<f64>) {
    debug_assert!(
        data.world_valid && data.frames_valid,
        "frame placements read after joint_placements_unchecked or local_placements_unchecked"
    );
    let Some(jf) = model.frame(f).parent else {
        out.as_mut_slice().fill(0.0);
        return;
    };
    let p = data.frame(f.0).translation;
    support_columns(model, data, jf, &p, out);
}

/// The frame Jacobian's columns for a point `p` fixed to joint `jf`'s body: the support's
/// from the world axes and placements in `data`, every other column zero.
#[inline]
fn support_columns(
    model: &Model,
    data: &Data,
    jf: JointId,
    p: &Vector3<f64>,
    out: &mut Matrix6xX<f64>,
) {
    // Every column once: the support's from the axes, the others zero.
    let support = model.support(jf);
    let mut next = 0;
    for j in 0..model.nv() {
        if support.get(next) != Some(&j) {
            out.as_mut_slice()[6 * j..6 * j + 6].fill(0.0);
            continue;
        }
        let mut col = out.column_mut(j);
        next += 1;
        let a = &data.axes[j];
        if model.joints()[j].kind == JointType::Prismatic {
            col.fixed_rows_mut::<3>(0).copy_from(a);
            col.fixed_rows_mut::<3>(3).fill(0.0);
        } else {
            let lin = a.cross(&(p - data.world[j].translation));
            col.fixed_rows_mut::<3>(0).copy_from(&lin);
            col.fixed_rows_mut::<3>(3).copy_from(a);
        }
    }
}

/// The frame Jacobian of `f` at `q` in one call, as Pinocchio's `computeFrameJacobian`:
/// the same matrix as [`forward_kinematics`] then [`frame_jacobian`], bit for bit, with
/// every joint placed but of the frames only `f` (a tool frame's Jacobian needs none of the
/// frames offset from the other joints: panda has 20-odd).
///
/// For a frame on a joint's body, `data` holds the joints' placements and axes afterwards, as
/// after [`joint_placements_unchecked`]; the frames and velocities are stale and must not be
/// read until the next [`forward_kinematics`] (debug builds assert it). A frame of the base
/// leaves `data` as it was (its Jacobian is zero). Fails, leaving `data` and `out` as they
/// were, when `q` does not have length nq or is not finite, `out` is not 6 × nv, `f` is not
/// a frame of `model` or `data` was not made for it.
pub fn frame_jacobian_at(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    f: FrameId,
    out: &mut Matrix6xX<f64>,
) -> Result<(), Error> {
    check_vector("q", q, model.nq())?;
    check_jacobian_shape(model, out)?;
    check_frame(model, f)?;
    data.check(model)?;
    let frame = model.frame(f);
    let Some(jf) = frame.parent else {
        // A frame of the base: nothing moves it.
        out.as_mut_slice().fill(0.0);
        return Ok(());
    };
    // Every joint (a tree's other branches too), no frame but `f`: a second, support-only
    // copy of the joint loop compiled the full pass to more instructions (docs/perf.md).
    joint_placements_unchecked(model, data, q);
    // The frame's origin as `forward_kinematics_unchecked` computes it.
    let w = &data.world[jf.0];
    let p = if model.frame_is_joint[f.0] {
        w.translation
    } else {
        w.transform_point(&frame.joint_from_frame.translation)
    };
    support_columns(model, data, jf, &p, out);
    Ok(())
}

/// Linear and angular velocity `[ṗ; ω]` of frame `f` in world axes (= `J v`), after
/// [`forward_kinematics_with_velocity`].
pub fn frame_velocity(model: &Model, data: &Data, f: FrameId) -> Result<Vector6<f64>, Error> {
    check_frame(model, f)?;
    data.check(model)?;
    if !data.has_velocity {
        return Err(Error::MissingVelocity);
    }
    let (w, v) = frame_point_velocity(model, data, f);
    Ok(Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z))
}

#[inline]
fn frame_point_velocity(model: &Model, data: &Data, f: FrameId) -> (Vector3<f64>, Vector3<f64>) {
    match model.frame(f).parent {
        Some(jf) => {
            let jf = jf.0;
            debug_assert!(
                data.frames_valid,
                "frame placements read after joint_placements_unchecked"
            );
            let lever = data.frame(f.0).translation - data.world[jf].translation;
            (
                data.omega[jf],
                data.origin_velocity[jf] + data.omega[jf].cross(&lever),
            )
        }
        None => (Vector3::zeros(), Vector3::zeros()),
    }
}

/// The time derivative `J̇` of [`frame_jacobian`] along the current velocity (6 × nv, same
/// convention), after [`forward_kinematics_with_velocity`].
pub fn frame_jacobian_time_variation(
    model: &Model,
    data: &Data,
    f: FrameId,
    out: &mut Matrix6xX<f64>,
) -> Result<(), Error> {
    check_jacobian_shape(model, out)?;
    check_frame(model, f)?;
    data.check(model)?;
    if !data.has_velocity {
        return Err(Error::MissingVelocity);
    }
    frame_jacobian_time_variation_unchecked(model, data, f, out);
    Ok(())
}

/// [`frame_jacobian_time_variation`] without checks (`out` 6 × nv, velocities computed).
#[inline]
pub fn frame_jacobian_time_variation_unchecked(
    model: &Model,
    data: &Data,
    f: FrameId,
    out: &mut Matrix6xX<f64>,
) {
    out.as_mut_slice().fill(0.0);
    let Some(jf) = model.frame(f).parent else {
        return;
    };
    debug_assert!(
        data.frames_valid,
        "frame placements read after joint_placements_unchecked"
    );
    let p = data.frame(f.0).translation;
    let (_, pdot) = frame_point_velocity(model, data, f);
    for &j in model.support(jf) {
        let a = &data.axes[j];
        let adot = data.omega[j].cross(a);
        let mut col = out.column_mut(j);
        if model.joints()[j].kind == JointType::Prismatic {
            col.fixed_rows_mut::<3>(0).copy_from(&adot);
        } else {
            let lin = adot.cross(&(p - data.world[j].translation))
                + a.cross(&(pdot - data.origin_velocity[j]));
            col.fixed_rows_mut::<3>(0).copy_from(&lin);
            col.fixed_rows_mut::<3>(3).copy_from(&adot);
        }
    }
}

/// The classical acceleration bias `J̇ q̇` of frame `f` (`[p̈; ω̇]` at `q̈ = 0`, world axes),
/// after [`forward_kinematics_with_velocity`]; `[p̈; ω̇] = J q̈ + J̇ q̇`.
pub fn frame_acceleration_bias(
    model: &Model,
    data: &Data,
    f: FrameId,
    v: &[f64],
) -> Result<Vector6<f64>, Error> {
    if !data.has_velocity {
        return Err(Error::MissingVelocity);
    }
    check_vector("v", v, model.nv())?;
    check_frame(model, f)?;
    data.check(model)?;
    Ok(frame_acceleration_bias_unchecked(model, data, f, v))
}

/// [`frame_acceleration_bias`] without checks.
#[inline]
pub fn frame_acceleration_bias_unchecked(
    model: &Model,
    data: &Data,
    f: FrameId,
    v: &[f64],
) -> Vector6<f64> {
    let Some(jf) = model.frame(f).parent else {
        return Vector6::zeros();
    };
    debug_assert!(
        data.frames_valid,
        "frame placements read after joint_placements_unchecked"
    );
    let p = data.frame(f.0).translation;
    let (_, pdot) = frame_point_velocity(model, data, f);
    let mut lin = Vector3::zeros();
    let mut ang = Vector3::zeros();
    for &j in model.support(jf) {
        let a = &data.axes[j];
        let adot = data.omega[j].cross(a) * v[j];
        if model.joints()[j].kind == JointType::Prismatic {
            lin += adot;
        } else {
            lin += adot.cross(&(p - data.world[j].translation))
                + a.cross(&(pdot - data.origin_velocity[j])) * v[j];
            ang += adot;
        }
    }
    Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place, with a floor of one ulp of 1 near zero (where
    /// relative ulps mean nothing for a sine).
    fn ulps(a: f64, b: f64) -> f64 {
        (a - b).abs() / (b.abs().max(1.0) * f64::EPSILON)
    }

    #[test]
    fn batched_sines_and_cosines_agree_with_libm_over_the_plausible_range() {
        let mut worst: f64 = 0.0;
        let mut q = vec![0.0; 13];
        let all: Vec<usize> = (0..13).collect();
        let (mut s, mut c) = (vec![0.0; 16], vec![0.0; 16]);
        // Every scale from 1e-9 rad to 1e3 rad, both signs, and the quadrant boundaries.
        let mut x = 1e-9_f64;
        let mut angles = Vec::new();
        while x <= 1e3 {
            angles.extend([x, -x, x * 1.000_000_1]);
            x *= 1.013;
        }
        for k in -400..=400 {
            let b = k as f64 * std::f64::consts::FRAC_PI_2;
            angles.extend([b, b + 1e-12, b - 1e-12]);
        }
        for chunk in angles.chunks(13) {
            q[..chunk.len()].copy_from_slice(chunk);
            sin_cos_gathered(&all, &q, &mut s, &mut c);
            for (i, &a) in q.iter().enumerate() {
                let (ls, lc) = a.sin_cos();
                worst = worst.max(ulps(s[i], ls)).max(ulps(c[i], lc));
            }
        }
        assert!(worst <= 2.0, "worst {worst} ulp");
        // Not finite in, not finite out (the checked entry points reject it earlier).
        sin_cos_gathered(&[0, 1], &[f64::NAN, f64::INFINITY], &mut s, &mut c);
        assert!(s[0].is_nan() && c[0].is_nan() && s[1].is_nan() && c[1].is_nan());
    }
}

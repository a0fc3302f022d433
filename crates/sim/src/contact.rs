//! Contacts between the controlled robot and a second robot (or obstacle), computed by parry
//! on the links' collision shapes and turned into forces by a penalty model.
//!
//! Shapes: the URDF `<collision>` boxes, cylinders, spheres and capsules of each link; a link
//! without one (or with a mesh) gets a capsule from its joint origin to its child joint's
//! origin with the given radius. Penalty law per touching pair: with depth `δ = −dist` along
//! the normal `n` (from the controlled robot's shape toward the other) and approach speed
//! `δ̇ = (v_A − v_B)·n` at the contact point, `f = max(0, k δ + c δ̇)`; the controlled robot
//! receives `−f n` at the contact point and the other robot (position-controlled, kinematic)
//! is not affected. parry speaks glam: poses are converted at this boundary only.
//!
//! Every plant step near the other robot asks parry at its first integrator stage
//! ([`ContactStage::Anchoring`], which records each pair's witness points and normal). At
//! the later stages of a step tried whole, and at the last stage of a refined step, a pair
//! that penetrated at the first stage with one cylinder's side on the other's rim (each of
//! the paper cycle's 1 714 penetrating queries, all but 24 of the 31 058 of `verify
//! --quick`'s robustness runs) is answered directly from its normal then ([`ContactStage::Tracking`],
//! [`side_rim_contact`]: a Newton search on a circle of directions, to rounding, where
//! parry's EPA ends on its 100-expansion cap within 2e-7 m of the depth at 7 µs a query),
//! guarded against the deepest direction having jumped to another kind of contact; every
//! other pair by parry. A refined step's pieces after its first answer such pairs at their
//! first stage in the same way from the piece before ([`ContactStage::Reanchoring`]), so
//! EPA runs once a plant step of the configured length either way. The two middle stages of
//! a refined piece move its first stage's witness points and normal with the bodies
//! ([`contact_forces_from_anchors`], first-order in the motion over an eighth of a
//! millisecond). Every parry query runs on one kept
//! [`NarrowPhase`] (GJK's simplex and EPA's polytope), so a contact allocates nothing once its
//! buffers have grown.

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
use parry3d_f64::math::Pose;
use parry3d_f64::query::Contact;
use parry3d_f64::query::epa::EPA;
use parry3d_f64::query::gjk::{self, CsoPoint, GJKResult, VoronoiSimplex};
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, Shape as ParryShape, SharedShape};
use rac_dynamics::world_force_in_joint_frame;
use rac_kinematics::{Force, FrameId, JointId, Model, Se3, Shape};

/// One collision shape of a link.
#[derive(Clone)]
pub struct LinkShape {
    /// The link frame.
    pub frame: FrameId,
    /// The shape's placement in the frame (parry conventions folded in).
    pub frame_from_shape: Se3,
    /// The parry shape.
    pub shape: SharedShape,
    /// Radius of a sphere about the shape origin that contains it (broad phase).
    pub bound: f64,
}

impl LinkShape {
    /// The world position of the shape's origin (the centre of its bounding sphere) at the
    /// placements `kin`: the broad phase's one number per shape.
    #[inline]
    fn centre(&self, kin: &rac_kinematics::Data) -> Vector3<f64> {
        let wf = kin.world_from_frame(self.frame);
        wf.rotation * self.frame_from_shape.translation + wf.translation
    }
}

impl LinkShape {
    /// The shape's placement in the robot's base frame at the placements `kin`.
    #[inline]
    fn pose(&self, kin: &rac_kinematics::Data) -> Se3 {
        kin.world_from_frame(self.frame)
            .compose(&self.frame_from_shape)
    }
}

impl std::fmt::Debug for LinkShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkShape")
            .field("frame", &self.frame)
            .field("bound", &self.bound)
            .finish()
    }
}

/// The collision geometry of one robot.
#[derive(Clone, Debug, Default)]
pub struct CollisionBody {
    /// Every shape.
    pub shapes: Vec<LinkShape>,
}

fn to_pose(x: &Se3) -> parry3d_f64::math::Pose {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(x.rotation));
    Isometry3::from_parts(Translation3::from(x.translation), q).into()
}

fn to_vec(v: parry3d_f64::math::Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// The narrow phase's scratch: GJK's simplex and EPA's polytope, kept from one query to the
/// next. `parry3d_f64::query::contact` builds a fresh EPA for every penetrating pair, whose
/// vertex, face and heap vectors then grow a dozen times per query (13 % of a contact step's
/// instructions, callgrind); kept here, they stop allocating once they have grown.
///
/// [`NarrowPhase::contact`] gives what `parry3d_f64::query::contact` gives, bit for bit: for
/// two support-map shapes neither of which is a ball it runs the steps of parry's own
/// support-map contact (GJK, then EPA on an intersection) with this scratch; every other pair
/// goes to parry's dispatcher.
pub struct NarrowPhase {
    simplex: VoronoiSimplex,
    epa: EPA,
}

impl Default for NarrowPhase {
    fn default() -> Self {
        Self {
            simplex: VoronoiSimplex::new(),
            epa: EPA::new(),
        }
    }
}

impl std::fmt::Debug for NarrowPhase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("NarrowPhase").finish_non_exhaustive()
    }
}

impl Clone for NarrowPhase {
    /// A fresh scratch: it carries no state from one query to the next.
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl NarrowPhase {
    /// The contact between `g1` at `pos1` and `g2` at `pos2` when they are within `prediction`
    /// of each other (world points and normal, as `parry3d_f64::query::contact`); `None` when
    /// they are farther apart or parry has no query for the pair.
    pub fn contact(
        &mut self,
        pos1: &Pose,
        g1: &dyn ParryShape,
        pos2: &Pose,
        g2: &dyn ParryShape,
        prediction: f64,
    ) -> Option<Contact> {
        // parry's dispatcher answers pairs with a ball by their own formulas first.
        let (Some(s1), Some(s2), None, None) = (
            g1.as_support_map(),
            g2.as_support_map(),
            g1.as_ball(),
            g2.as_ball(),
        ) else {
            return parry3d_f64::query::contact(pos1, g1, pos2, g2, prediction)
                .ok()
                .flatten();
        };
        let pos12 = pos1.inv_mul(pos2);
        let dir = pos12
            .translation
            .try_normalize()
            .unwrap_or(parry3d_f64::math::Vector::X);
        self.simplex
            .reset(CsoPoint::from_shapes(&pos12, s1, s2, dir));
        let (point1, point2_1, normal1) =
            match gjk::closest_points(&pos12, s1, s2, prediction, true, &mut self.simplex) {
                GJKResult::ClosestPoints(p1, p2, n) => (p1, p2, n),
                GJKResult::Intersection => {
                    self.epa.closest_points(&pos12, s1, s2, &self.simplex)?
                }
                GJKResult::NoIntersection(_) | GJKResult::Proximity(_) => return None,
            };
        let dist = (point2_1 - point1).dot(normal1);
        let point2 = pos12.inverse_transform_point(point2_1);
        let normal2 = pos12.rotation.inverse() * -normal1;
        let mut c = Contact::new(point1, point2, normal1, normal2, dist);
        c.transform_by_mut(pos1, pos2);
        Some(c)
    }
}

impl CollisionBody {
    /// Shapes from the model's URDF collisions, with capsules of `radius` for links that have
    /// none (or only meshes).
    pub fn from_model(model: &Model, radius: f64) -> Self {
        let mut shapes = Vec::new();
        let mut has = vec![false; model.frames().len()];
        // parry's cylinders are along y; URDF's along z: rotate +90° about x.
        let y_to_z = Se3::new(
            *Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2).matrix(),
            Vector3::zeros(),
        );
        for c in model.collisions() {
            let (shape, bound, fix) = match &c.shape {
                Shape::Box { size } => (
                    SharedShape::new(Cuboid::new(glamx::DVec3::new(
                        size.x / 2.0,
                        size.y / 2.0,
                        size.z / 2.0,
                    ))),
                    size.norm() / 2.0,
                    Se3::identity(),
                ),
                Shape::Cylinder { radius, length } => (
                    SharedShape::new(Cylinder::new(length / 2.0, *radius)),
                    (radius * radius + length * length / 4.0).sqrt(),
                    y_to_z,
                ),
                Shape::Capsule { radius, length } => (
                    SharedShape::new(Capsule::new_y(length / 2.0, *radius)),
                    radius + length / 2.0,
                    y_to_z,
                ),
                Shape::Sphere { radius } => (
                    SharedShape::new(Ball::new(*radius)),
                    *radius,
                    Se3::identity(),
                ),
                Shape::Mesh { .. } => continue,
            };
            has[c.frame.0] = true;
            shapes.push(LinkShape {
                frame: c.frame,
                frame_from_shape: c.frame_from_shape.compose(&fix),
                shape,
                bound,
            });
        }
        // Capsules between a joint's origin and its first child joint's origin.
        for (k, f) in model.frames().iter().enumerate() {
            let Some(j) = f.parent else { continue };
            if has[k] || f.joint_from_frame != Se3::identity() {
                continue;
            }
            let child = model.joints().iter().find(|c| c.parent == Some(j));
            let end = child.map_or(Vector3::new(0.0, 0.0, 0.05), |c| {
                c.parent_from_joint.translation
            });
            let len = end.norm();
            if len < 1e-6 {
                continue;
            }
            let axis = end / len;
            let rot = Rotation3::rotation_between(&Vector3::y(), &axis)
                .unwrap_or_else(Rotation3::identity);
            shapes.push(LinkShape {
                frame: FrameId(k),
                frame_from_shape: Se3::new(*rot.matrix(), end / 2.0),
                shape: SharedShape::new(Capsule::new_y(len / 2.0, radius)),
                bound: len / 2.0 + radius,
            });
        }
        Self { shapes }
    }
}

/// Penalty parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactConfig {
    /// Normal stiffness (N/m); default 2e4.
    pub stiffness: f64,
    /// Normal damping (N·s/m); default 200.
    pub damping: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            stiffness: 2e4,
            damping: 200.0,
        }
    }
}

/// What the contacts did at one evaluation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactReport {
    /// Sum of the normal force magnitudes (N).
    pub force: f64,
    /// Largest penetration depth (m).
    pub depth: f64,
    /// Number of touching pairs.
    pub pairs: usize,
    /// Number of touching pairs whose force is positive (the penalty law clips to zero a
    /// pair that separates faster than its depth pushes).
    pub pushing: usize,
    /// Total contact force on the last body (the tool), world axes (N): what a load cell
    /// between flange and tool would read.
    pub tool_force: Vector3<f64>,
}

/// A body's shapes placed in the world: their poses and one sphere around all of them, for
/// a robot that does not move during a plant step (the kinematic second robot). Computed
/// once per step by [`CollisionBody::place_into`], it makes the broad phase cheap: while
/// the robots are apart, each of the controlled robot's shapes costs one distance to this
/// sphere and nothing else.
#[derive(Clone, Debug, Default)]
pub struct PlacedShapes {
    /// World pose of each shape, in [`CollisionBody::shapes`] order.
    pub poses: Vec<Se3>,
    /// Centre of a sphere containing every shape (world).
    pub centre: Vector3<f64>,
    /// Its radius (m).
    pub radius: f64,
}

impl CollisionBody {
    /// The shapes placed at the kinematics `kin` (placements in the robot's base frame) with
    /// the base at `world_from_base`, written into `out` (no allocation once `out` holds as
    /// many poses).
    pub fn place_into(
        &self,
        kin: &rac_kinematics::Data,
        world_from_base: &Se3,
        out: &mut PlacedShapes,
    ) {
        out.poses.clear();
        for s in &self.shapes {
            out.poses.push(world_from_base.compose(&s.pose(kin)));
        }
        let n = out.poses.len().max(1) as f64;
        out.centre = out
            .poses
            .iter()
            .map(|p| p.translation)
            .sum::<Vector3<f64>>()
            / n;
        out.radius = self
            .shapes
            .iter()
            .zip(&out.poses)
            .map(|(s, p)| (p.translation - out.centre).norm() + s.bound)
            .fold(0.0, f64::max);
    }

    /// [`CollisionBody::place_into`] into a new value.
    pub fn placed(&self, kin: &rac_kinematics::Data, world_from_base: &Se3) -> PlacedShapes {
        let mut out = PlacedShapes::default();
        self.place_into(kin, world_from_base, &mut out);
        out
    }
}

/// How far apart (m) the two robots' bounding spheres may be at the start of a plant step for
/// the simulator to skip their contact queries for the whole step: far more than either
/// robot moves in a step (2 m/s for 1 ms is 2 mm). With 1 cm the tool path's deviation from
/// a 10× finer plant step rose from 0.55 to 1.28 µm at 7.1 ms (more steps near a contact
/// taken unrefined).
pub const NEAR_MARGIN: f64 = 0.05;

/// While the robots are near each other (within [`NEAR_MARGIN`]), a plant step in which a
/// contact begins or ends (the simulator tries each such step whole first) is taken again as
/// steps of at most this length (s), RK4 steps for a Rosenbrock–W plant: the penalty force
/// jumps when a contact begins (`c δ̇` at `δ = 0`) and has kinks while in contact, and an
/// integrator across those is first-order accurate; neither integrator's Jacobian holds the
/// contact's stiffness. RK4 because its error across the jump is the smaller: against a 10×
/// finer run with ideal sensors, over seeds 1–6 of the paper cycle at 1 and 7.1 ms, the tool
/// path deviated by at most 0.573 µm with RK4 pieces and 1.829 µm with Rosenbrock–W pieces of
/// the same length (RK4 is stable here: `hλ ≈ 0.45` for the friction's fastest mode). A
/// quarter of the former 0.5 ms RK4 plant step, eight pieces of the 1 ms Rosenbrock–W step.
pub const CONTACT_STEP: f64 = 1.25e-4;

/// The least number of refined steps a plant step near a contact is split into, however
/// short it is: a plant step ten times finer than the default is refined ten times finer too.
pub const CONTACT_REFINEMENT: usize = 4;

/// The number of refined steps for a plant step of `dt` near a contact: at least
/// [`CONTACT_REFINEMENT`], and enough for each to be at most [`CONTACT_STEP`] long (a step
/// within a part per million of a multiple of it takes that multiple).
pub fn contact_pieces(dt: f64) -> usize {
    let pieces = ((dt / CONTACT_STEP) * (1.0 - 1e-6)).ceil();
    if pieces.is_finite() && pieces > CONTACT_REFINEMENT as f64 {
        pieces as usize
    } else {
        CONTACT_REFINEMENT
    }
}

/// Whether the points `a` and `b` are at most `r` apart (`r ≥ 0`), without a square root.
#[inline]
fn within(a: &Vector3<f64>, b: &Vector3<f64>, r: f64) -> bool {
    (a - b).norm_squared() <= r * r
}

/// The segment and radius of a capsule that contains the shape `c` placed at `x` (world),
/// for the swept-sphere test of [`apart_beyond`]: a cylinder (parry's, along its local y)
/// lies within the capsule of its axis and radius, a capsule and a ball are their own;
/// `None` for any other shape.
fn enclosing_capsule(x: &Se3, c: &dyn ParryShape) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
    if let Some(cyl) = c.as_cylinder() {
        let half = x.rotation.column(1) * cyl.half_height;
        return Some((x.translation - half, x.translation + half, cyl.radius));
    }
    if let Some(cap) = c.as_capsule() {
        let (a, b) = (cap.segment.a, cap.segment.b);
        let (a, b) = (Vector3::new(a.x, a.y, a.z), Vector3::new(b.x, b.y, b.z));
        return Some((x.transform_point(&a), x.transform_point(&b), cap.radius));
    }
    c.as_ball()
        .map(|ball| (x.translation, x.translation, ball.radius))
}

/// How far beyond the margin a pair must be, by [`apart_beyond`], to skip parry: a micrometre,
/// far above GJK's tolerance, so that a pair parry would still report within the margin is
/// never skipped.
const APART_SLACK: f64 = 1e-6;

/// Whether shapes `a` at `xa` and `b` at `xb` are farther apart than `margin` (plus
/// [`APART_SLACK`]) by the distance of their enclosing capsules (parry's segment-to-segment
/// closest points): a pair that passed the bounding spheres but that parry's GJK would find
/// apart — four in five of `verify --quick`'s robustness queries — answered without GJK.
/// `false` (parry must answer) for shapes without an enclosing capsule here.
fn apart_beyond(xa: &Se3, a: &dyn ParryShape, xb: &Se3, b: &dyn ParryShape, margin: f64) -> bool {
    let (Some((a0, a1, ra)), Some((b0, b1, rb))) =
        (enclosing_capsule(xa, a), enclosing_capsule(xb, b))
    else {
        return false;
    };
    let g = |v: Vector3<f64>| parry3d_f64::math::Vector::new(v.x, v.y, v.z);
    let (ga0, ga1, gb0, gb1) = (g(a0), g(a1), g(b0), g(b1));
    let (la, lb) =
        parry3d_f64::query::closest_points::closest_points_segment_segment_with_locations_nD(
            (&ga0, &ga1),
            (&gb0, &gb1),
        );
    let at = |p0: parry3d_f64::math::Vector, p1: parry3d_f64::math::Vector, l| match l {
        parry3d_f64::shape::SegmentPointLocation::OnVertex(0) => p0,
        parry3d_f64::shape::SegmentPointLocation::OnVertex(_) => p1,
        parry3d_f64::shape::SegmentPointLocation::OnEdge(w) => p0 * w[0] + p1 * w[1],
    };
    let gap = at(ga0, ga1, la).distance(at(gb0, gb1, lb)) - ra - rb;
    gap > margin + APART_SLACK
}

/// Whether any shape of `body` (at the placements `kin` of `model`) is within `margin` of a
/// shape of the other robot (`other`, placed as `placed`), by bounding spheres: a
/// conservative test, false only when no pair can be closer than `margin`.
pub fn may_touch(
    model: &Model,
    kin: &rac_kinematics::Data,
    body: &CollisionBody,
    other: &CollisionBody,
    placed: &PlacedShapes,
    margin: f64,
) -> bool {
    body.shapes.iter().any(|sa| {
        if model.frame(sa.frame).parent.is_none() {
            return false;
        }
        let ca = sa.centre(kin);
        within(&ca, &placed.centre, sa.bound + placed.radius + margin)
            && other
                .shapes
                .iter()
                .zip(&placed.poses)
                .any(|(sb, xb)| within(&ca, &xb.translation, sa.bound + sb.bound + margin))
    })
}

/// The kinematic state of the other robot: its world frame placements and point velocities.
pub struct OtherRobot<'a> {
    /// Its model.
    pub model: &'a Model,
    /// Its kinematics (placements and velocities in its base frame).
    pub kin: &'a rac_kinematics::Data,
    /// World placement of its base.
    pub world_from_base: &'a Se3,
    /// Its shapes.
    pub body: &'a CollisionBody,
    /// Its shapes placed at `kin` and `world_from_base` ([`CollisionBody::place_into`]).
    pub placed: &'a PlacedShapes,
}

fn point_velocity(
    model: &Model,
    kin: &rac_kinematics::Data,
    frame: FrameId,
    p: &Vector3<f64>,
) -> Vector3<f64> {
    match model.frame(frame).parent {
        Some(j) => {
            let j: JointId = j;
            kin.joint_origin_velocity(j.0)
                + kin
                    .body_angular_velocity(j.0)
                    .cross(&(p - kin.world_from_joint(j.0).translation))
        }
        None => Vector3::zeros(),
    }
}

/// Contact forces on the controlled robot `model` (kinematics with velocity in `kin`, world
/// = its base) from `other`, added to `out` (one spatial force per joint, joint frames);
/// parry's queries run in `narrow`.
pub fn contact_forces(
    model: &Model,
    kin: &rac_kinematics::Data,
    body: &CollisionBody,
    other: &OtherRobot<'_>,
    cfg: &ContactConfig,
    narrow: &mut NarrowPhase,
    out: &mut [Force],
) -> ContactReport {
    contact_forces_at(
        model,
        kin,
        body,
        other,
        cfg,
        narrow,
        ContactStage::Exact,
        out,
    )
}

/// [`contact_forces`] at an integrator stage of a plant step: the same forces (parry for
/// every pair the bounding spheres let through, or the direct solution of a tracked pair),
/// with anchors recorded or read as `mode` says ([`ContactStage`]).
#[allow(clippy::too_many_arguments)]
pub fn contact_forces_at(
    model: &Model,
    kin: &rac_kinematics::Data,
    body: &CollisionBody,
    other: &OtherRobot<'_>,
    cfg: &ContactConfig,
    narrow: &mut NarrowPhase,
    mut mode: ContactStage<'_>,
    out: &mut [Force],
) -> ContactReport {
    let mut report = ContactReport::default();
    let placed = other.placed;
    // Anchoring also keeps the pairs that may touch later in the step.
    let margin = if matches!(
        mode,
        ContactStage::Anchoring(_) | ContactStage::Reanchoring { .. }
    ) {
        ANCHOR_MARGIN
    } else {
        0.0
    };
    match &mut mode {
        ContactStage::Anchoring(a) | ContactStage::Reanchoring { next: a, .. } => a.pairs.clear(),
        _ => {}
    }
    for (ia, sa) in body.shapes.iter().enumerate() {
        let Some(ja) = model.frame(sa.frame).parent else {
            continue;
        };
        // Broad phase: this shape's bounding sphere against the whole other robot's, then
        // against each of its shapes'; the narrow phase (parry) only for pairs that pass.
        if !within(
            &sa.centre(kin),
            &placed.centre,
            sa.bound + placed.radius + margin,
        ) {
            continue;
        }
        let xa = sa.pose(kin);
        for (ib, (sb, xb)) in other.body.shapes.iter().zip(&placed.poses).enumerate() {
            if !within(
                &xa.translation,
                &xb.translation,
                sa.bound + sb.bound + margin,
            ) {
                continue;
            }
            // A pair that touched side to rim at the step's first stage: the contact of that
            // kind near its normal then, when it is the least overlap within reach
            // (`least_side_rim`); parry else.
            let tracked = match &mode {
                ContactStage::Tracking(anchors)
                | ContactStage::Reanchoring {
                    previous: anchors, ..
                } => anchors
                    .pairs
                    .iter()
                    .find(|an| an.a == ia && an.b == ib)
                    .and_then(|an| tracked_contact(an, &xa, sa, xb, sb)),
                _ => None,
            };
            let (n, p1, p2, dist) = match tracked {
                Some(t) => t,
                None => {
                    if apart_beyond(&xa, sa.shape.as_ref(), xb, sb.shape.as_ref(), margin) {
                        continue;
                    }
                    let Some(c) = narrow.contact(
                        &to_pose(&xa),
                        sa.shape.as_ref(),
                        &to_pose(xb),
                        sb.shape.as_ref(),
                        margin,
                    ) else {
                        continue;
                    };
                    (
                        to_vec(c.normal1),
                        to_vec(c.point1),
                        to_vec(c.point2),
                        c.dist,
                    )
                }
            };
            if let ContactStage::Anchoring(a) | ContactStage::Reanchoring { next: a, .. } =
                &mut mode
            {
                let (pa, pb) = (
                    xa.rotation.transpose() * (p1 - xa.translation),
                    xb.rotation.transpose() * (p2 - xb.translation),
                );
                let (track, side_normal) = if dist < 0.0 {
                    side_and_rim(&pa, sa, &pb, sb).map_or((Track::None, Vector3::zeros()), |t| {
                        match t {
                            Track::SideOnA => (t, xa.rotation.transpose() * n),
                            _ => (t, xb.rotation.transpose() * -n),
                        }
                    })
                } else {
                    (Track::None, Vector3::zeros())
                };
                a.pairs.push(Anchor {
                    a: ia,
                    b: ib,
                    pa,
                    pb,
                    n: xa.rotation.transpose() * n,
                    track,
                    side_normal,
                });
            }
            if dist >= 0.0 {
                continue;
            }
            let p = (p1 + p2) * 0.5;
            penalty(
                model,
                kin,
                (sa.frame, ja),
                other,
                sb.frame,
                &n,
                &p,
                -dist,
                cfg,
                out,
                &mut report,
            );
        }
    }
    report
}

/// The penalty force of one touching pair (depth `depth` along `n`, from the controlled
/// robot's shape toward the other's, at the world point `p`) into `out` and `report`.
#[allow(clippy::too_many_arguments)]
fn penalty(
    model: &Model,
    kin: &rac_kinematics::Data,
    (frame_a, ja): (FrameId, JointId),
    other: &OtherRobot<'_>,
    frame_b: FrameId,
    n: &Vector3<f64>,
    p: &Vector3<f64>,
    depth: f64,
    cfg: &ContactConfig,
    out: &mut [Force],
    report: &mut ContactReport,
) {
    let va = point_velocity(model, kin, frame_a, p);
    let p_b_local = other.world_from_base.inverse().transform_point(p);
    let vb = other.world_from_base.rotation
        * point_velocity(other.model, other.kin, frame_b, &p_b_local);
    let f = (cfg.stiffness * depth + cfg.damping * (va - vb).dot(n)).max(0.0);
    if f > 0.0 {
        report.pushing += 1;
        out[ja.0] += world_force_in_joint_frame(kin, ja.0, &(-n * f), p);
        if ja.0 + 1 == model.nv() {
            report.tool_force -= n * f;
        }
    }
    report.force += f;
    report.depth = report.depth.max(depth);
    report.pairs += 1;
}

/// How near (m) two shapes must be at a refined plant step's first stage for the step's later
/// stages to consider them ([`ContactStage::Anchoring`]): far more than the robots move
/// relative to each other in one refined step (2 m/s for 0.125 ms is 0.25 mm).
pub const ANCHOR_MARGIN: f64 = 1e-3;

/// One pair within [`ANCHOR_MARGIN`] at a step's first stage: parry's witness points in
/// their shapes' frames and its normal in shape A's frame.
#[derive(Clone, Copy, Debug)]
struct Anchor {
    a: usize,
    b: usize,
    pa: Vector3<f64>,
    pb: Vector3<f64>,
    n: Vector3<f64>,
    /// Whether the pair penetrated with one cylinder's side on the other's rim.
    track: Track,
    /// Then: the normal from the side's cylinder toward the rim's, in the side's shape frame.
    side_normal: Vector3<f64>,
}

/// How [`contact_forces_at`] answers the pairs at an integrator stage (the simulator's use in
/// the module doc).
#[derive(Debug)]
pub enum ContactStage<'a> {
    /// parry for every pair (as [`contact_forces`]).
    Exact,
    /// A plant step's first stage: parry for every pair, each within [`ANCHOR_MARGIN`]
    /// recorded for the step's later stages.
    Anchoring(&'a mut ContactAnchors),
    /// A later stage of a step tried whole, or the last stage of a refined piece, of the
    /// step whose first stage recorded the anchors: a pair that penetrated there with one
    /// cylinder's side on the other's rim is answered from its normal then by
    /// [`side_rim_contact`] when that is the least overlap among the local minima within reach
    /// (the same pair with the roles swapped, the caps' axes, the side-to-side direction),
    /// every other pair by parry (parry's EPA on the cylinders' curved sides costs some 7 µs
    /// a query).
    Tracking(&'a ContactAnchors),
    /// The first stage of a refined step's later pieces: [`ContactStage::Tracking`] from the
    /// piece before's anchors (`previous`), every pair within [`ANCHOR_MARGIN`] recorded in
    /// `next` for this piece's later stages. parry's EPA then runs at a refined step's first
    /// piece only, as at a whole step's first stage: once a plant step of the configured
    /// length.
    Reanchoring {
        /// The piece before's anchors.
        previous: &'a ContactAnchors,
        /// This piece's, recorded here.
        next: &'a mut ContactAnchors,
    },
}

/// Which shape of a penetrating pair of cylinders touches with its side (the other then
/// touches with its rim, the edge of a cap).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Track {
    /// Not such a pair.
    None,
    /// Shape A's side, shape B's rim.
    SideOnA,
    /// Shape B's side, shape A's rim.
    SideOnB,
}

/// How far (m) a witness point may be from a cylinder's side or cap to count as on it.
const ON_SURFACE: f64 = 1e-9;

/// Whether a witness point `p` (shape frame: parry's cylinders are along y) is on the side
/// (`Some(false)`) or on a rim (`Some(true)`) of the cylinder `c`; `None` on a cap's face.
fn side_or_rim(p: &Vector3<f64>, c: &Cylinder) -> Option<bool> {
    let radial = (p.x * p.x + p.z * p.z).sqrt();
    let on_side = (radial - c.radius).abs() <= ON_SURFACE;
    let on_cap = (p.y.abs() - c.half_height).abs() <= ON_SURFACE;
    on_side.then_some(on_cap)
}

/// The kind of a penetrating pair's contact from parry's witness points (in their shapes'
/// frames): one cylinder's side on the other's rim, or `None`.
fn side_and_rim(
    pa: &Vector3<f64>,
    sa: &LinkShape,
    pb: &Vector3<f64>,
    sb: &LinkShape,
) -> Option<Track> {
    let (ca, cb) = (sa.shape.as_cylinder()?, sb.shape.as_cylinder()?);
    match (side_or_rim(pa, ca)?, side_or_rim(pb, cb)?) {
        (false, true) => Some(Track::SideOnA),
        (true, false) => Some(Track::SideOnB),
        _ => None,
    }
}

/// One pair's contact as parry gives it: `(normal from A toward B, witness on A, witness on
/// B, signed distance)`, world frame.
type PairContact = (Vector3<f64>, Vector3<f64>, Vector3<f64>, f64);

/// The anchored side-to-rim pair `an` at the shapes' poses now, as parry would give it
/// ([`PairContact`]), or `None` when parry must answer ([`least_side_rim`]).
fn tracked_contact(
    an: &Anchor,
    xa: &Se3,
    sa: &LinkShape,
    xb: &Se3,
    sb: &LinkShape,
) -> Option<PairContact> {
    let (ca, cb) = (sa.shape.as_cylinder()?, sb.shape.as_cylinder()?);
    let (side_on_a, guess) = match an.track {
        Track::None => return None,
        Track::SideOnA => (true, xa.rotation * an.side_normal),
        Track::SideOnB => (false, xb.rotation * an.side_normal),
    };
    least_side_rim((xa, ca), (xb, cb), side_on_a, &guess)
}

/// The contact of cylinders A and B with A's side on B's rim (`side_on_a`; else B's side on
/// A's rim) near the normal `guess` (from the side's cylinder toward the rim's), as parry
/// gives a contact ([`PairContact`]), when it is the least overlap among the local minima
/// within reach: `None` (parry must answer) when [`side_rim_contact`] declines, when the
/// same pair with the roles swapped (the other side on this rim, from the opposite normal)
/// has a lesser local minimum — in the verify scenarios' deep collisions the deepest
/// direction jumped from one to the other within a plant step eight times in 1.4 million
/// stages — or when a cap's axis or the side-to-side direction `±a × b` overlaps less.
/// Not a global search (a rim-to-rim minimum is not looked for): the simulator uses it only
/// within a plant step whose first stage asked parry's EPA, which searches every direction.
fn least_side_rim(
    (xa, ca): (&Se3, &Cylinder),
    (xb, cb): (&Se3, &Cylinder),
    side_on_a: bool,
    guess: &Vector3<f64>,
) -> Option<PairContact> {
    let (c, swapped) = if side_on_a {
        let c = side_rim_contact((xa, ca), (xb, cb), guess)?;
        (c, side_rim_contact((xb, cb), (xa, ca), &-c.normal))
    } else {
        let c = side_rim_contact((xb, cb), (xa, ca), guess)?;
        (c, side_rim_contact((xa, ca), (xb, cb), &-c.normal))
    };
    if swapped.is_some_and(|o| o.depth < c.depth) {
        return None;
    }
    let (a, b): (Vector3<f64>, Vector3<f64>) =
        (xa.rotation.column(1).into(), xb.rotation.column(1).into());
    let overlap = |n: &Vector3<f64>| cylinder_overlap(xa, ca, xb, cb, n);
    let across = a.cross(&b).try_normalize(1e-9);
    let mut special = [a, -a, b, -b]
        .into_iter()
        .chain(across)
        .chain(across.map(|m| -m));
    if special.any(|m| overlap(&m) < c.depth) {
        return None;
    }
    Some(if side_on_a {
        (c.normal, c.on_side, c.on_rim, -c.depth)
    } else {
        (-c.normal, c.on_rim, c.on_side, -c.depth)
    })
}

/// How far cylinder B (at `xb`) must move along the unit direction `n` to part from cylinder
/// A (at `xa`): `h_A(n) + h_B(−n)`, from their support functions (parry's cylinders lie
/// along their local y). The least over all `n` is the penetration depth; any one is an
/// upper bound of it.
fn cylinder_overlap(xa: &Se3, a: &Cylinder, xb: &Se3, b: &Cylinder, n: &Vector3<f64>) -> f64 {
    let support = |x: &Se3, c: &Cylinder, n: &Vector3<f64>| {
        let along = x.rotation.column(1).dot(n);
        x.translation.dot(n)
            + c.half_height * along.abs()
            + c.radius * (1.0 - along * along).max(0.0).sqrt()
    };
    support(xa, a, n) + support(xb, b, &-n)
}

/// A penetrating contact of one cylinder's side with another's rim ([`side_rim_contact`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SideRimContact {
    /// Unit normal from the side's cylinder toward the rim's (perpendicular to the side's
    /// axis): the direction the rim's cylinder must move to part them.
    pub normal: Vector3<f64>,
    /// Penetration depth (m), positive.
    pub depth: f64,
    /// Witness point on the side's cylinder (world).
    pub on_side: Vector3<f64>,
    /// Witness point on the rim's cylinder, its deepest point (world).
    pub on_rim: Vector3<f64>,
}

/// The penetration of a cylinder's side by another cylinder's rim, solved directly instead
/// of by EPA: the minimum translation distance of two convex shapes is the least, over unit
/// directions `n`, of their overlap along `n`, `f(n) = h_S(n) + h_R(−n)` (support
/// functions). On the side `S` (centre `c_S`, axis `s`, radius `r_S`) the contact normal is
/// radial, `n ⟂ s`, where `h_S(n) = c_S·n + r_S`; the rim's cylinder `R` (centre `c_R`, axis
/// `ρ`, radius `r_R`, half-height `h_R`) is smooth there, `h_R(−n) = −c_R·n + h_R|ρ·n| +
/// r_R √(1 − (ρ·n)²)`. So `f` is minimised over the circle `n ⟂ s` by Newton's method on its
/// angle, from `guess` (the pair's normal at the step's first stage, carried with the side's
/// cylinder), with `f′` and `f″` in closed form: three or four iterations to the last bit.
///
/// The answer is the shapes' contact when it is a minimum of `f` over all directions: `f″ >
/// 0` on the circle, and across it the side's witness point `p_R + f n` within the side's
/// length (`f` grows by `h_S|s·n| − t s·n` off the circle, `t` the witness point's axial
/// position). `None` — parry must answer — when Newton does not settle within twelve steps,
/// when the rim's point is not unique (`ρ·n` within 1e-6 of 0 or ±1: the contact is turning
/// into side to side or cap to side), when the witness leaves the side, when the shapes no
/// longer penetrate, or when the normal has turned more than 0.2 rad from `guess`. A local
/// minimum, not a global search: the caller starts from an exact (EPA) answer of the same
/// pair moments before (`crates/sim/tests/sim.rs` holds it to parry's EPA).
pub fn side_rim_contact(
    (side, cs): (&Se3, &Cylinder),
    (rim, cr): (&Se3, &Cylinder),
    guess: &Vector3<f64>,
) -> Option<SideRimContact> {
    let s: Vector3<f64> = side.rotation.column(1).into_owned();
    let rho: Vector3<f64> = rim.rotation.column(1).into_owned();
    let d = side.translation - rim.translation;
    let (rr, hr) = (cr.radius, cr.half_height);
    let start = (guess - s * s.dot(guess)).try_normalize(1e-9)?;
    let (mut n, mut m) = (start, s.cross(&start));
    let mut settled = false;
    // The angle turned from `start`: past 0.2 rad the answer is declined, so stop there.
    let mut turned = 0.0f64;
    for _ in 0..12 {
        // f(θ) along n(θ) = cos θ n + sin θ m: f′ = (c_S − p_R)·m, f″ in closed form.
        let (beta, dbeta) = (rho.dot(&n), rho.dot(&m));
        let w2 = 1.0 - beta * beta;
        if !(beta.abs() > 1e-6 && w2 > 1e-12) {
            return None;
        }
        let w = w2.sqrt();
        let sign = beta.signum();
        let f1 = d.dot(&m) + hr * sign * dbeta - rr * beta * dbeta / w;
        let f2 = -d.dot(&n)
            - hr * beta.abs()
            - rr * ((dbeta * dbeta - beta * beta) / w + beta * beta * dbeta * dbeta / (w * w2));
        if f2 <= 0.0 || f2.is_nan() {
            return None;
        }
        let step = -f1 / f2;
        turned += step;
        if turned.abs() > 0.2 {
            return None;
        }
        let (sin, cos) = step.sin_cos();
        (n, m) = (n * cos + m * sin, m * cos - n * sin);
        if step.abs() <= 1e-12 {
            settled = true;
            break;
        }
    }
    let n = n.try_normalize(0.0)?;
    let beta = rho.dot(&n);
    let w2 = 1.0 - beta * beta;
    if !(settled && beta.abs() > 1e-6 && w2 > 1e-12 && n.dot(&start) > 0.2f64.cos()) {
        return None;
    }
    let w = w2.sqrt();
    let depth = d.dot(&n) + cs.radius + hr * beta.abs() + rr * w;
    let on_rim = rim.translation - rho * (hr * beta.signum()) + (rho * beta - n) * (rr / w);
    let on_side = on_rim + n * depth;
    let axial = (on_side - side.translation).dot(&s);
    (depth > 0.0 && depth.is_finite() && axial.abs() < cs.half_height).then_some(SideRimContact {
        normal: n,
        depth,
        on_side,
        on_rim,
    })
}

/// The contacts found at a plant step's first stage, carried to its later stages by
/// [`contact_forces_from_anchors`]. Allocate it once with room for every pair of shapes.
#[derive(Clone, Debug, Default)]
pub struct ContactAnchors {
    pairs: Vec<Anchor>,
}

impl ContactAnchors {
    /// Room for `pairs` pairs (the product of the two bodies' shape counts: no allocation
    /// later).
    pub fn with_capacity(pairs: usize) -> Self {
        Self {
            pairs: Vec::with_capacity(pairs),
        }
    }

    /// A copy with the same room (`clone` keeps only the pairs held): a forked simulation's
    /// steps do not allocate either.
    pub(crate) fn copy_with_room(&self) -> Self {
        let mut pairs = Vec::with_capacity(self.pairs.capacity());
        pairs.extend_from_slice(&self.pairs);
        Self { pairs }
    }

    /// Number of pairs anchored.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether no pair is anchored.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }
}

/// The contact forces at a later stage of the step that `anchors` were recorded at, without a
/// narrow phase: each anchored pair's witness points and normal move with their bodies, and
/// its signed distance is `(p_B − p_A) · n` — parry's distance at the anchor, first-order
/// accurate in the bodies' motion since (second-order errors from the shapes' curvature:
/// about `d²/2R` for a slide `d` over a radius `R`, 0.03 µm for 60 µm over 6 cm).
pub fn contact_forces_from_anchors(
    model: &Model,
    kin: &rac_kinematics::Data,
    body: &CollisionBody,
    other: &OtherRobot<'_>,
    cfg: &ContactConfig,
    anchors: &ContactAnchors,
    out: &mut [Force],
) -> ContactReport {
    let mut report = ContactReport::default();
    for an in &anchors.pairs {
        let (Some(sa), Some(sb), Some(xb)) = (
            body.shapes.get(an.a),
            other.body.shapes.get(an.b),
            other.placed.poses.get(an.b),
        ) else {
            continue;
        };
        let Some(ja) = model.frame(sa.frame).parent else {
            continue;
        };
        let xa = sa.pose(kin);
        let (pa, pb) = (xa.transform_point(&an.pa), xb.transform_point(&an.pb));
        let n = xa.rotation * an.n;
        let dist = (pb - pa).dot(&n);
        // Apart, or not a number (a diverging state): no force.
        if dist >= 0.0 || dist.is_nan() {
            continue;
        }
        penalty(
            model,
            kin,
            (sa.frame, ja),
            other,
            sb.frame,
            &n,
            &((pa + pb) * 0.5),
            -dist,
            cfg,
            out,
            &mut report,
        );
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn unit(rng: &mut rand_chacha::ChaCha8Rng) -> Vector3<f64> {
        loop {
            let v = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            if v.norm() <= 1.0
                && let Some(u) = v.try_normalize(1e-3)
            {
                return u;
            }
        }
    }

    /// A cylinder pose with its (parry) y axis along `axis`.
    fn along(axis: &Vector3<f64>, at: Vector3<f64>) -> Se3 {
        let r = Rotation3::rotation_between(&Vector3::y(), axis).unwrap_or_else(|| {
            Rotation3::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        Se3::new(*r.matrix(), at)
    }

    /// On 20 000 random pairs in which one cylinder's rim is pressed 0.1–25 mm into the
    /// other's side at a known local minimum (short and long cylinders, either as shape A),
    /// started cold from near that minimum: the unguarded `side_rim_contact` returns another
    /// minimum than EPA's (deeper by more than 1 µm) in 380 of them, and the guards of
    /// `least_side_rim` turn 298 of those down. The 82 left are all deeper than a fifth of
    /// the pair's smallest radius or half-height, where a rim-to-rim minimum (not looked for)
    /// lies lower; the simulator never starts cold: every plant step's first stage is EPA's.
    /// Every other answer is EPA's minimum: EPA's depth a lower bound of it (its polytope
    /// lies inside the Minkowski difference) within 1 µm, the normals within 0.01.
    #[test]
    fn the_guards_turn_down_the_other_minima_a_cold_start_finds() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (mut answered, mut other_minima, mut missed_deep) = (0, 0, 0);
        let total = 20_000;
        for case in 0..total {
            let side = Cylinder::new(rng.random_range(0.01..0.16), rng.random_range(0.02..0.085));
            let rim = Cylinder::new(rng.random_range(0.005..0.13), rng.random_range(0.02..0.06));
            let s = unit(&mut rng);
            let xs = along(&s, Vector3::new(0.1, -0.2, 0.3));
            let u = unit(&mut rng).cross(&s).normalize();
            let t = rng.random_range(-0.95..0.95) * side.half_height;
            let depth = rng.random_range(1e-4..2.5e-2);
            let beta: f64 = rng.random_range(0.1..0.95) * if case % 2 == 0 { 1.0 } else { -1.0 };
            let across = unit(&mut rng).cross(&u).normalize();
            let rho = u * beta + across * (1.0 - beta * beta).sqrt();
            let w = (1.0 - beta * beta).sqrt();
            let deepest = xs.translation + s * t + u * (side.radius - depth);
            let centre = deepest + rho * (rim.half_height * beta.signum())
                - (rho * beta - u) * (rim.radius / w);
            let xr = along(&rho, centre);
            let guess = (u + unit(&mut rng) * 0.05).normalize();
            let side_on_a = case % 3 != 0;
            let ((xa, ca), (xb, cb)) = if side_on_a {
                ((&xs, &side), (&xr, &rim))
            } else {
                ((&xr, &rim), (&xs, &side))
            };
            let epa = parry3d_f64::query::contact(&to_pose(xa), ca, &to_pose(xb), cb, 0.0)
                .expect("parry has the pair")
                .expect("they penetrate");
            let epa_depth = -epa.dist;
            if let Some(local) = side_rim_contact((&xs, &side), (&xr, &rim), &guess)
                && local.depth - epa_depth > 1e-6
            {
                other_minima += 1;
            }
            let Some((n, p1, p2, dist)) = least_side_rim((xa, ca), (xb, cb), side_on_a, &guess)
            else {
                continue;
            };
            answered += 1;
            let got = -dist;
            assert!((p2 - p1 - n * dist).norm() < 1e-14);
            // EPA's depth is a lower bound up to its own rounding (seen: 1.5e-13 m over it on
            // 0.1 m coordinates).
            assert!(
                epa_depth <= got + 1e-12,
                "case {case}: EPA {epa_depth}, direct {got}"
            );
            if got - epa_depth < 1e-6 {
                assert!((n - to_vec(epa.normal1)).norm() < 1e-2, "case {case}");
                continue;
            }
            let smallest = side
                .radius
                .min(side.half_height)
                .min(rim.radius)
                .min(rim.half_height);
            assert!(
                got > 0.2 * smallest,
                "case {case}: another minimum at {got} m, {:.3} of the smallest dimension",
                got / smallest
            );
            missed_deep += 1;
        }
        assert!(other_minima >= 100, "{other_minima}");
        assert!(
            missed_deep * 4 <= other_minima,
            "{missed_deep} of {other_minima}"
        );
        assert!(answered >= total * 9 / 10, "{answered} answered");
    }
    /// The capsule test skips a pair only when parry finds it farther apart than the margin:
    /// 20 000 random pairs of cylinders, capsules and balls of 1–15 cm at 0–30 cm from each
    /// other, in random orientations, margins 0 and 1 mm.
    #[test]
    fn the_capsule_test_skips_only_pairs_parry_finds_apart() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (mut skipped, mut total) = (0, 0);
        for case in 0..20_000 {
            let mut shape = |k: usize| -> SharedShape {
                let (r, h) = (rng.random_range(0.01..0.15), rng.random_range(0.01..0.15));
                match k % 3 {
                    0 => SharedShape::cylinder(h, r),
                    1 => SharedShape::capsule_y(h, r),
                    _ => SharedShape::ball(r),
                }
            };
            let (a, b) = (shape(case), shape(case / 3));
            let xa = along(&unit(&mut rng), Vector3::new(0.1, -0.2, 0.3));
            let offset = unit(&mut rng) * rng.random_range(0.0..0.3);
            let xb = along(&unit(&mut rng), xa.translation + offset);
            let margin = if case % 2 == 0 { 0.0 } else { 1e-3 };
            total += 1;
            if apart_beyond(&xa, a.as_ref(), &xb, b.as_ref(), margin) {
                skipped += 1;
                let parry = parry3d_f64::query::contact(
                    &to_pose(&xa),
                    a.as_ref(),
                    &to_pose(&xb),
                    b.as_ref(),
                    margin,
                )
                .expect("parry has the pair");
                assert!(parry.is_none(), "case {case}: skipped, parry {parry:?}");
            }
        }
        // Most pairs at up to 30 cm are apart (7 031 of the 20 000 skipped).
        assert!(skipped * 3 > total, "{skipped} of {total} skipped");
    }
}

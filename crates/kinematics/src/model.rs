//! The immutable robot [`Model`]: joints in depth-first order, merged body inertias, frames
//! and collision geometry.

use std::path::PathBuf;

use nalgebra::{Matrix3, Vector3};

use crate::error::Error;
use crate::spatial::{Inertia, Se3};

/// Index of a moving joint (and of the body it moves) in [`Model::joints`]; also its index
/// in `q`, `v`, `τ`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct JointId(pub usize);

/// Index of a frame in [`Model::frames`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FrameId(pub usize);

/// The kind of a moving joint. Each has one degree of freedom (`nq = nv = 1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointType {
    /// Rotation about the axis, within position limits.
    Revolute,
    /// Rotation about the axis without position limits (one angle, unlike Pinocchio's
    /// cos/sin pair).
    Continuous,
    /// Translation along the axis.
    Prismatic,
}

impl JointType {
    /// True for revolute and continuous joints.
    #[inline]
    pub fn is_rotational(self) -> bool {
        !matches!(self, JointType::Prismatic)
    }
}

/// A unit joint axis, expressed in the joint frame. The positive coordinate axes get their
/// own variants so that the hot loops can skip the general formula.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Axis {
    /// `[1, 0, 0]`.
    X,
    /// `[0, 1, 0]`.
    Y,
    /// `[0, 0, 1]`.
    Z,
    /// Any other unit vector (normalised at load time).
    Other(Vector3<f64>),
}

impl Axis {
    /// Classifies a (non-zero) vector; the result is normalised.
    pub fn from_vector(v: &Vector3<f64>) -> Axis {
        let u = v.normalize();
        if u == Vector3::x() {
            Axis::X
        } else if u == Vector3::y() {
            Axis::Y
        } else if u == Vector3::z() {
            Axis::Z
        } else {
            Axis::Other(u)
        }
    }

    /// The unit vector.
    #[inline]
    pub fn vector(&self) -> Vector3<f64> {
        match self {
            Axis::X => Vector3::x(),
            Axis::Y => Vector3::y(),
            Axis::Z => Vector3::z(),
            Axis::Other(u) => *u,
        }
    }
}

/// Joint limits as read from the URDF (`±∞` where absent or for continuous joints).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lowest position (rad or m).
    pub lower: f64,
    /// Highest position (rad or m).
    pub upper: f64,
    /// Largest speed magnitude (rad/s or m/s).
    pub velocity: f64,
    /// Largest torque or force magnitude (N·m or N).
    pub effort: f64,
}

/// A mimic relation kept from the URDF (`q = multiplier · q_leader + offset`).
#[derive(Clone, Debug, PartialEq)]
pub struct Mimic {
    /// The joint followed.
    pub leader: String,
    /// Multiplier (URDF default 1).
    pub multiplier: f64,
    /// Offset (URDF default 0).
    pub offset: f64,
}

/// A moving joint together with the body it moves.
#[derive(Clone, Debug)]
pub struct Joint {
    /// URDF joint name.
    pub name: String,
    /// Revolute, continuous or prismatic.
    pub kind: JointType,
    /// Unit axis in the joint frame.
    pub axis: Axis,
    /// Parent moving joint (`None`: attached to the fixed base).
    pub parent: Option<JointId>,
    /// Placement of the joint frame in the parent joint frame at `q = 0` (URDF `<origin>`
    /// composed with the fixed joints in between).
    pub parent_from_joint: Se3,
    /// Position, speed and effort limits.
    pub limits: JointLimits,
    /// URDF `<dynamics damping>` (viscous, N·m·s/rad).
    pub damping: f64,
    /// URDF `<dynamics friction>` (Coulomb, N·m).
    pub friction: f64,
    /// Reflected rotor inertia added to the mass matrix diagonal (kg·m²); not expressible in
    /// URDF, see [`Model::with_armature`].
    pub armature: f64,
    /// The URDF mimic relation, kept for information (the joint is independent).
    pub mimic: Option<Mimic>,
    /// The URDF child link of this joint (its frame is the joint frame).
    pub child_link: String,
}

/// A named frame rigidly attached to a joint (or to the base).
#[derive(Clone, Debug)]
pub struct Frame {
    /// URDF link name.
    pub name: String,
    /// The joint it moves with (`None`: the fixed base).
    pub parent: Option<JointId>,
    /// Its constant placement in the parent joint frame (world frame for the base).
    pub joint_from_frame: Se3,
}

/// A collision shape of the URDF (`<collision><geometry>`).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Box with full side lengths.
    Box {
        /// Side lengths (m).
        size: Vector3<f64>,
    },
    /// Cylinder along its local z axis, centred.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// Capsule along its local z axis, centred (`length` between the sphere centres).
    Capsule {
        /// Radius (m).
        radius: f64,
        /// Length (m).
        length: f64,
    },
    /// Sphere.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A mesh file, unresolved; see [`crate::MeshResolver`].
    Mesh {
        /// The filename as written in the URDF.
        filename: String,
        /// Per-axis scale.
        scale: Vector3<f64>,
    },
}

/// One collision element of a link.
#[derive(Clone, Debug)]
pub struct Collision {
    /// The link frame it belongs to.
    pub frame: FrameId,
    /// Its placement in that frame.
    pub frame_from_shape: Se3,
    /// The shape.
    pub shape: Shape,
}

/// An immutable, fixed-base kinematic tree with inertias.
///
/// Built by [`Model::from_urdf_str`] / [`Model::from_urdf_path`]. Joints are in depth-first
/// order of the URDF tree (children in file order), so `parent(i) < i`.
#[derive(Clone, Debug)]
pub struct Model {
    pub(crate) name: String,
    pub(crate) joints: Vec<Joint>,
    pub(crate) bodies: Vec<Inertia>,
    /// For each body, whether its rotational inertia has no off-diagonal products (its frame
    /// along the principal axes): kept with `bodies` by every constructor and `with_*`.
    pub(crate) principal: Vec<bool>,
    pub(crate) base_inertia: Inertia,
    pub(crate) frames: Vec<Frame>,
    pub(crate) collisions: Vec<Collision>,
    pub(crate) gravity: Vector3<f64>,
    pub(crate) source_dir: Option<PathBuf>,
    /// For each joint, the joints from the root to it, inclusive (its support).
    pub(crate) supports: Vec<Vec<usize>>,
    /// For each joint, one past the last joint of its subtree (depth-first order).
    pub(crate) subtree_end: Vec<usize>,
    /// For each joint, whether its origin rotation is the identity (FK fast path).
    pub(crate) origin_rotation_identity: Vec<bool>,
    /// For each frame, whether it coincides with its joint frame (FK fast path).
    pub(crate) frame_is_joint: Vec<bool>,
    /// For each frame, whether its rotation in its joint's frame is the identity (FK fast
    /// path: the frame's world rotation is its joint's).
    pub(crate) frame_rotation_identity: Vec<bool>,
    /// Identifies this model (and its clones) to the workspaces built for it.
    pub(crate) uid: u64,
    /// The frames FK composes: on a joint's body but not on its frame.
    pub(crate) composed_frames: Vec<usize>,
    /// The revolute (and continuous) joints in model order: FK computes their sines and
    /// cosines together, packed in this order; a prismatic joint needs none.
    pub(crate) revolute: Vec<usize>,
    /// For each joint, its slot in [`Model::revolute`]'s packing (unused for a prismatic
    /// joint).
    pub(crate) trig_slot: Vec<usize>,
}

impl Model {
    /// Robot name from the URDF.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of configuration coordinates (= number of moving joints).
    #[inline]
    pub fn nq(&self) -> usize {
        self.joints.len()
    }

    /// Number of velocity coordinates (= [`Model::nq`]).
    #[inline]
    pub fn nv(&self) -> usize {
        self.joints.len()
    }

    /// The moving joints in model order.
    #[inline]
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The joint names in model order (the order of `q`).
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// The id of the moving joint with this name.
    pub fn joint_id(&self, name: &str) -> Result<JointId, Error> {
        self.joints
            .iter()
            .position(|j| j.name == name)
            .map(JointId)
            .ok_or_else(|| Error::UnknownJoint(name.to_owned()))
    }

    /// Inertia of the body moved by joint `j` (all links merged into it), in the joint frame
    /// (panics when out of range: ids come from [`Model::joint_id`]; see
    /// [`Model::get_body_inertia`] for an unchecked id).
    #[inline]
    pub fn body_inertia(&self, j: JointId) -> &Inertia {
        &self.bodies[j.0]
    }

    /// [`Model::body_inertia`], or `None` when the id is out of range.
    pub fn get_body_inertia(&self, j: JointId) -> Option<&Inertia> {
        self.bodies.get(j.0)
    }

    /// Inertias of all bodies in joint order.
    #[inline]
    pub fn body_inertias(&self) -> &[Inertia] {
        &self.bodies
    }

    /// For each body in joint order, whether its rotational inertia's off-diagonal products
    /// are all zero (the body frame along its principal axes, as the RV-4F's and the UR5's
    /// URDFs give every body): the dynamics then rotate it to world axes with fewer products.
    #[inline]
    pub fn principal_axes(&self) -> &[bool] {
        &self.principal
    }

    /// Inertia of the links fixed to the base (does not enter the dynamics).
    pub fn base_inertia(&self) -> &Inertia {
        &self.base_inertia
    }

    /// Mass of the moving bodies.
    pub fn moving_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// Mass of every link, base included.
    pub fn total_mass(&self) -> f64 {
        self.moving_mass() + self.base_inertia.mass
    }

    /// Every frame (one per URDF link).
    #[inline]
    pub fn frames(&self) -> &[Frame] {
        &self.frames
    }

    /// The id of the frame (URDF link) with this name.
    pub fn frame_id(&self, name: &str) -> Result<FrameId, Error> {
        self.frames
            .iter()
            .position(|f| f.name == name)
            .map(FrameId)
            .ok_or_else(|| Error::UnknownFrame(name.to_owned()))
    }

    /// The frame with this id (panics when out of range: ids come from
    /// [`Model::frame_id`]; see [`Model::get_frame`] for an unchecked id).
    #[inline]
    pub fn frame(&self, f: FrameId) -> &Frame {
        &self.frames[f.0]
    }

    /// Frame `f`, or `None` when the id is out of range.
    pub fn get_frame(&self, f: FrameId) -> Option<&Frame> {
        self.frames.get(f.0)
    }

    /// Collision elements of every link.
    pub fn collisions(&self) -> &[Collision] {
        &self.collisions
    }

    /// Gravity acceleration in world coordinates (default `[0, 0, -9.81]`).
    #[inline]
    pub fn gravity(&self) -> &Vector3<f64> {
        &self.gravity
    }

    /// The directory of the URDF file, when loaded from a path (used to resolve meshes).
    pub fn source_dir(&self) -> Option<&std::path::Path> {
        self.source_dir.as_deref()
    }

    /// Joints from the root down to `j`, inclusive, in increasing order.
    #[inline]
    pub fn support(&self, j: JointId) -> &[usize] {
        &self.supports[j.0]
    }

    /// One past the last joint of `j`'s subtree: the subtree is `j.0..subtree_end(j)`.
    #[inline]
    pub fn subtree_end(&self, j: JointId) -> usize {
        self.subtree_end[j.0]
    }

    /// Lower position limits in joint order.
    pub fn lower_limits(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.lower).collect()
    }

    /// Upper position limits in joint order.
    pub fn upper_limits(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.limits.upper).collect()
    }

    /// The same model with another gravity vector.
    pub fn with_gravity(mut self, gravity: Vector3<f64>) -> Result<Model, Error> {
        crate::error::check_finite("gravity", gravity.as_slice())?;
        self.gravity = gravity;
        Ok(self)
    }

    /// The same model with this joint friction, one value per joint in model order: viscous
    /// `damping` (N·m·s/rad) and Coulomb `coulomb` (N·m), as URDF `<dynamics damping
    /// friction>`. Negative or non-finite values are rejected.
    pub fn with_friction(mut self, damping: &[f64], coulomb: &[f64]) -> Result<Model, Error> {
        for (what, x) in [("damping", damping), ("friction", coulomb)] {
            crate::error::check_vector(what, x, self.nv())?;
            if let Some(i) = x.iter().position(|a| *a < 0.0) {
                return Err(Error::NonFiniteValue {
                    element: format!("joint `{}`", self.joints[i].name),
                    field: if what == "damping" {
                        "damping (must be >= 0)"
                    } else {
                        "friction (must be >= 0)"
                    },
                    value: x[i],
                });
            }
        }
        for ((j, b), f) in self.joints.iter_mut().zip(damping).zip(coulomb) {
            j.damping = *b;
            j.friction = *f;
        }
        Ok(self)
    }

    /// The same model with these armatures (reflected rotor inertias, kg·m² or kg), one per
    /// joint in model order. Negative or non-finite values are rejected.
    pub fn with_armature(mut self, armature: &[f64]) -> Result<Model, Error> {
        crate::error::check_vector("armature", armature, self.nv())?;
        if let Some(i) = armature.iter().position(|a| *a < 0.0) {
            return Err(Error::NonFiniteValue {
                element: format!("joint `{}`", self.joints[i].name),
                field: "armature (must be >= 0)",
                value: armature[i],
            });
        }
        for (j, a) in self.joints.iter_mut().zip(armature) {
            j.armature = *a;
        }
        Ok(self)
    }

    /// The same model with other body inertias (one per joint, in joint frames). Every
    /// inertia is checked like a URDF link's.
    pub fn with_body_inertias(mut self, bodies: &[Inertia]) -> Result<Model, Error> {
        if bodies.len() != self.nv() {
            return Err(Error::DimensionMismatch {
                what: "bodies",
                expected: self.nv(),
                got: bodies.len(),
            });
        }
        for (j, b) in self.joints.iter().zip(bodies) {
            b.check(&format!("body of joint `{}`", j.name))?;
        }
        self.bodies.copy_from_slice(bodies);
        self.principal = self.bodies.iter().map(Inertia::is_principal).collect();
        Ok(self)
    }

    /// The same model with a rigid payload attached to frame `frame` (`inertia` expressed in
    /// that frame). Attaching to a base frame changes nothing dynamic.
    pub fn with_payload(mut self, frame: FrameId, inertia: &Inertia) -> Result<Model, Error> {
        let f = self
            .frames
            .get(frame.0)
            .ok_or_else(|| Error::UnknownFrame(format!("#{}", frame.0)))?;
        inertia.check(&format!("payload on `{}`", f.name))?;
        let in_joint = inertia.transformed(&f.joint_from_frame);
        match f.parent {
            Some(j) => {
                self.bodies[j.0] = self.bodies[j.0].add(&in_joint);
                self.principal[j.0] = self.bodies[j.0].is_principal();
            }
            None => self.base_inertia = self.base_inertia.add(&in_joint),
        }
        Ok(self)
    }

    /// Validates and normalises a joint vector: length `nv`, all finite.
    pub fn check_q(&self, what: &'static str, q: &[f64]) -> Result<(), Error> {
        crate::error::check_vector(what, q, self.nv())
    }
}

/// Rotation matrix about a unit axis by angle `(s, c) = (sin θ, cos θ)` (Rodrigues).
#[inline]
pub(crate) fn axis_rotation(u: &Vector3<f64>, s: f64, c: f64) -> Matrix3<f64> {
    let t = 1.0 - c;
    let (x, y, z) = (u.x, u.y, u.z);
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

/// `r · R(axis, θ)` for `(s, c) = (sin θ, cos θ)`: a column mix for the coordinate axes.
#[inline(always)]
pub(crate) fn rotate_columns(r: &Matrix3<f64>, axis: &Axis, s: f64, c: f64) -> Matrix3<f64> {
    match axis {
        Axis::X => {
            let (c1, c2) = (r.column(1), r.column(2));
            Matrix3::from_columns(&[r.column(0).into_owned(), c1 * c + c2 * s, c2 * c - c1 * s])
        }
        Axis::Y => {
            let (c0, c2) = (r.column(0), r.column(2));
            Matrix3::from_columns(&[c0 * c - c2 * s, r.column(1).into_owned(), c0 * s + c2 * c])
        }
        Axis::Z => {
            let (c0, c1) = (r.column(0), r.column(1));
            Matrix3::from_columns(&[c0 * c + c1 * s, c1 * c - c0 * s, r.column(2).into_owned()])
        }
        Axis::Other(u) => r * axis_rotation(u, s, c),
    }
}

/// `r · axis`: a column copy for the coordinate axes.
#[inline]
pub(crate) fn rotate_axis(r: &Matrix3<f64>, axis: &Axis) -> Vector3<f64> {
    match axis {
        Axis::X => r.column(0).into_owned(),
        Axis::Y => r.column(1).into_owned(),
        Axis::Z => r.column(2).into_owned(),
        Axis::Other(u) => r * u,
    }
}

/// The placement of joint `joint` in its parent at position `q`, i.e.
/// `parent_from_joint · motion(q)`.
#[inline]
pub(crate) fn joint_placement(joint: &Joint, q: f64) -> Se3 {
    let p = &joint.parent_from_joint;
    match joint.kind {
        JointType::Revolute | JointType::Continuous => {
            let (s, c) = q.sin_cos();
            Se3 {
                rotation: rotate_columns(&p.rotation, &joint.axis, s, c),
                translation: p.translation,
            }
        }
        JointType::Prismatic => Se3 {
            rotation: p.rotation,
            translation: p.translation + p.rotation * (joint.axis.vector() * q),
        },
    }
}

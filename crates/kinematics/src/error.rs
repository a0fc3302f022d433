//! The error type of rac-kinematics: every failure names the offending element.

use std::path::PathBuf;

/// Errors raised while loading a robot description or checking user input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The file could not be read.
    #[error("cannot read `{path}`")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The URDF text is larger than any robot description ([`crate::MAX_URDF_BYTES`]).
    #[error("the URDF is {bytes} bytes, more than the {limit} accepted")]
    TooLarge {
        /// Its size.
        bytes: usize,
        /// The limit.
        limit: usize,
    },
    /// The URDF nests elements deeper than any robot description does.
    #[error("the URDF nests elements more than {limit} deep")]
    TooDeep {
        /// The limit.
        limit: usize,
    },
    /// The text is not a URDF document urdf-rs can parse (malformed XML, missing attribute…).
    #[error("malformed URDF: {0}")]
    Parse(String),
    /// The robot has no link.
    #[error("the URDF has no link")]
    NoLinks,
    /// Two links or two joints share a name.
    #[error("{kind} name `{name}` is used more than once")]
    DuplicateName {
        /// `"link"` or `"joint"`.
        kind: &'static str,
        /// The repeated name.
        name: String,
    },
    /// A joint refers to a link the file does not define.
    #[error("joint `{joint}`: {role} link `{link}` is not defined")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// `"parent"` or `"child"`.
        role: &'static str,
        /// The missing link.
        link: String,
    },
    /// More than one link has no parent joint.
    #[error("the URDF has several root links: {}", roots.join(", "))]
    SeveralRoots {
        /// Every link without a parent joint.
        roots: Vec<String>,
    },
    /// The joint graph is not a tree (a link with two parents, or a cycle).
    #[error("the kinematic graph is not a tree: {0}")]
    NotATree(String),
    /// The joint type is not supported (floating, planar, spherical).
    #[error(
        "joint `{joint}`: joint type `{kind}` is not supported (fixed-base serial or tree arms only)"
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// A moving joint has a zero axis.
    #[error("joint `{joint}`: axis is zero")]
    ZeroAxis {
        /// The joint.
        joint: String,
    },
    /// A number in the file is NaN or infinite.
    #[error("{element}: `{field}` is not finite ({value})")]
    NonFiniteValue {
        /// `link \`name\`` or `joint \`name\``.
        element: String,
        /// The offending attribute.
        field: &'static str,
        /// The value read.
        value: f64,
    },
    /// Joint limits are inconsistent (lower above upper, negative velocity or effort).
    #[error("joint `{joint}`: invalid limits ({reason})")]
    InvalidLimits {
        /// The joint.
        joint: String,
        /// What is wrong.
        reason: String,
    },
    /// A link has negative mass, or zero mass with non-zero rotational inertia.
    #[error("link `{link}`: mass {mass} is not physical{}", if *.mass == 0.0 { " with a non-zero inertia" } else { "" })]
    InvalidMass {
        /// The link.
        link: String,
        /// The mass read.
        mass: f64,
    },
    /// The inertia tensor is not symmetric positive semi-definite.
    #[error("link `{link}`: inertia is not positive semi-definite (eigenvalue {eigenvalue:e})")]
    InertiaNotPositive {
        /// The link.
        link: String,
        /// The most negative eigenvalue.
        eigenvalue: f64,
    },
    /// The principal moments violate the triangle inequality (`I1 + I2 ≥ I3`).
    #[error("link `{link}`: principal moments {moments:?} violate the triangle inequality")]
    TriangleInequality {
        /// The link.
        link: String,
        /// The principal moments (ascending).
        moments: [f64; 3],
    },
    /// A mimic joint names a joint that does not exist or does not move.
    #[error("joint `{joint}`: mimics `{target}`, which is not a moving joint")]
    MimicTarget {
        /// The mimic joint.
        joint: String,
        /// The joint it names.
        target: String,
    },
    /// A joint named in the load options does not exist.
    #[error("load options name joint `{0}`, which the URDF does not have as a moving joint")]
    UnknownLockedJoint(String),
    /// No frame of that name.
    #[error("no frame named `{0}`")]
    UnknownFrame(String),
    /// A frame id is out of range for the model.
    #[error("frame #{id} does not exist (the model has {frames} frames)")]
    FrameOutOfRange {
        /// The id.
        id: usize,
        /// Frames of the model.
        frames: usize,
    },
    /// A workspace (`Data`) was built for another model.
    #[error(
        "the workspace was built for a model with {data_joints} joints and {data_frames} frames, this one has {model_joints} and {model_frames}"
    )]
    DataMismatch {
        /// Joints of the workspace's model.
        data_joints: usize,
        /// Frames of the workspace's model.
        data_frames: usize,
        /// Joints of this model.
        model_joints: usize,
        /// Frames of this model.
        model_frames: usize,
    },
    /// A workspace (`Data`) was built for another model of the same size whose frames are
    /// laid out differently (which frames sit on joints, where the base frames are).
    #[error(
        "the workspace was built for another model with as many joints and frames as `{model}` but other frames"
    )]
    DataOfAnotherModel {
        /// This model's name.
        model: String,
    },
    /// No moving joint of that name.
    #[error("no moving joint named `{0}`")]
    UnknownJoint(String),
    /// A vector or matrix argument has the wrong size.
    #[error("`{what}` has length {got}, expected {expected}")]
    DimensionMismatch {
        /// The argument.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// An input contains NaN or infinity.
    #[error("`{what}`[{index}] is not finite ({value})")]
    NonFiniteInput {
        /// The argument.
        what: &'static str,
        /// First offending index.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A velocity-dependent quantity was asked of a [`crate::Data`] updated without velocity.
    #[error("velocities not computed: call forward_kinematics_with_velocity first")]
    MissingVelocity,
    /// A line of a `.rac` sidecar file is malformed.
    #[error("sidecar line {line}: {reason}")]
    Sidecar {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A mesh file named by the URDF could not be found.
    #[error("mesh `{filename}` not found (searched: {})", searched.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", "))]
    MeshNotFound {
        /// The URDF filename.
        filename: String,
        /// The candidate paths tried.
        searched: Vec<PathBuf>,
    },
}

/// Checks that a slice has length `expected` and finite entries.
pub fn check_vector(what: &'static str, x: &[f64], expected: usize) -> Result<(), Error> {
    if x.len() != expected {
        return Err(Error::DimensionMismatch {
            what,
            expected,
            got: x.len(),
        });
    }
    check_finite(what, x)
}

/// Checks that every entry of a slice is finite.
pub fn check_finite(what: &'static str, x: &[f64]) -> Result<(), Error> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFiniteInput {
            what,
            index,
            value: x[index],
        }),
        None => Ok(()),
    }
}

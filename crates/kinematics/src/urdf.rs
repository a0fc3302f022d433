//! URDF → [`Model`]: parsing through urdf-rs, validation, fixed-joint merging, joint order.
//!
//! Ignored URDF fields: `<visual>`, `<material>`, `<transmission>`, `<gazebo>`,
//! `<calibration>`, `<safety_controller>` and the URDF 1.2 acceleration/jerk limits.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};

use crate::error::Error;
use crate::model::{
    Axis, Collision, Frame, Joint, JointId, JointLimits, JointType, Mimic, Model, Shape,
};
use crate::spatial::{Inertia, Se3};

/// What to do with URDF `<mimic>` joints.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum MimicPolicy {
    /// Load them as independent joints with their own coordinate, with a warning
    /// (Pinocchio's default).
    #[default]
    Independent,
    /// Lock each at its `offset` (the value it takes when its leader is at zero): the joint
    /// becomes fixed and its child merged into the parent body.
    Lock,
}

/// Options for [`Model::from_urdf_str_with`] and [`Model::from_urdf_path_with`].
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// Mimic joints: independent (default) or locked.
    pub mimic: MimicPolicy,
    /// Moving joints to lock at the given position (they become fixed joints).
    pub locked_joints: Vec<(String, f64)>,
}

impl Model {
    /// Loads a URDF document with default options.
    pub fn from_urdf_str(urdf: &str) -> Result<Model, Error> {
        Self::from_urdf_str_with(urdf, &LoadOptions::default())
    }

    /// Loads a URDF file with default options; mesh paths resolve against its directory.
    pub fn from_urdf_path(path: impl AsRef<Path>) -> Result<Model, Error> {
        Self::from_urdf_path_with(path, &LoadOptions::default())
    }

    /// Loads a URDF file.
    pub fn from_urdf_path_with(
        path: impl AsRef<Path>,
        options: &LoadOptions,
    ) -> Result<Model, Error> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        let mut model = Self::from_urdf_str_with(&text, options)?;
        model.source_dir = path.parent().map(Path::to_path_buf);
        let sidecar = path.with_extension("rac");
        if sidecar.is_file() {
            let text = std::fs::read_to_string(&sidecar).map_err(|source| Error::Io {
                path: sidecar.clone(),
                source,
            })?;
            tracing::debug!(path = %sidecar.display(), "reading sidecar");
            model = model.with_sidecar_str(&text)?;
        }
        Ok(model)
    }

    /// Loads a URDF document.
    pub fn from_urdf_str_with(urdf: &str, options: &LoadOptions) -> Result<Model, Error> {
        guard(urdf)?;
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| Error::Parse(e.to_string()))?;
        build(&robot, options)
    }
}

/// The largest URDF text accepted (bytes): far above any real robot description (a
/// humanoid's is a few hundred KB), far below what would exhaust memory.
pub const MAX_URDF_BYTES: usize = 16 << 20;
/// The deepest element nesting accepted: a URDF nests about five deep; the XML parser
/// recurses per level and overflows the stack at some ten thousand.
pub const MAX_URDF_DEPTH: usize = 64;

/// Checks size and element depth before the parser sees the text (a linear scan of the
/// tags; comments, processing instructions, declarations and CDATA are skipped).
fn guard(text: &str) -> Result<(), Error> {
    if text.len() > MAX_URDF_BYTES {
        return Err(Error::TooLarge {
            bytes: text.len(),
            limit: MAX_URDF_BYTES,
        });
    }
    let b = text.as_bytes();
    let (mut i, mut depth, mut deepest) = (0usize, 0usize, 0usize);
    let find = |from: usize, pat: &[u8]| {
        b[from..]
            .windows(pat.len())
            .position(|w| w == pat)
            .map(|p| from + p + pat.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &b[i..];
        let skip_to = if rest.starts_with(b"<!--") {
            find(i, b"-->")
        } else if rest.starts_with(b"<![CDATA[") {
            find(i, b"]]>")
        } else if rest.starts_with(b"<?") || rest.starts_with(b"<!") {
            find(i, b">")
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            find(i, b">")
        } else {
            let end = find(i, b">");
            let self_closing = end.is_some_and(|e| e >= 2 && b[e - 2] == b'/');
            if !self_closing {
                depth += 1;
                deepest = deepest.max(depth);
                if deepest > MAX_URDF_DEPTH {
                    return Err(Error::TooDeep {
                        limit: MAX_URDF_DEPTH,
                    });
                }
            }
            end
        };
        i = skip_to.unwrap_or(b.len());
    }
    Ok(())
}

impl Model {
    /// Applies a `.rac` sidecar: quantities a URDF cannot express, one per line, `#` starts
    /// a comment. Supported: `armature <joint> <value>` (reflected rotor inertia, kg·m² or
    /// kg, ≥ 0). [`Model::from_urdf_path`] applies `<file>.rac` next to `<file>.urdf`
    /// automatically when it exists.
    pub fn with_sidecar_str(self, text: &str) -> Result<Model, Error> {
        let mut armature: Vec<f64> = self.joints.iter().map(|j| j.armature).collect();
        for (k, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let bad = |reason: String| Error::Sidecar {
                line: k + 1,
                reason,
            };
            let words: Vec<&str> = line.split_whitespace().collect();
            match words.as_slice() {
                ["armature", joint, value] => {
                    let j = self
                        .joint_id(joint)
                        .map_err(|_| bad(format!("unknown joint `{joint}`")))?;
                    let v: f64 = value
                        .parse()
                        .map_err(|_| bad(format!("`{value}` is not a number")))?;
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(bad(format!(
                            "armature of `{joint}` must be finite and >= 0, got {v}"
                        )));
                    }
                    armature[j.0] = v;
                }
                _ => {
                    return Err(bad(format!(
                        "expected `armature <joint> <value>`, got `{line}`"
                    )));
                }
            }
        }
        self.with_armature(&armature)
    }
}

fn check_finite_field(
    element: &dyn Fn() -> String,
    field: &'static str,
    values: &[f64],
) -> Result<(), Error> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(Error::NonFiniteValue {
            element: element(),
            field,
            value,
        }),
        None => Ok(()),
    }
}

fn pose(p: &urdf_rs::Pose) -> Se3 {
    Se3::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

fn link_inertia(link: &urdf_rs::Link) -> Result<Inertia, Error> {
    let name = || format!("link `{}`", link.name);
    let inl = &link.inertial;
    check_finite_field(
        &name,
        "inertial origin",
        &[inl.origin.xyz.0, inl.origin.rpy.0].concat(),
    )?;
    let t = &inl.inertia;
    let i = Matrix3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    let frame = pose(&inl.origin);
    let inertia = Inertia::new(
        inl.mass.value,
        frame.translation,
        frame.rotation * i * frame.rotation.transpose(),
    );
    Inertia::new(inl.mass.value, Vector3::zeros(), i).check(&format!("link `{}`", link.name))?;
    Ok(inertia)
}

fn shape(link: &str, g: &urdf_rs::Geometry) -> Result<Shape, Error> {
    let name = || format!("link `{link}` collision");
    Ok(match g {
        urdf_rs::Geometry::Box { size } => {
            check_finite_field(&name, "box size", &size.0)?;
            Shape::Box {
                size: Vector3::from(size.0),
            }
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            check_finite_field(&name, "cylinder", &[*radius, *length])?;
            Shape::Cylinder {
                radius: *radius,
                length: *length,
            }
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            check_finite_field(&name, "capsule", &[*radius, *length])?;
            Shape::Capsule {
                radius: *radius,
                length: *length,
            }
        }
        urdf_rs::Geometry::Sphere { radius } => {
            check_finite_field(&name, "sphere", &[*radius])?;
            Shape::Sphere { radius: *radius }
        }
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let s = scale.as_ref().map_or([1.0; 3], |s| s.0);
            check_finite_field(&name, "mesh scale", &s)?;
            Shape::Mesh {
                filename: filename.clone(),
                scale: Vector3::from(s),
            }
        }
    })
}

struct Tree<'a> {
    link_index: HashMap<&'a str, usize>,
    /// Child joints (URDF indices) of each link, in file order.
    children: Vec<Vec<usize>>,
}

fn joint_kind(j: &urdf_rs::Joint) -> Result<Option<JointType>, Error> {
    use urdf_rs::JointType as T;
    match j.joint_type {
        T::Revolute => Ok(Some(JointType::Revolute)),
        T::Continuous => Ok(Some(JointType::Continuous)),
        T::Prismatic => Ok(Some(JointType::Prismatic)),
        T::Fixed => Ok(None),
        ref other => Err(Error::UnsupportedJoint {
            joint: j.name.clone(),
            kind: format!("{other:?}").to_lowercase(),
        }),
    }
}

fn limits(j: &urdf_rs::Joint, kind: JointType) -> Result<JointLimits, Error> {
    let name = || format!("joint `{}`", j.name);
    let l = &j.limit;
    // URDF 1.2 writes an absent limit as ±∞ (urdf-rs); effort/velocity then mean no limit.
    for (field, v) in [("limit lower", l.lower), ("limit upper", l.upper)] {
        if v.is_nan() {
            return Err(Error::NonFiniteValue {
                element: name(),
                field,
                value: v,
            });
        }
    }
    for (field, v) in [("limit effort", l.effort), ("limit velocity", l.velocity)] {
        if v.is_nan() {
            return Err(Error::NonFiniteValue {
                element: name(),
                field,
                value: v,
            });
        }
        if v < 0.0 {
            return Err(Error::InvalidLimits {
                joint: j.name.clone(),
                reason: format!("{field} {v} is negative"),
            });
        }
    }
    let unlimited = |v: f64| if v > 0.0 { v } else { f64::INFINITY };
    let (lower, upper) = match kind {
        JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
        _ => {
            if l.lower > l.upper {
                return Err(Error::InvalidLimits {
                    joint: j.name.clone(),
                    reason: format!("lower {} is above upper {}", l.lower, l.upper),
                });
            }
            (l.lower, l.upper)
        }
    };
    Ok(JointLimits {
        lower,
        upper,
        velocity: unlimited(l.velocity),
        effort: unlimited(l.effort),
    })
}

fn tree(robot: &urdf_rs::Robot) -> Result<(Tree<'_>, usize), Error> {
    if robot.links.is_empty() {
        return Err(Error::NoLinks);
    }
    let mut link_index = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(Error::DuplicateName {
                kind: "link",
                name: l.name.clone(),
            });
        }
    }
    let mut joint_names = HashMap::new();
    let mut children = vec![Vec::new(); robot.links.len()];
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    for (ji, j) in robot.joints.iter().enumerate() {
        if joint_names.insert(j.name.as_str(), ji).is_some() {
            return Err(Error::DuplicateName {
                kind: "joint",
                name: j.name.clone(),
            });
        }
        let find = |role, link: &str| {
            link_index
                .get(link)
                .copied()
                .ok_or_else(|| Error::UnknownLink {
                    joint: j.name.clone(),
                    role,
                    link: link.to_owned(),
                })
        };
        let p = find("parent", &j.parent.link)?;
        let c = find("child", &j.child.link)?;
        if let Some(other) = parent_joint[c] {
            return Err(Error::NotATree(format!(
                "link `{}` is the child of both joint `{}` and joint `{}`",
                j.child.link, robot.joints[other].name, j.name
            )));
        }
        if p == c {
            return Err(Error::NotATree(format!(
                "joint `{}` connects link `{}` to itself",
                j.name, j.child.link
            )));
        }
        parent_joint[c] = Some(ji);
        children[p].push(ji);
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(Error::NotATree(
                "every link has a parent joint (the joints form a loop)".into(),
            ));
        }
        _ => {
            return Err(Error::SeveralRoots {
                roots: roots.iter().map(|&l| robot.links[l].name.clone()).collect(),
            });
        }
    };
    Ok((
        Tree {
            link_index,
            children,
        },
        root,
    ))
}

fn build(robot: &urdf_rs::Robot, options: &LoadOptions) -> Result<Model, Error> {
    let (tree, root) = tree(robot)?;

    // Validate every joint up front so errors name the joint even when it is never visited.
    let mut kinds = Vec::with_capacity(robot.joints.len());
    for j in &robot.joints {
        let name = || format!("joint `{}`", j.name);
        check_finite_field(&name, "origin", &[j.origin.xyz.0, j.origin.rpy.0].concat())?;
        let kind = joint_kind(j)?;
        if kind.is_some() {
            check_finite_field(&name, "axis", &j.axis.xyz.0)?;
            if Vector3::from(j.axis.xyz.0).norm() < 1e-12 {
                return Err(Error::ZeroAxis {
                    joint: j.name.clone(),
                });
            }
            if let Some(d) = &j.dynamics {
                check_finite_field(&name, "dynamics", &[d.damping, d.friction])?;
            }
        }
        kinds.push(kind);
    }
    let moving_name = |name: &str| {
        robot
            .joints
            .iter()
            .zip(&kinds)
            .any(|(j, k)| j.name == name && k.is_some())
    };
    let mut locked: HashMap<&str, f64> = HashMap::new();
    for (name, value) in &options.locked_joints {
        if !moving_name(name) {
            return Err(Error::UnknownLockedJoint(name.clone()));
        }
        if !value.is_finite() {
            return Err(Error::NonFiniteValue {
                element: format!("joint `{name}`"),
                field: "locked position",
                value: *value,
            });
        }
        locked.insert(name.as_str(), *value);
    }
    for j in &robot.joints {
        if let Some(m) = &j.mimic {
            if !moving_name(&m.joint) {
                return Err(Error::MimicTarget {
                    joint: j.name.clone(),
                    target: m.joint.clone(),
                });
            }
            if options.mimic == MimicPolicy::Lock {
                locked
                    .entry(j.name.as_str())
                    .or_insert(m.offset.unwrap_or(0.0));
            }
        }
    }

    let mut joints: Vec<Joint> = Vec::new();
    let mut bodies: Vec<Inertia> = Vec::new();
    let mut base_inertia = Inertia::zero();
    let mut frames: Vec<Frame> = Vec::new();
    let mut collisions: Vec<Collision> = Vec::new();
    let mut visited = vec![false; robot.links.len()];

    // Depth-first, children in file order. A stack item is a link to visit, attached to a
    // joint (`Attach::Joint`), or the child link of a moving URDF joint whose model index is
    // assigned when it is popped, so that indices follow the visiting order.
    enum Attach {
        Joint(Option<JointId>, Se3),
        NewJoint(usize, Option<JointId>, Se3),
    }
    let mut stack: Vec<(usize, Attach)> = vec![(root, Attach::Joint(None, Se3::identity()))];
    while let Some((li, attach)) = stack.pop() {
        let (attached, joint_from_link) = match attach {
            Attach::Joint(a, x) => (a, x),
            Attach::NewJoint(ji, parent, parent_from_joint) => {
                let uj = &robot.joints[ji];
                let kind = kinds[ji]
                    .ok_or_else(|| Error::NotATree(format!("joint `{}` is not moving", uj.name)))?;
                if uj.mimic.is_some() {
                    tracing::warn!(joint = %uj.name, "mimic joint loaded as an independent joint");
                }
                let id = JointId(joints.len());
                joints.push(Joint {
                    name: uj.name.clone(),
                    kind,
                    axis: Axis::from_vector(&Vector3::from(uj.axis.xyz.0)),
                    parent,
                    parent_from_joint,
                    limits: limits(uj, kind)?,
                    damping: uj.dynamics.as_ref().map_or(0.0, |d| d.damping),
                    friction: uj.dynamics.as_ref().map_or(0.0, |d| d.friction),
                    armature: 0.0,
                    mimic: uj.mimic.as_ref().map(|m| Mimic {
                        leader: m.joint.clone(),
                        multiplier: m.multiplier.unwrap_or(1.0),
                        offset: m.offset.unwrap_or(0.0),
                    }),
                    child_link: uj.child.link.clone(),
                });
                bodies.push(Inertia::zero());
                (Some(id), Se3::identity())
            }
        };
        visited[li] = true;
        let link = &robot.links[li];
        let fid = crate::model::FrameId(frames.len());
        frames.push(Frame {
            name: link.name.clone(),
            parent: attached,
            joint_from_frame: joint_from_link,
        });
        let inertia = link_inertia(link)?.transformed(&joint_from_link);
        match attached {
            Some(j) => bodies[j.0] = bodies[j.0].add(&inertia),
            None => base_inertia = base_inertia.add(&inertia),
        }
        for c in &link.collision {
            let name = || format!("link `{}` collision", link.name);
            check_finite_field(&name, "origin", &[c.origin.xyz.0, c.origin.rpy.0].concat())?;
            collisions.push(Collision {
                frame: fid,
                frame_from_shape: pose(&c.origin),
                shape: shape(&link.name, &c.geometry)?,
            });
        }
        let mut pushes = Vec::with_capacity(tree.children[li].len());
        for &ji in &tree.children[li] {
            let uj = &robot.joints[ji];
            let child = tree.link_index[uj.child.link.as_str()];
            let origin = joint_from_link.compose(&pose(&uj.origin));
            match (kinds[ji], locked.get(uj.name.as_str())) {
                (Some(_), None) => pushes.push((child, Attach::NewJoint(ji, attached, origin))),
                (Some(kind), Some(&value)) => {
                    // A locked joint is a fixed joint at the locked position.
                    let axis = Axis::from_vector(&Vector3::from(uj.axis.xyz.0));
                    let motion = match kind {
                        JointType::Prismatic => {
                            Se3::new(nalgebra::Matrix3::identity(), axis.vector() * value)
                        }
                        _ => Se3::new(
                            crate::model::axis_rotation(&axis.vector(), value.sin(), value.cos()),
                            Vector3::zeros(),
                        ),
                    };
                    pushes.push((child, Attach::Joint(attached, origin.compose(&motion))));
                }
                (None, _) => pushes.push((child, Attach::Joint(attached, origin))),
            }
        }
        // Reverse so that the first child in the file is visited first.
        stack.extend(pushes.into_iter().rev());
    }
    if let Some(l) = visited.iter().position(|v| !v) {
        return Err(Error::NotATree(format!(
            "link `{}` is not reachable from the root link `{}` (its joints form a loop)",
            robot.links[l].name, robot.links[root].name
        )));
    }
    for (j, b) in joints.iter().zip(&bodies) {
        if b.mass == 0.0 {
            tracing::debug!(joint = %j.name, "moving body has zero mass");
        }
    }
    let n = joints.len();
    let mut supports: Vec<Vec<usize>> = Vec::with_capacity(n);
    for j in &joints {
        let mut s = match j.parent {
            Some(p) => supports[p.0].clone(),
            None => Vec::new(),
        };
        s.push(supports.len());
        supports.push(s);
    }
    let mut subtree_end: Vec<usize> = (1..=n).collect();
    for i in (0..n).rev() {
        if let Some(p) = joints[i].parent {
            subtree_end[p.0] = subtree_end[p.0].max(subtree_end[i]);
        }
    }
    let origin_rotation_identity = joints
        .iter()
        .map(|j| j.parent_from_joint.rotation == nalgebra::Matrix3::identity())
        .collect();
    let frame_is_joint: Vec<bool> = frames
        .iter()
        .map(|f| f.parent.is_some() && f.joint_from_frame == Se3::identity())
        .collect();
    let frame_rotation_identity = frames
        .iter()
        .map(|f| f.joint_from_frame.rotation == nalgebra::Matrix3::identity())
        .collect();
    let composed_frames = (0..frames.len())
        .filter(|&k| frames[k].parent.is_some() && !frame_is_joint[k])
        .collect();
    let revolute: Vec<usize> = (0..joints.len())
        .filter(|&i| joints[i].kind != JointType::Prismatic)
        .collect();
    let mut trig_slot = vec![0; joints.len()];
    for (k, &i) in revolute.iter().enumerate() {
        trig_slot[i] = k;
    }
    static NEXT_UID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
    Ok(Model {
        uid: NEXT_UID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
        name: robot.name.clone(),
        origin_rotation_identity,
        frame_is_joint,
        frame_rotation_identity,
        composed_frames,
        revolute,
        trig_slot,
        joints,
        principal: bodies.iter().map(Inertia::is_principal).collect(),
        bodies,
        base_inertia,
        frames,
        collisions,
        gravity: Vector3::new(0.0, 0.0, -9.81),
        source_dir: None,
        supports,
        subtree_end,
    })
}

/// Resolves URDF mesh filenames (`package://pkg/…`, `file://…`, absolute or relative paths)
/// against a search path, without ROS.
#[derive(Clone, Debug, Default)]
pub struct MeshResolver {
    /// Directories that contain ROS packages (each `pkg` a subdirectory).
    pub package_roots: Vec<PathBuf>,
}

impl MeshResolver {
    /// A resolver with the given package roots.
    pub fn new(package_roots: Vec<PathBuf>) -> Self {
        Self { package_roots }
    }

    /// A resolver whose package roots come from `ROS_PACKAGE_PATH` (if set).
    pub fn from_env() -> Self {
        let roots = std::env::var_os("ROS_PACKAGE_PATH")
            .map(|p| std::env::split_paths(&p).collect())
            .unwrap_or_default();
        Self {
            package_roots: roots,
        }
    }

    /// The path of an existing file for `filename`. `base_dir` is the URDF's directory
    /// (relative paths resolve against it, and a `package://pkg` is also looked up among its
    /// ancestors named `pkg`).
    pub fn resolve(&self, filename: &str, base_dir: Option<&Path>) -> Result<PathBuf, Error> {
        let mut candidates: Vec<PathBuf> = Vec::new();
        if let Some(rest) = filename.strip_prefix("package://") {
            let (pkg, sub) = rest.split_once('/').unwrap_or((rest, ""));
            for root in &self.package_roots {
                candidates.push(root.join(pkg).join(sub));
            }
            if let Some(dir) = base_dir {
                for anc in dir.ancestors() {
                    if anc.file_name().is_some_and(|n| n == pkg) {
                        candidates.push(anc.join(sub));
                    }
                }
                candidates.push(dir.join(sub));
            }
        } else if let Some(abs) = filename.strip_prefix("file://") {
            candidates.push(PathBuf::from(abs));
        } else {
            let p = Path::new(filename);
            if p.is_absolute() {
                candidates.push(p.to_owned());
            } else if let Some(dir) = base_dir {
                candidates.push(dir.join(p));
            } else {
                candidates.push(p.to_owned());
            }
        }
        match candidates.iter().find(|c| c.is_file()) {
            Some(found) => Ok(found.clone()),
            None => Err(Error::MeshNotFound {
                filename: filename.to_owned(),
                searched: candidates,
            }),
        }
    }
}

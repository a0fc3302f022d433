//! The paper's test set-up on the RV-4F: the pick-and-place cycle along straight lines with a
//! fixed tool orientation, and a second RV-4F that moves into the first near t = 4 s.

use nalgebra::Vector3;
use rac_kinematics::{Data, Model, Se3, forward_kinematics};

use crate::Error;
use crate::contact::ContactConfig;
use crate::scenario::Intruder;
use crate::trajectory::{CartesianPath, JointQuintic, Segment, inverse_kinematics};

/// The cycle and its events.
#[derive(Clone, Debug)]
pub struct PaperCycle {
    /// The tool path.
    pub path: CartesianPath,
    /// Start configuration (at rest).
    pub q0: Vec<f64>,
    /// Time the payload is picked up (s).
    pub pick: f64,
    /// Time it is released in the hole (s).
    pub release: f64,
    /// When the lift ends and the hold starts (s).
    pub hold_start: f64,
}

/// The start configuration: elbow up, forearm forward, tool pointing down.
pub const RV4F_START: [f64; 6] = [0.0, 0.2, 1.9, 0.0, 1.05, 0.0];

/// The pick-and-place cycle of the paper's tests (12 s): from the start point to the object
/// (1.5 s), dwell and pick (0.5 s), lift 15 cm (1 s), hold (3 s), move above the hole
/// (1.5 s), place 12 cm down (1 s), dwell and release (0.5 s), return (1.5 s), rest (1.5 s).
pub fn paper_cycle(model: &Model, tip: &str) -> Result<PaperCycle, Error> {
    let tipf = model.frame_id(tip)?;
    let mut kin = Data::new(model);
    forward_kinematics(model, &mut kin, &RV4F_START)?;
    let x0 = *kin.world_from_frame(tipf);
    let p0 = x0.translation;
    let pick = p0 + Vector3::new(0.06, -0.15, -0.12);
    let lift = pick + Vector3::new(0.0, 0.0, 0.15);
    let above = p0 + Vector3::new(0.06, 0.15, 0.03);
    let place = above - Vector3::new(0.0, 0.0, 0.12);
    let seg = |to, duration, label| Segment {
        to,
        duration,
        label,
    };
    let segments = vec![
        seg(p0, 0.5, "rest"),
        seg(pick, 1.5, "to object"),
        seg(pick, 0.5, "pick"),
        seg(lift, 1.0, "lift"),
        seg(lift, 3.0, "hold"),
        seg(above, 1.5, "to hole"),
        seg(place, 1.0, "place"),
        seg(place, 0.5, "release"),
        seg(p0, 1.5, "return"),
        seg(p0, 1.0, "rest"),
    ];
    let path = CartesianPath {
        start: p0,
        rotation: x0.rotation,
        segments,
    };
    // Every waypoint must be reachable.
    let mut q = RV4F_START.to_vec();
    for s in &path.segments {
        q = inverse_kinematics(model, tipf, &Se3::new(x0.rotation, s.to), &q, 1e-9)?;
    }
    Ok(PaperCycle {
        path,
        q0: RV4F_START.to_vec(),
        pick: 2.25,
        release: 9.75,
        hold_start: 4.0,
    })
}

/// A second RV-4F facing the first at `distance` along +x, whose tool sweeps into the first
/// robot's tool at the hold pose near `t_hit`: it moves from its rest pose to a pose that
/// overlaps the first tool by `overlap` metres in 0.6 s, and back 0.15 s later.
pub fn paper_intruder(
    model: &Model,
    tip: &str,
    target: &Vector3<f64>,
    t_hit: f64,
    overlap: f64,
) -> Result<Intruder, Error> {
    let tipf = model.frame_id(tip)?;
    let distance = 0.85;
    let rz = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    let world_from_base = Se3::new(*rz.matrix(), Vector3::new(distance, 0.0, 0.0));
    let rest = vec![0.0, -0.3, 1.9, 0.0, 1.0, 0.0];
    // Aim the other tool at the target from the side, pushing `overlap` beyond its surface.
    let mut kin = Data::new(model);
    forward_kinematics(model, &mut kin, &rest)?;
    let rot = kin.world_from_frame(tipf).rotation;
    let approach = Vector3::new(-1.0, 0.0, 0.0); // towards the first robot, in the world
    // Both grippers are 3 cm cylinders: centres 6 cm − overlap apart.
    let goal_world = target - approach * (0.06 - overlap);
    let goal_base = world_from_base.inverse().transform_point(&goal_world);
    let hit = inverse_kinematics(model, tipf, &Se3::new(rot, goal_base), &rest, 1e-6)?;
    let moves = vec![
        JointQuintic {
            from: rest.clone(),
            to: hit.clone(),
            t0: t_hit - 0.6,
            t1: t_hit,
        },
        JointQuintic {
            from: hit,
            to: rest,
            t0: t_hit + 0.15,
            t1: t_hit + 0.75,
        },
    ];
    Ok(Intruder {
        model: model.clone(),
        world_from_base,
        moves,
        contact: ContactConfig::default(),
        capsule_radius: 0.04,
    })
}

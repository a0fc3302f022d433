//! Recursive Newton–Euler: inverse dynamics, gravity, nonlinear effects, energy.

use nalgebra::{DVector, Vector3};
use rac_kinematics::{
    Axis, Force, Joint, JointType, Model, Motion, Se3, check_vector, joint_placements_unchecked,
    local_placements_unchecked,
};

use crate::data::Data;
use crate::error::Error;
use crate::pair::Pair3;
use wide::f64x2;

/// The joint's motion subspace in its own frame.
#[inline]
pub(crate) fn local_axis(j: &Joint) -> Motion {
    let a = j.axis.vector();
    match j.kind {
        JointType::Prismatic => Motion::new(a, Vector3::zeros()),
        _ => Motion::new(Vector3::zeros(), a),
    }
}

/// `(v, a) + S (x₀, x₁)` for the joint's motion subspace `S` (in its own frame), the pair
/// `(lin, ang)` holding the two motions' linear and angular parts: one coordinate changes
/// for a coordinate axis, as in Pinocchio's joint models. A product with one of `S`'s zeros
/// is a zero, so this is the generic sum up to the sign of a zero.
#[inline(always)]
fn add_subspace(j: &Joint, lin: &mut Pair3, ang: &mut Pair3, x: f64x2) {
    let part = match j.kind {
        JointType::Prismatic => lin,
        _ => ang,
    };
    match &j.axis {
        Axis::X => part.x += x,
        Axis::Y => part.y += x,
        Axis::Z => part.z += x,
        Axis::Other(u) => {
            part.x += f64x2::splat(u.x) * x;
            part.y += f64x2::splat(u.y) * x;
            part.z += f64x2::splat(u.z) * x;
        }
    }
}

/// `w × (a x)` for a unit axis `a`, written out for the coordinate axes (the generic cross
/// product's terms with a zero factor left out).
#[inline(always)]
fn cross_axis(w: &Vector3<f64>, axis: &Axis, x: f64) -> Vector3<f64> {
    match axis {
        Axis::X => Vector3::new(0.0, w.z * x, -(w.y * x)),
        Axis::Y => Vector3::new(-(w.z * x), 0.0, w.x * x),
        Axis::Z => Vector3::new(w.y * x, -(w.x * x), 0.0),
        Axis::Other(u) => w.cross(&(u * x)),
    }
}

/// `m ×ₘ (S x)`: for a hinge `S x = [0; a x]`, so `[m_lin × a x; m_ang × a x]`; for a slide
/// `S x = [a x; 0]`, so `[m_ang × a x; 0]`.
#[inline(always)]
fn cross_subspace(m: &Motion, j: &Joint, x: f64) -> Motion {
    match j.kind {
        JointType::Prismatic => Motion::new(cross_axis(&m.angular, &j.axis, x), Vector3::zeros()),
        _ => Motion::new(
            cross_axis(&m.linear, &j.axis, x),
            cross_axis(&m.angular, &j.axis, x),
        ),
    }
}

/// `Sᵀ f`: one entry of `f` for a coordinate axis.
#[inline(always)]
fn subspace_dot(j: &Joint, f: &Force) -> f64 {
    let part = match j.kind {
        JointType::Prismatic => &f.linear,
        _ => &f.angular,
    };
    match &j.axis {
        Axis::X => part.x,
        Axis::Y => part.y,
        Axis::Z => part.z,
        Axis::Other(u) => u.dot(part),
    }
}

/// Forward/backward passes in joint frames, placements already computed. Armature is
/// included when `armature` is true. Leaves body velocities and accelerations (gravity
/// included) in `data.v`, `data.a`.
pub(crate) fn rnea_passes(
    model: &Model,
    data: &mut Data,
    v: &[f64],
    a: &[f64],
    fext: Option<&[Force]>,
) {
    // The arms rac ships with the size a constant (the loop unrolled); any other the same
    // body.
    match model.nv() {
        6 => rnea_forward(model, data, v, a, fext, 6),
        7 => rnea_forward(model, data, v, a, fext, 7),
        n => rnea_forward(model, data, v, a, fext, n),
    }
}

/// [`rnea_passes`] on `n` joints, every array cut to `n` entries first so that the loop's
/// indices need no bounds checks (a parent's index is checked still).
#[inline(always)]
fn rnea_forward(
    model: &Model,
    data: &mut Data,
    v: &[f64],
    a: &[f64],
    fext: Option<&[Force]>,
    n: usize,
) {
    let g = model.gravity();
    let a0 = Pair3::new(&Vector3::zeros(), &-g);
    let zero = Pair3::new(&Vector3::zeros(), &Vector3::zeros());
    let Data {
        kin,
        v: body_v,
        a: body_a,
        f: body_f,
        ..
    } = data;
    let (joints, inertias) = (&model.joints()[..n], &model.body_inertias()[..n]);
    let (body_v, body_a, body_f) = (&mut body_v[..n], &mut body_a[..n], &mut body_f[..n]);
    let (v, a) = (&v[..n], &a[..n]);
    let fext = fext.map(|f| &f[..n]);
    for i in 0..n {
        let joint = &joints[i];
        let x = kin.parent_from_joint(i);
        // The body's velocity in lane 0 and its acceleration in lane 1, moved together:
        // v_i = X⁻¹ v_p + S q̇_i, a_i = X⁻¹ a_p + S q̈_i + v_i ×ₘ S q̇_i (the root's parent is
        // at rest, accelerating at −g), with `S`'s zeros left out.
        let (l, w) = match joint.parent {
            Some(p) => {
                let (vp, ap) = (&body_v[p.0], &body_a[p.0]);
                (
                    Pair3::new(&vp.linear, &ap.linear),
                    Pair3::new(&vp.angular, &ap.angular),
                )
            }
            None => (a0, zero),
        };
        let mut lin = l.sub(&w.crossed_by(&x.translation)).tr_mul_by(&x.rotation);
        let mut ang = w.tr_mul_by(&x.rotation);
        add_subspace(joint, &mut lin, &mut ang, f64x2::from([v[i], a[i]]));
        let vi = Motion::new(lin.lane(0), ang.lane(0));
        let c = cross_subspace(&vi, joint, v[i]);
        lin = lin.add(&Pair3::new(&Vector3::zeros(), &c.linear));
        ang = ang.add(&Pair3::new(&Vector3::zeros(), &c.angular));
        // The body's momentum `I v_i` in lane 0 and `I a_i` in lane 1 (`Inertia::mul_motion`
        // lane by lane).
        let inertia = &inertias[i];
        let hl = lin.sub(&ang.crossed_by(&inertia.com)).scale(inertia.mass);
        let ha = ang
            .mul_by(&inertia.rot_inertia)
            .add(&hl.crossed_by(&inertia.com));
        let ia = Force::new(hl.lane(1), ha.lane(1));
        let mut f = ia + vi.cross_force(&Force::new(hl.lane(0), ha.lane(0)));
        if let Some(fe) = fext {
            f = f - fe[i];
        }
        body_v[i] = vi;
        body_a[i] = Motion::new(lin.lane(1), ang.lane(1));
        body_f[i] = f;
    }
}

/// [`rnea_backward`] into `Data::tau`.
pub(crate) fn rnea_backward_tau(model: &Model, data: &mut Data, a: &[f64]) {
    rnea_backward(model, data, a, Out::Tau);
}

/// Backward pass: projects the body forces on the joint axes into `out`.
///
/// A joint whose parent is the joint before it (every joint of a chain) hands the parent's
/// force on in registers instead of through `data.f`: that parent's other children come
/// after it and were added in memory already, so the sum is the same, term by term, and
/// the next step does not wait on a store and its reload (`data.f` keeps the forward
/// pass's forces for those joints; nothing reads it after this pass).
fn rnea_backward(model: &Model, data: &mut Data, a: &[f64], out: Out) {
    let mut carried: Option<Force> = None;
    for i in (0..model.nv()).rev() {
        let joint = &model.joints()[i];
        let fi = carried.take().unwrap_or(data.f[i]);
        let t = subspace_dot(joint, &fi) + joint.armature * a[i];
        match out {
            Out::Tau => data.tau[i] = t,
            Out::Nle => data.nle[i] = t,
        }
        if let Some(p) = joint.parent {
            let fp = data.kin.parent_from_joint(i).act_force(&fi);
            if p.0 + 1 == i {
                carried = Some(data.f[p.0] + fp);
            } else {
                data.f[p.0] += fp;
            }
        }
    }
}

#[derive(Clone, Copy)]
enum Out {
    Tau,
    Nle,
}

fn check3(model: &Model, data: &Data, q: &[f64], v: &[f64], a: &[f64]) -> Result<(), Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    check_vector("v", v, model.nv())?;
    check_vector("a", a, model.nv())?;
    Ok(())
}

/// Checks one finite external force per joint.
pub(crate) fn check_fext(model: &Model, fext: &[Force]) -> Result<(), Error> {
    if fext.len() != model.nv() {
        return Err(rac_kinematics::Error::DimensionMismatch {
            what: "fext",
            expected: model.nv(),
            got: fext.len(),
        }
        .into());
    }
    for (i, f) in fext.iter().enumerate() {
        if !f
            .linear
            .as_slice()
            .iter()
            .chain(f.angular.as_slice())
            .all(|x| x.is_finite())
        {
            return Err(rac_kinematics::Error::NonFiniteInput {
                what: "fext",
                index: i,
                value: f64::NAN,
            }
            .into());
        }
    }
    Ok(())
}

/// Inverse dynamics `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)` (armature included) by the recursive
/// Newton–Euler algorithm. `q`, `v`, `a` have length nv; the result is in [`Data::tau`].
/// Like Pinocchio's, it works in the joint frames: it leaves only the local placements in
/// `data.kin` (run [`rac_kinematics::forward_kinematics`] before reading world placements).
pub fn rnea<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
) -> Result<&'d DVector<f64>, Error> {
    check3(model, data, q, v, a)?;
    // RNEA runs in the joint frames: the local placements are all it needs.
    local_placements_unchecked(model, &mut data.kin, q);
    rnea_passes(model, data, v, a, None);
    rnea_backward(model, data, a, Out::Tau);
    crate::error::finite_result("rnea", data.tau.as_slice())?;
    Ok(&data.tau)
}

/// [`rnea`] with external spatial forces acting on the bodies, one per joint, each expressed
/// in that joint's frame (Pinocchio's convention; see [`world_force_in_joint_frame`]):
/// `τ = M q̈ + C q̇ + g − Σ Jᵢᵀ fᵢ`.
pub fn rnea_with_external_forces<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
    a: &[f64],
    fext: &[Force],
) -> Result<&'d DVector<f64>, Error> {
    check3(model, data, q, v, a)?;
    check_fext(model, fext)?;
    // RNEA runs in the joint frames: the local placements are all it needs.
    local_placements_unchecked(model, &mut data.kin, q);
    rnea_passes(model, data, v, a, Some(fext));
    rnea_backward(model, data, a, Out::Tau);
    crate::error::finite_result("rnea", data.tau.as_slice())?;
    Ok(&data.tau)
}

/// [`rnea_with_external_forces`] on the placements already in `data.kin` (after
/// [`rac_kinematics::forward_kinematics_unchecked`] or [`joint_placements_unchecked`] at the
/// same `q`): the plant's later integrator stages, which place the joints for their contact
/// forces first, as [`crate::aba_with_external_forces_from_placements`] does for ABA.
/// Placements from another `q` give another configuration's torques: the caller guarantees
/// they match.
pub fn rnea_with_external_forces_from_placements<'d>(
    model: &Model,
    data: &'d mut Data,
    v: &[f64],
    a: &[f64],
    fext: &[Force],
) -> Result<&'d DVector<f64>, Error> {
    data.check(model)?;
    check_vector("v", v, model.nv())?;
    check_vector("a", a, model.nv())?;
    check_fext(model, fext)?;
    rnea_passes(model, data, v, a, Some(fext));
    rnea_backward(model, data, a, Out::Tau);
    crate::error::finite_result("rnea", data.tau.as_slice())?;
    Ok(&data.tau)
}

/// Generalized gravity `g(q) = rnea(q, 0, 0)`, the torque that holds the arm still, in
/// [`Data::gravity`]. Computed from composite masses and first moments only (no velocity
/// or acceleration terms), which is several times cheaper than the full RNEA.
pub fn gravity<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
) -> Result<&'d DVector<f64>, Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    joint_placements_unchecked(model, &mut data.kin, q);
    let minus_g = -model.gravity();
    for (i, b) in model.body_inertias().iter().enumerate() {
        data.mass_c[i] = b.mass;
        data.h_c[i] = data.kin.world_from_joint(i).transform_point(&b.com) * b.mass;
    }
    // A chain parent's composite handed on in registers, as in `rnea_backward`.
    let mut carried = None;
    for j in (0..model.nv()).rev() {
        let joint = &model.joints()[j];
        let (m, h) = carried.take().unwrap_or((data.mass_c[j], data.h_c[j]));
        let a = data.kin.world_axis(j);
        data.g[j] = match joint.kind {
            JointType::Prismatic => a.dot(&minus_g) * m,
            _ => {
                let p = &data.kin.world_from_joint(j).translation;
                p.cross(a).dot(&minus_g) * m + a.dot(&h.cross(&minus_g))
            }
        };
        if let Some(p) = joint.parent {
            if p.0 + 1 == j {
                carried = Some((data.mass_c[p.0] + m, data.h_c[p.0] + h));
            } else {
                data.mass_c[p.0] += m;
                data.h_c[p.0] += h;
            }
        }
    }
    Ok(&data.g)
}

/// Nonlinear effects `h(q, q̇) = C(q, q̇) q̇ + g(q) = rnea(q, q̇, 0)`.
pub fn nonlinear_effects<'d>(
    model: &Model,
    data: &'d mut Data,
    q: &[f64],
    v: &[f64],
) -> Result<&'d DVector<f64>, Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    check_vector("v", v, model.nv())?;
    // RNEA runs in the joint frames: the local placements are all it needs.
    local_placements_unchecked(model, &mut data.kin, q);
    let zeros = std::mem::take(&mut data.zeros);
    rnea_passes(model, data, v, zeros.as_slice(), None);
    rnea_backward(model, data, zeros.as_slice(), Out::Nle);
    data.zeros = zeros;
    crate::error::finite_result("nonlinear effects", data.nle.as_slice())?;
    Ok(&data.nle)
}

/// A force `force` (N, world axes) applied at the world point `point` on the body of joint
/// `joint`, as the spatial force in that joint's frame that [`rnea_with_external_forces`]
/// and [`crate::aba_with_external_forces`] take. Uses the placements of the last update.
pub fn world_force_in_joint_frame(
    kin: &rac_kinematics::Data,
    joint: usize,
    force: &Vector3<f64>,
    point: &Vector3<f64>,
) -> Force {
    let world = Force::new(*force, point.cross(force));
    kin.world_from_joint(joint).act_inv_force(&world)
}

/// Kinetic and potential energy `(T, V)` at `(q, q̇)`: `T = ½ q̇ᵀ M q̇` (armature included),
/// `V = −Σ mᵢ gᵀ cᵢ` (zero at the world origin).
pub fn energy(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) -> Result<(f64, f64), Error> {
    check_vector("q", q, model.nq())?;
    data.check(model)?;
    check_vector("v", v, model.nv())?;
    joint_placements_unchecked(model, &mut data.kin, q);
    let mut t = 0.0;
    let mut pot = 0.0;
    for (i, joint) in model.joints().iter().enumerate() {
        let x: &Se3 = data.kin.parent_from_joint(i);
        let vj = local_axis(joint) * v[i];
        let vi = match joint.parent {
            Some(p) => x.act_inv_motion(&data.v[p.0]) + vj,
            None => vj,
        };
        data.v[i] = vi;
        let b = &model.body_inertias()[i];
        t += b.kinetic_energy(&vi) + 0.5 * joint.armature * v[i] * v[i];
        pot -= b.mass
            * model
                .gravity()
                .dot(&data.kin.world_from_joint(i).transform_point(&b.com));
    }
    Ok((t, pot))
}

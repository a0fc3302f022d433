//! Every class of bad input yields a typed error that names the offending element.

use rac_kinematics::{
    Data, Error, LoadOptions, MeshResolver, MimicPolicy, Model, Shape, forward_kinematics,
    frame_jacobian_at,
};

const GOOD_LINK: &str = r#"<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>"#;

fn two_links(joint: &str, l2_inertial: &str) -> String {
    format!(
        r#"<robot name="r"><link name="base"/><link name="l1">{GOOD_LINK}</link><link name="l2">{l2_inertial}</link>
        <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
          <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
        {joint}</robot>"#
    )
}

fn j2(kind: &str, extra: &str) -> String {
    format!(
        r#"<joint name="j2" type="{kind}"><parent link="l1"/><child link="l2"/>{extra}</joint>"#
    )
}

fn err(urdf: &str) -> Error {
    match Model::from_urdf_str(urdf) {
        Ok(_) => panic!("loaded a bad URDF:\n{urdf}"),
        Err(e) => e,
    }
}

fn assert_names(e: &Error, needle: &str) {
    let msg = e.to_string();
    assert!(
        msg.contains(needle),
        "error `{msg}` does not name `{needle}`"
    );
}

#[test]
fn malformed_xml() {
    let e = err("<robot name='r'><link name='a'></robot>");
    assert!(matches!(e, Error::Parse(_)), "{e}");
}

#[test]
fn unknown_parent_and_child() {
    let u = two_links(
        r#"<joint name="j2" type="fixed"><parent link="nope"/><child link="l2"/></joint>"#,
        GOOD_LINK,
    );
    let e = err(&u);
    assert!(matches!(e, Error::UnknownLink { .. }));
    assert_names(&e, "nope");
    assert_names(&e, "j2");
    let u = two_links(
        r#"<joint name="j2" type="fixed"><parent link="l1"/><child link="ghost"/></joint>"#,
        GOOD_LINK,
    );
    assert_names(&err(&u), "ghost");
}

#[test]
fn several_roots() {
    let u = two_links("", GOOD_LINK);
    let e = err(&u);
    assert!(matches!(e, Error::SeveralRoots { .. }));
    assert_names(&e, "l2");
}

#[test]
fn loops() {
    // l2 has two parents.
    let u = two_links(
        &format!(
            "{}{}",
            j2("fixed", ""),
            r#"<joint name="j3" type="fixed"><parent link="base"/><child link="l2"/></joint>"#
        ),
        GOOD_LINK,
    );
    let e = err(&u);
    assert!(matches!(e, Error::NotATree(_)));
    assert_names(&e, "l2");
    // A detached cycle l2 -> l3 -> l2 beside a proper root.
    let u = String::from(
        r#"<robot name="r"><link name="base"/><link name="l2"/><link name="l3"/>
        <joint name="a" type="fixed"><parent link="l2"/><child link="l3"/></joint>
        <joint name="b" type="fixed"><parent link="l3"/><child link="l2"/></joint></robot>"#,
    );
    let e = err(&u);
    assert!(matches!(e, Error::NotATree(_)), "{e}");
    assert_names(&e, "l2");
}

#[test]
fn floating_and_planar_joints() {
    for kind in ["floating", "planar"] {
        let e = err(&two_links(&j2(kind, ""), GOOD_LINK));
        assert!(matches!(e, Error::UnsupportedJoint { .. }));
        assert_names(&e, "j2");
        assert_names(&e, kind);
    }
}

#[test]
fn zero_axis() {
    let e = err(&two_links(
        &j2("continuous", r#"<axis xyz="0 0 0"/>"#),
        GOOD_LINK,
    ));
    assert!(matches!(e, Error::ZeroAxis { .. }));
    assert_names(&e, "j2");
}

#[test]
fn negative_and_zero_mass() {
    let neg = r#"<inertial><mass value="-1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>"#;
    let e = err(&two_links(&j2("continuous", ""), neg));
    assert!(matches!(e, Error::InvalidMass { .. }));
    assert_names(&e, "l2");
    let zero = r#"<inertial><mass value="0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>"#;
    let e = err(&two_links(&j2("continuous", ""), zero));
    assert!(matches!(e, Error::InvalidMass { .. }));
    assert_names(&e, "l2");
    // A massless link without inertia is fine.
    assert!(Model::from_urdf_str(&two_links(&j2("continuous", ""), "")).is_ok());
}

#[test]
fn inertia_not_positive_and_triangle() {
    let npd = r#"<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="-0.01" ixy="0" ixz="0" iyz="0"/></inertial>"#;
    let e = err(&two_links(&j2("continuous", ""), npd));
    assert!(matches!(e, Error::InertiaNotPositive { .. }), "{e}");
    assert_names(&e, "l2");
    let tri = r#"<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial>"#;
    let e = err(&two_links(&j2("continuous", ""), tri));
    assert!(matches!(e, Error::TriangleInequality { .. }), "{e}");
    assert_names(&e, "l2");
}

#[test]
fn non_finite_numbers() {
    let e = err(&two_links(
        &j2("continuous", r#"<origin xyz="0 nan 0"/>"#),
        GOOD_LINK,
    ));
    assert!(matches!(e, Error::NonFiniteValue { .. }), "{e}");
    assert_names(&e, "j2");
    let inf = r#"<inertial><mass value="inf"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>"#;
    let e = err(&two_links(&j2("continuous", ""), inf));
    assert!(matches!(e, Error::NonFiniteValue { .. }), "{e}");
    assert_names(&e, "l2");
}

#[test]
fn bad_limits() {
    let e = err(&two_links(
        &j2(
            "revolute",
            r#"<limit lower="1" upper="-1" effort="1" velocity="1"/>"#,
        ),
        GOOD_LINK,
    ));
    assert!(matches!(e, Error::InvalidLimits { .. }));
    assert_names(&e, "j2");
}

#[test]
fn duplicate_names() {
    let u = r#"<robot name="r"><link name="a"/><link name="a"/></robot>"#;
    assert!(matches!(err(u), Error::DuplicateName { .. }));
}

#[test]
fn mimic_of_missing_joint() {
    let e = err(&two_links(
        &j2("continuous", r#"<mimic joint="ghost"/>"#),
        GOOD_LINK,
    ));
    assert!(matches!(e, Error::MimicTarget { .. }));
    assert_names(&e, "ghost");
}

#[test]
fn mimic_policies() {
    let u = two_links(
        &j2(
            "continuous",
            r#"<mimic joint="j1" multiplier="2" offset="0.3"/>"#,
        ),
        GOOD_LINK,
    );
    let independent = Model::from_urdf_str(&u).expect("independent");
    assert_eq!(independent.nv(), 2);
    assert_eq!(
        independent.joints()[1].mimic.as_ref().map(|m| m.multiplier),
        Some(2.0)
    );
    let locked = Model::from_urdf_str_with(
        &u,
        &LoadOptions {
            mimic: MimicPolicy::Lock,
            ..Default::default()
        },
    )
    .expect("locked");
    assert_eq!(locked.nv(), 1);
    assert!(
        (locked.moving_mass() - 2.0).abs() < 1e-12,
        "l2 merged into l1's body"
    );
    let opts = LoadOptions {
        locked_joints: vec![("nope".into(), 0.0)],
        ..Default::default()
    };
    assert!(matches!(
        Model::from_urdf_str_with(&u, &opts),
        Err(Error::UnknownLockedJoint(_))
    ));
}

#[test]
fn wrong_length_and_nan_q() {
    let model = Model::from_urdf_str(&two_links(&j2("continuous", ""), GOOD_LINK)).expect("model");
    let mut data = Data::new(&model);
    assert!(matches!(
        forward_kinematics(&model, &mut data, &[0.0]),
        Err(Error::DimensionMismatch {
            expected: 2,
            got: 1,
            ..
        })
    ));
    let e = forward_kinematics(&model, &mut data, &[0.0, f64::NAN]).expect_err("nan");
    assert!(matches!(e, Error::NonFiniteInput { index: 1, .. }));
    assert!(matches!(
        model.frame_id("nope"),
        Err(Error::UnknownFrame(_))
    ));
}

#[test]
fn missing_mesh_is_an_error_only_on_request() {
    let mesh = r#"<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
      <collision><geometry><mesh filename="package://ghost_pkg/meshes/l2.stl"/></geometry></collision>"#;
    let model = Model::from_urdf_str(&two_links(&j2("continuous", ""), mesh))
        .expect("mesh need not exist to load");
    let Shape::Mesh { filename, .. } = &model.collisions()[0].shape else {
        panic!("not a mesh")
    };
    let e = MeshResolver::new(vec!["/nonexistent".into()])
        .resolve(filename, None)
        .expect_err("missing");
    assert_names(&e, "ghost_pkg");
    // A real file resolves through a package root.
    let dir = std::env::temp_dir().join(format!("rac_mesh_{}", std::process::id()));
    std::fs::create_dir_all(dir.join("ghost_pkg/meshes")).expect("mkdir");
    std::fs::write(dir.join("ghost_pkg/meshes/l2.stl"), b"solid").expect("write");
    let found = MeshResolver::new(vec![dir.clone()])
        .resolve(filename, None)
        .expect("found");
    assert!(found.ends_with("ghost_pkg/meshes/l2.stl"));
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn sidecar_lines_are_checked() {
    let model = Model::from_urdf_str(&two_links(&j2("continuous", ""), GOOD_LINK)).expect("model");
    let ok = model
        .clone()
        .with_sidecar_str("# comment\narmature j2 0.5 # rotor\n")
        .expect("ok");
    assert_eq!(ok.joints()[1].armature, 0.5);
    for (text, needle) in [
        ("armature ghost 1", "ghost"),
        ("armature j1 abc", "abc"),
        ("armature j1 -1", "j1"),
        ("inertia j1", "line 1"),
    ] {
        let e = model.clone().with_sidecar_str(text).expect_err(text);
        assert_names(&e, needle);
    }
}

#[test]
fn a_deeply_nested_urdf_is_refused_before_the_parser_overflows_its_stack() {
    // 20 000 nested unknown elements: urdf-rs recursed into them until SIGABRT.
    let deep = format!(
        "<robot name=\"r\"><link name=\"a\"/>{}{}</robot>",
        "<x>".repeat(20_000),
        "</x>".repeat(20_000)
    );
    let e = err(&deep);
    assert!(matches!(e, Error::TooDeep { .. }), "{e}");
    // Comments, declarations and self-closing tags do not count as depth.
    let fine = format!(
        "<?xml version=\"1.0\"?><!-- {} --><robot name=\"r\"><link name=\"a\"/>{}</robot>",
        "<x>".repeat(100),
        "<y/>".repeat(1000)
    );
    Model::from_urdf_str(&fine).expect("a flat file with many elements loads");
}

#[test]
fn an_oversized_urdf_is_refused() {
    let big = format!(
        "<robot name=\"r\"><link name=\"a\"/><!--{}--></robot>",
        " ".repeat(rac_kinematics::MAX_URDF_BYTES)
    );
    assert!(matches!(err(&big), Error::TooLarge { .. }));
}

#[test]
fn a_data_of_another_model_and_an_unknown_frame_id_are_errors_not_panics() {
    let model = Model::from_urdf_path(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/rv4f.urdf"
    ))
    .expect("rv4f");
    let other = Model::from_urdf_path(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../models/planar2.urdf"
    ))
    .expect("planar2");
    let mut wrong = Data::new(&other);
    let q = [0.0; 6];
    assert!(matches!(
        forward_kinematics(&model, &mut wrong, &q),
        Err(Error::DataMismatch { .. })
    ));
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, &q).expect("fk");
    let mut j = nalgebra::Matrix6xX::zeros(6);
    let r = rac_kinematics::frame_jacobian(&model, &data, rac_kinematics::FrameId(999), &mut j);
    assert!(
        matches!(r, Err(Error::FrameOutOfRange { id: 999, .. })),
        "{r:?}"
    );
    assert!(model.get_frame(rac_kinematics::FrameId(999)).is_none());
    assert!(model.get_body_inertia(rac_kinematics::JointId(6)).is_none());
    assert!(model.get_body_inertia(rac_kinematics::JointId(5)).is_some());
}

#[test]
fn a_data_of_another_model_of_the_same_size_is_an_error_unless_its_frames_are_laid_out_alike() {
    // Two 2-joint robots with four frames each. In `a` the link l3 is fixed on j2's frame,
    // in `b` 0.1 m along it. FK reads a frame that sits on a joint's frame from the joint,
    // so `a`'s workspace would give `b`'s l3 the wrong placement.
    let with_l3 = |offset: &str| {
        two_links(
            &format!(
                r#"{}<link name="l3"/><joint name="j3" type="fixed"><parent link="l2"/><child link="l3"/><origin xyz="0 0 {offset}"/></joint>"#,
                j2(
                    "revolute",
                    r#"<axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/>"#
                )
            ),
            GOOD_LINK,
        )
    };
    let a = Model::from_urdf_str(&with_l3("0")).expect("a");
    let b = Model::from_urdf_str(&with_l3("0.1")).expect("b");
    assert_eq!((a.nq(), a.frames().len()), (b.nq(), b.frames().len()));
    let q = [0.3, -0.2];
    let mut data_a = Data::new(&a);
    forward_kinematics(&a, &mut data_a, &q).expect("a's own workspace");
    // The same URDF loaded again is another model with the same layout: accepted, and the
    // placements are those of a workspace of its own.
    let a2 = Model::from_urdf_str(&with_l3("0")).expect("a2");
    forward_kinematics(&a2, &mut data_a, &q).expect("the same robot loaded twice");
    let r = forward_kinematics(&b, &mut data_a, &q);
    assert!(matches!(r, Err(Error::DataOfAnotherModel { .. })), "{r:?}");
    // With its own workspace, b's l3 is 0.1 m from j2's frame.
    let mut data_b = Data::new(&b);
    forward_kinematics(&b, &mut data_b, &q).expect("b");
    let l3 = b.frame_id("l3").expect("l3");
    let j2 = data_b.world_from_joint(1).translation;
    assert!(((data_b.world_from_frame(l3).translation - j2).norm() - 0.1).abs() < 1e-12);
}

#[test]
fn a_workspace_without_room_for_the_models_sines_is_an_error_not_a_panic() {
    // Nine joints each: all revolute, or eight revolute and a slide. The frames are laid out
    // alike, but FK packs the revolute joints' sines eight at a time, so the slide's
    // workspace has room for one batch and the all-revolute model needs two.
    let chain = |last: &str| {
        let mut s = String::from(r#"<robot name="c"><link name="l0"/>"#);
        for i in 1..=9 {
            let kind = if i == 9 { last } else { "revolute" };
            s += &format!(
                r#"<link name="l{i}">{GOOD_LINK}</link><joint name="j{i}" type="{kind}"><parent link="l{p}"/><child link="l{i}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#,
                p = i - 1
            );
        }
        s + "</robot>"
    };
    let revolute = Model::from_urdf_str(&chain("revolute")).expect("all revolute");
    let slide = Model::from_urdf_str(&chain("prismatic")).expect("with a slide");
    assert_eq!(
        (revolute.nq(), revolute.frames().len()),
        (slide.nq(), slide.frames().len())
    );
    let mut data = Data::new(&slide);
    let r = forward_kinematics(&revolute, &mut data, &[0.1; 9]);
    assert!(matches!(r, Err(Error::DataOfAnotherModel { .. })), "{r:?}");
    // The other way round there is room, and the layout is the same: accepted.
    let mut data = Data::new(&revolute);
    forward_kinematics(&slide, &mut data, &[0.1; 9]).expect("room for the slide's eight");
}

#[test]
fn frame_jacobian_at_refuses_bad_input_and_leaves_the_workspace_and_output_as_they_were() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/rv4f.urdf");
    let model = Model::from_urdf_path(path).expect("rv4f");
    let tool = model.frame_id("tcp").expect("tcp frame");
    let mut data = Data::new(&model);
    let q = [0.1, -0.4, 0.9, 0.2, -0.3, 0.5];
    forward_kinematics(&model, &mut data, &q).expect("fk");
    let mut j = nalgebra::Matrix6xX::from_element(6, 7.0);
    let (data0, j0) = (format!("{data:?}"), j.clone());
    let unchanged = |r: Result<(), Error>, data: &Data, j: &nalgebra::Matrix6xX<f64>| {
        assert_eq!(format!("{data:?}"), data0, "workspace changed on {r:?}");
        assert_eq!(*j, j0, "output changed on {r:?}");
        r
    };
    let r = frame_jacobian_at(&model, &mut data, &q[..5], tool, &mut j);
    assert!(matches!(
        unchanged(r, &data, &j),
        Err(Error::DimensionMismatch {
            what: "q",
            expected: 6,
            got: 5
        })
    ));
    let nan = [0.1, -0.4, f64::NAN, 0.2, -0.3, 0.5];
    let r = frame_jacobian_at(&model, &mut data, &nan, tool, &mut j);
    assert!(matches!(
        unchanged(r, &data, &j),
        Err(Error::NonFiniteInput { index: 2, .. })
    ));
    let r = frame_jacobian_at(&model, &mut data, &q, rac_kinematics::FrameId(999), &mut j);
    assert!(matches!(
        unchanged(r, &data, &j),
        Err(Error::FrameOutOfRange { id: 999, .. })
    ));
    let mut narrow = nalgebra::Matrix6xX::from_element(5, 7.0);
    let r = frame_jacobian_at(&model, &mut data, &q, tool, &mut narrow);
    assert!(matches!(
        r,
        Err(Error::DimensionMismatch {
            what: "jacobian columns",
            expected: 6,
            got: 5
        })
    ));
    assert_eq!(format!("{data:?}"), data0);
    assert!(narrow.iter().all(|&x| x == 7.0));
    let planar = concat!(env!("CARGO_MANIFEST_DIR"), "/../../models/planar2.urdf");
    let other = Model::from_urdf_path(planar).expect("planar2");
    let mut wrong = Data::new(&other);
    let wrong0 = format!("{wrong:?}");
    let r = frame_jacobian_at(&model, &mut wrong, &q, tool, &mut j);
    assert!(matches!(r, Err(Error::DataMismatch { .. })), "{r:?}");
    assert_eq!(format!("{wrong:?}"), wrong0);
    assert_eq!(j, j0);
}

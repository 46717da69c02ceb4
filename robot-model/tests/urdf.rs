//! Loading URDFs: the project's own, generic joint types and collision geometry, and errors that
//! name what is wrong.

use std::path::PathBuf;

use robot_model::{CollisionShape, Data, JointKind, Model, PackagePaths, UrdfError, fk, rnea};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("robot-model-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn project_panda_has_seven_revolute_joints_and_nine_frames() {
    let m = Model::panda().unwrap();
    assert_eq!(m.nv, 7);
    assert_eq!(m.bodies.len(), 9);
    assert_eq!(m.frame_names().collect::<Vec<_>>()[8], "panda_link8");
    assert!(m.bodies[1..8].iter().all(|b| matches!(b.kind, JointKind::Revolute { .. })));
    let l4 = m.joint_limits().nth(3).unwrap();
    assert_eq!((l4.lower, l4.upper, l4.velocity, l4.effort), (-3.0718, -0.0698, 2.175, 87.0));
}

#[test]
fn project_panda_collision_meshes_resolve_through_the_package() {
    let m = Model::panda().unwrap();
    let path = robot_model::panda_urdf_path();
    // No package path given: the URDF lives inside its package folder, found by ancestry.
    let geo = m.collision_geometry(&path, &PackagePaths::default()).unwrap();
    assert_eq!(geo.len(), 8);
    for g in &geo {
        let CollisionShape::Mesh { path, .. } = &g.shape else { panic!("expected meshes") };
        let mesh = robot_model::mesh::load_mesh(path).unwrap();
        assert!(mesh.triangles.len() >= 100, "{} has {} triangles", path.display(), mesh.triangles.len());
    }
}

const TREE: &str = r#"<?xml version="1.0"?>
<robot name="tree">
  <link name="base"/>
  <link name="slider"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="2"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><geometry><box size="0.1 0.2 0.3"/></geometry></collision></link>
  <link name="wheel"><inertial><origin xyz="0.05 0 0" rpy="0 1.5707963 0"/><mass value="1"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.02"/></geometry></collision></link>
  <link name="tip"><collision><geometry><sphere radius="0.01"/></geometry></collision></link>
  <joint name="slide" type="prismatic"><parent link="base"/><child link="slider"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
  <joint name="spin" type="continuous"><parent link="slider"/><child link="wheel"/>
    <origin xyz="0 0.2 0" rpy="0.3 0 0"/><axis xyz="0 0 2"/></joint>
  <joint name="weld" type="fixed"><parent link="slider"/><child link="tip"/><origin xyz="0 0 0.3" rpy="0 0 0"/></joint>
</robot>"#;

#[test]
fn prismatic_continuous_fixed_and_primitives() {
    let m = Model::from_urdf_str(TREE).unwrap();
    assert_eq!(m.nv, 2);
    assert_eq!(m.joint_names().collect::<Vec<_>>(), ["slide", "spin"]);
    let spin = &m.bodies[m.frame_id("wheel").unwrap()];
    assert!(matches!(spin.kind, JointKind::Revolute { axis } if (axis.norm() - 1.0).abs() < 1e-15));
    assert_eq!(spin.limits.upper, f64::INFINITY);
    let mut d = Data::new(&m);
    fk(&m, &mut d, &[0.25, 1.0]);
    let tip = d.o_m_i[m.frame_id("tip").unwrap()].translation;
    assert!((tip - nalgebra::Vector3::new(0.25, 0.0, 0.8)).norm() < 1e-15);
    // Holding the slider against gravity along x needs no force; the wheel spins freely about a
    // tilted axis through its centre of mass offset, so gravity makes a torque about it.
    let tau = rnea(&m, &mut d, &[0.0, 0.0], &[0.0, 0.0], &[0.0, 0.0]);
    assert!(tau[0].abs() < 1e-12);
    let dir = tmp("tree");
    let p = dir.join("tree.urdf");
    std::fs::write(&p, TREE).unwrap();
    let geo = m.collision_geometry(&p, &PackagePaths::default()).unwrap();
    assert_eq!(geo.len(), 3);
    assert!(matches!(geo[0].shape, CollisionShape::Box { .. }));
    assert!(matches!(geo[1].shape, CollisionShape::Cylinder { radius, .. } if radius == 0.05));
    assert!(matches!(geo[2].shape, CollisionShape::Sphere { .. }));
}

#[test]
fn package_uris_resolve_against_package_paths() {
    let dir = tmp("pkg");
    std::fs::create_dir_all(dir.join("share/my_robot/meshes")).unwrap();
    std::fs::write(dir.join("share/my_robot/meshes/a.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
    let urdf = dir.join("elsewhere.urdf");
    let pp = PackagePaths(vec![dir.join("nothing"), dir.join("share")]);
    assert_eq!(pp.resolve("package://my_robot/meshes/a.obj", &urdf).unwrap(), dir.join("share/my_robot/meshes/a.obj"));
    let e = PackagePaths::default().resolve("package://my_robot/meshes/a.obj", &urdf).unwrap_err();
    assert!(matches!(e, UrdfError::PackageNotFound { .. }));
    assert!(e.to_string().contains("my_robot") && e.to_string().contains("--package-path"));
    let e = pp.resolve("package://my_robot/meshes/missing.stl", &urdf).unwrap_err();
    assert!(e.to_string().contains("missing.stl"), "{e}");
}

#[test]
fn errors_name_what_is_wrong() {
    let e = Model::from_urdf(std::path::Path::new("/no/such/robot.urdf")).unwrap_err();
    assert!(e.to_string().contains("/no/such/robot.urdf"), "{e}");
    let e = Model::from_urdf_str(&TREE.replace(r#"<child link="tip"/>"#, r#"<child link="nope"/>"#)).unwrap_err();
    assert!(matches!(&e, UrdfError::UnknownLink { joint, link } if joint == "weld" && link == "nope"), "{e}");
    let e = Model::from_urdf_str(&TREE.replace(r#"type="continuous""#, r#"type="floating""#)).unwrap_err();
    assert!(e.to_string().contains("spin") && e.to_string().contains("floating"), "{e}");
    let e = Model::from_urdf_str(&TREE.replace(r#"<axis xyz="0 0 2"/>"#, r#"<axis xyz="0 0 0"/>"#)).unwrap_err();
    assert!(matches!(&e, UrdfError::BadAxis { joint } if joint == "spin"), "{e}");
    let e = Model::from_urdf_str(&TREE.replace(r#"<mass value="2"/>"#, r#"<mass value="-2"/>"#)).unwrap_err();
    assert!(e.to_string().contains("slider"), "{e}");
    let two_roots = TREE.replace(r#"<joint name="weld" type="fixed"><parent link="slider"/><child link="tip"/><origin xyz="0 0 0.3" rpy="0 0 0"/></joint>"#, "");
    assert!(matches!(Model::from_urdf_str(&two_roots).unwrap_err(), UrdfError::MultipleRoots(r) if r.len() == 2));
}

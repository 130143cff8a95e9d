//! URDF import following PyBullet 3.2.7's rules (URDF2Bullet.cpp and
//! BulletUrdfImporter.cpp): links in depth-first pre-order, inertia computed
//! from the collision shape (the file's `<inertia>` is ignored), mesh
//! collisions as one convex hull per OBJ group, URDF cylinders as 64-point
//! hulls, PyBullet's `<contact>` extension, default joint motors.
//!
//! Parsing is urdf-rs; the few things urdf-rs cannot tell (whether
//! `<inertial>` or `<limit>` was present, PyBullet's `<contact>` block) are
//! read from the same text with roxmltree. This module never steps a world.
use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::error::RobotError;
use super::model::{CollisionModel, Geometry, JointModel, JointType, LinkModel, RobotModel, VisualModel};
use crate::physics::Material;

/// Pose from URDF xyz + rpy (fixed-axis roll, pitch, yaw: R = Rz Ry Rx).
pub fn urdf_pose(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]))
}

fn pose_of(p: &urdf_rs::Pose) -> Isometry3<f64> {
    urdf_pose(p.xyz.0, p.rpy.0)
}

/// What urdf-rs does not keep: presence of `<inertial>` and `<limit>`, and
/// PyBullet's `<contact>` block.
#[derive(Default)]
struct Extras {
    link_has_inertial: Vec<(String, bool)>,
    link_contact: Vec<(String, Material)>,
    joint_has_limit: Vec<(String, bool)>,
}

fn parse_extras(path: &Path, text: &str) -> Result<Extras, RobotError> {
    let doc = roxmltree::Document::parse(text).map_err(|e| RobotError::Parse { path: path.to_path_buf(), reason: e.to_string() })?;
    let root = doc.root_element();
    if root.tag_name().name() != "robot" {
        return Err(RobotError::Parse {
            path: path.to_path_buf(),
            reason: format!("root element is <{}>, expected <robot>", root.tag_name().name()),
        });
    }
    let mut extras = Extras::default();
    let value_of = |node: roxmltree::Node, tag: &str| -> Option<Result<f64, RobotError>> {
        node.children().find(|c| c.has_tag_name(tag)).map(|c| {
            let v = c.attribute("value").unwrap_or("");
            v.trim().parse::<f64>().map_err(|_| RobotError::Value {
                path: path.to_path_buf(),
                element: format!("<contact><{tag}>"),
                reason: format!("value {v:?} is not a number"),
            })
        })
    };
    for link in root.children().filter(|n| n.has_tag_name("link")) {
        let name = link.attribute("name").unwrap_or("").to_string();
        extras.link_has_inertial.push((name.clone(), link.children().any(|c| c.has_tag_name("inertial"))));
        let mut m = Material::default();
        if let Some(contact) = link.children().find(|c| c.has_tag_name("contact")) {
            if let Some(v) = value_of(contact, "lateral_friction") {
                m.lateral_friction = v?;
            }
            if let Some(v) = value_of(contact, "rolling_friction") {
                m.rolling_friction = v?;
            }
            if let Some(v) = value_of(contact, "spinning_friction") {
                m.spinning_friction = v?;
            }
            if let Some(v) = value_of(contact, "restitution") {
                m.restitution = v?;
            }
            let stiffness = value_of(contact, "stiffness").transpose()?;
            let damping = value_of(contact, "damping").transpose()?;
            if stiffness.is_some() || damping.is_some() {
                // URDF2Bullet: a missing one of the pair defaults to k 1e4, d 1.
                m.contact_stiffness = Some(stiffness.unwrap_or(1e4));
                m.contact_damping = damping.unwrap_or(1.0);
            }
            m.friction_anchor = contact.children().any(|c| c.has_tag_name("friction_anchor"));
        }
        extras.link_contact.push((name, m));
    }
    for joint in root.children().filter(|n| n.has_tag_name("joint")) {
        let name = joint.attribute("name").unwrap_or("").to_string();
        extras.joint_has_limit.push((name, joint.children().any(|c| c.has_tag_name("limit"))));
    }
    Ok(extras)
}

/// Resolves a mesh file name the way PyBullet finds it: `package://` dropped,
/// then relative to the URDF's folder (also with the package name dropped).
fn resolve_mesh(urdf: &Path, filename: &str) -> Result<PathBuf, RobotError> {
    let dir = urdf.parent().unwrap_or(Path::new("."));
    let stripped = filename.strip_prefix("package://").unwrap_or(filename);
    let stripped = stripped.strip_prefix("file://").unwrap_or(stripped);
    let direct = dir.join(stripped);
    if direct.is_file() {
        return Ok(direct);
    }
    if let Some((_, rest)) = stripped.split_once('/') {
        let without_package = dir.join(rest);
        if without_package.is_file() {
            return Ok(without_package);
        }
    }
    Err(RobotError::MeshNotFound { urdf: urdf.to_path_buf(), mesh: filename.to_string(), resolved: direct })
}

fn geometry_of(urdf: &Path, link: &str, g: &urdf_rs::Geometry) -> Result<Geometry, RobotError> {
    let bad = |what: &str, v: f64| RobotError::Value {
        path: urdf.to_path_buf(),
        element: format!("link {link} geometry"),
        reason: format!("{what} must be positive and finite, got {v}"),
    };
    let positive = |what: &str, v: f64| if v > 0.0 && v.is_finite() { Ok(v) } else { Err(bad(what, v)) };
    Ok(match g {
        urdf_rs::Geometry::Box { size } => {
            for v in size.0 {
                positive("box size", v)?;
            }
            Geometry::Box { size_m: Vector3::from(size.0) }
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            Geometry::Cylinder { radius_m: positive("cylinder radius", *radius)?, length_m: positive("cylinder length", *length)? }
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            Geometry::Capsule { radius_m: positive("capsule radius", *radius)?, length_m: positive("capsule length", *length)? }
        }
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere { radius_m: positive("sphere radius", *radius)? },
        urdf_rs::Geometry::Mesh { filename, scale } => Geometry::Mesh {
            path: resolve_mesh(urdf, filename)?,
            scale: scale.as_ref().map(|s| Vector3::from(s.0)).unwrap_or(Vector3::repeat(1.0)),
        },
    })
}

impl RobotModel {
    /// Reads and checks a URDF file. Meshes are located now (a missing mesh
    /// is an error here) but loaded only when the model is added to a world.
    pub fn load(path: impl AsRef<Path>) -> Result<RobotModel, RobotError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|error| RobotError::Read { path: path.to_path_buf(), error })?;
        RobotModel::from_str(path, &text)
    }

    /// Parses URDF text; `path` names it in errors and anchors mesh paths.
    pub fn from_str(path: &Path, text: &str) -> Result<RobotModel, RobotError> {
        let extras = parse_extras(path, text)?;
        let robot = urdf_rs::read_from_string(text).map_err(|e| RobotError::Parse { path: path.to_path_buf(), reason: e.to_string() })?;
        let tree = LinkTree::of(path, &robot)?;
        let mut links = Vec::with_capacity(tree.order.len());
        for &li in &tree.order {
            links.push(link_model(path, &robot, &extras, &robot.links[li])?);
        }
        let mut joints = Vec::with_capacity(tree.order.len() - 1);
        for k in 1..tree.order.len() {
            joints.push(joint_model(path, &robot, &extras, &tree, k)?);
        }
        Ok(RobotModel { name: robot.name, links, joints, source: path.to_path_buf() })
    }
}

/// The link tree of a URDF, checked: one root, unique names, every joint
/// naming known links, and the links in Bullet's depth-first pre-order.
struct LinkTree {
    /// The joint whose child each URDF link is (`None` for the root).
    parent_joint: Vec<Option<usize>>,
    /// URDF link indices in Bullet order: the root, then depth-first
    /// pre-order with children in joint declaration order.
    order: Vec<usize>,
}

impl LinkTree {
    /// Checks the structure of `robot` and orders its links.
    fn of(path: &Path, robot: &urdf_rs::Robot) -> Result<LinkTree, RobotError> {
        let structure = |reason: String| RobotError::Structure { path: path.to_path_buf(), reason };
        if robot.links.is_empty() {
            return Err(structure("no <link>".into()));
        }
        let link_index = |name: &str| robot.links.iter().position(|l| l.name == name);
        for (i, l) in robot.links.iter().enumerate() {
            if robot.links[..i].iter().any(|o| o.name == l.name) {
                return Err(structure(format!("link name {} is used twice", l.name)));
            }
        }
        // Parent of every link, and children in joint declaration order.
        let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
        for (j, joint) in robot.joints.iter().enumerate() {
            let p = link_index(&joint.parent.link)
                .ok_or_else(|| structure(format!("joint {} names unknown parent link {}", joint.name, joint.parent.link)))?;
            let c = link_index(&joint.child.link)
                .ok_or_else(|| structure(format!("joint {} names unknown child link {}", joint.name, joint.child.link)))?;
            if parent_joint[c].is_some() {
                return Err(structure(format!("link {} is the child of two joints", joint.child.link)));
            }
            parent_joint[c] = Some(j);
            children[p].push(j);
        }
        let roots: Vec<usize> = (0..robot.links.len()).filter(|&i| parent_joint[i].is_none()).collect();
        if roots.len() != 1 {
            let names: Vec<&str> = roots.iter().map(|&i| robot.links[i].name.as_str()).collect();
            return Err(structure(format!("expected exactly one root link, found {names:?}")));
        }
        // Depth-first pre-order from the root.
        let mut order: Vec<usize> = Vec::with_capacity(robot.links.len());
        let mut stack = vec![roots[0]];
        while let Some(l) = stack.pop() {
            order.push(l);
            for &j in children[l].iter().rev() {
                stack.push(link_index(&robot.joints[j].child.link).expect("checked above"));
            }
        }
        if order.len() != robot.links.len() {
            return Err(structure("the links do not form one tree (a loop or a detached link)".into()));
        }
        Ok(LinkTree { parent_joint, order })
    }

    /// Bullet index of the URDF link `urdf_index`.
    fn position_in_order(&self, urdf_index: usize) -> usize {
        self.order.iter().position(|&o| o == urdf_index).expect("all ordered")
    }
}

/// One link with PyBullet's defaults: mass 1 at the link frame without
/// `<inertial>`, mesh hulls read now, materials resolved by name.
fn link_model(path: &Path, robot: &urdf_rs::Robot, extras: &Extras, l: &urdf_rs::Link) -> Result<LinkModel, RobotError> {
    let has_inertial = extras.link_has_inertial.iter().any(|(n, h)| n == &l.name && *h);
    let (mass_kg, inertial) =
        if has_inertial { (l.inertial.mass.value, pose_of(&l.inertial.origin)) } else { (1.0, Isometry3::identity()) };
    if !(mass_kg >= 0.0 && mass_kg.is_finite()) {
        return Err(RobotError::Value {
            path: path.to_path_buf(),
            element: format!("link {} <mass>", l.name),
            reason: format!("mass must be >= 0, got {mass_kg}"),
        });
    }
    let collisions = l
        .collision
        .iter()
        .map(|c| {
            let geometry = geometry_of(path, &l.name, &c.geometry)?;
            let hull_points = match &geometry {
                Geometry::Mesh { path: mesh, scale } => Some(Arc::new(mesh_hulls(mesh, scale)?)),
                _ => None,
            };
            Ok(CollisionModel { origin: pose_of(&c.origin), geometry, hull_points })
        })
        .collect::<Result<Vec<_>, RobotError>>()?;
    let visuals = l
        .visual
        .iter()
        .map(|v| {
            let named = v.material.as_ref().and_then(|m| robot.materials.iter().find(|g| g.name == m.name));
            let color = v.material.as_ref().and_then(|m| m.color.clone()).or_else(|| named.and_then(|g| g.color.clone()));
            let texture = v.material.as_ref().and_then(|m| m.texture.clone()).or_else(|| named.and_then(|g| g.texture.clone()));
            Ok(VisualModel {
                origin: pose_of(&v.origin),
                geometry: geometry_of(path, &l.name, &v.geometry)?,
                rgba: color.map(|c| c.rgba.0).unwrap_or([1.0; 4]),
                texture: texture.filter(|t| !t.filename.is_empty()).map(|t| path.parent().unwrap_or(Path::new(".")).join(t.filename)),
            })
        })
        .collect::<Result<Vec<_>, RobotError>>()?;
    let material = extras.link_contact.iter().find(|(n, _)| n == &l.name).map(|(_, m)| *m).unwrap_or_default();
    Ok(LinkModel { name: l.name.clone(), mass_kg, inertial, collisions, visuals, material })
}

/// The joint that moves Bullet link `k`, with PyBullet's rules: floating
/// becomes fixed, no `<limit>` reads as 0 / -1.
fn joint_model(path: &Path, robot: &urdf_rs::Robot, extras: &Extras, tree: &LinkTree, k: usize) -> Result<JointModel, RobotError> {
    let li = tree.order[k];
    let j = tree.parent_joint[li].expect("non-root links have a parent joint");
    let joint = &robot.joints[j];
    let kind = match joint.joint_type {
        urdf_rs::JointType::Revolute => JointType::Revolute,
        urdf_rs::JointType::Continuous => JointType::Continuous,
        urdf_rs::JointType::Prismatic => JointType::Prismatic,
        // PyBullet turns floating joints into fixed ones.
        urdf_rs::JointType::Fixed | urdf_rs::JointType::Floating => JointType::Fixed,
        ref other => {
            return Err(RobotError::Unsupported {
                path: path.to_path_buf(),
                link: robot.links[li].name.clone(),
                what: format!("joint type {other:?} of joint {}", joint.name),
            })
        }
    };
    let has_limit = extras.joint_has_limit.iter().any(|(n, h)| n == &joint.name && *h);
    let (lower, upper, effort, velocity) =
        if has_limit { (joint.limit.lower, joint.limit.upper, joint.limit.effort, joint.limit.velocity) } else { (0.0, -1.0, 0.0, 0.0) };
    let axis = Vector3::from(joint.axis.xyz.0);
    if kind != JointType::Fixed && !(axis.norm() > 1e-9) {
        return Err(RobotError::Value {
            path: path.to_path_buf(),
            element: format!("joint {} <axis>", joint.name),
            reason: "axis has zero length".into(),
        });
    }
    let (damping, friction) = joint.dynamics.as_ref().map(|d| (d.damping, d.friction)).unwrap_or((0.0, 0.0));
    let parent_urdf_index = robot.links.iter().position(|l| l.name == joint.parent.link).expect("checked");
    Ok(JointModel {
        name: joint.name.clone(),
        kind,
        parent: tree.position_in_order(parent_urdf_index),
        child: k,
        origin: pose_of(&joint.origin),
        axis,
        lower,
        upper,
        effort,
        velocity,
        damping,
        friction,
    })
}

/// One convex hull per OBJ group, points in face order. Bullet's tinyobj reads
/// a coordinate as `(float)atof(token)`: correctly rounded to f64, then to
/// f32; parsing as f64 and casting reproduces that double rounding exactly.
fn obj_hull_point_sets(path: &Path, scale: &Vector3<f64>) -> Result<Vec<Vec<Point3<f64>>>, RobotError> {
    let opts = tobj::LoadOptions { triangulate: true, single_index: false, ..Default::default() };
    let (models, _) = tobj::load_obj(path, &opts).map_err(|e| RobotError::Mesh { path: path.to_path_buf(), reason: e.to_string() })?;
    let sets: Vec<Vec<Point3<f64>>> = models
        .iter()
        .map(|m| {
            m.mesh
                .indices
                .iter()
                .map(|&i| {
                    let p = &m.mesh.positions[3 * i as usize..3 * i as usize + 3];
                    let f = |v: f64| f64::from(v as f32);
                    Point3::new(f(p[0]) * scale.x, f(p[1]) * scale.y, f(p[2]) * scale.z)
                })
                .collect::<Vec<_>>()
        })
        .filter(|s| !s.is_empty())
        .collect();
    if sets.is_empty() {
        return Err(RobotError::Mesh { path: path.to_path_buf(), reason: "no faces".into() });
    }
    Ok(sets)
}

/// Hull point sets of an OBJ collision mesh, checked.
pub(super) fn mesh_hulls(path: &Path, scale: &Vector3<f64>) -> Result<Vec<Vec<Point3<f64>>>, RobotError> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if ext != "obj" {
        return Err(RobotError::Mesh { path: path.to_path_buf(), reason: format!("only OBJ collision meshes are supported, not .{ext}") });
    }
    let sets = obj_hull_point_sets(path, scale)?;
    for set in &sets {
        if set.len() < 4 {
            return Err(RobotError::Mesh { path: path.to_path_buf(), reason: "a group has fewer than 4 points".into() });
        }
        if set.iter().any(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite())) {
            return Err(RobotError::Mesh { path: path.to_path_buf(), reason: "a vertex is not finite".into() });
        }
    }
    Ok(sets)
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    pub(crate) const TWO_LINK: &str = r#"<robot name="two">
      <link name="base"><inertial><origin xyz="0 0 0.1"/><mass value="2"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
        <collision><geometry><box size="0.2 0.2 0.2"/></geometry></collision></link>
      <link name="arm"><contact><lateral_friction value="0.9"/><stiffness value="100"/></contact>
        <collision><origin xyz="0 0 0.25"/><geometry><cylinder radius="0.05" length="0.5"/></geometry></collision></link>
      <link name="tip"><inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
      <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
        <limit lower="-1" upper="1" effort="10" velocity="2"/></joint>
      <joint name="j2" type="fixed"><parent link="arm"/><child link="tip"/><origin xyz="0 0 0.5"/></joint>
    </robot>"#;

    #[test]
    fn links_follow_pybullet_defaults_for_missing_elements() {
        let m = RobotModel::from_str(Path::new("two.urdf"), TWO_LINK).unwrap();
        assert_eq!(m.links.len(), 3);
        assert_eq!(m.links[1].name, "arm");
        // No <inertial>: mass 1 at the link frame (UrdfParser default).
        assert_eq!(m.links[1].mass_kg, 1.0);
        assert_eq!(m.links[0].mass_kg, 2.0);
        assert!((m.links[0].inertial.translation.vector.z - 0.1).abs() < 1e-15);
        // <contact>: friction set, missing damping defaults to 1.
        assert_eq!(m.links[1].material.lateral_friction, 0.9);
        assert_eq!(m.links[1].material.contact_stiffness, Some(100.0));
        assert_eq!(m.links[1].material.contact_damping, 1.0);
        assert_eq!(m.links[2].material, Material::default());
        // Fixed joint without <limit>: PyBullet's 0 / -1.
        assert!(!m.joints[1].has_limits());
        assert!(m.joints[0].has_limits());
        assert_eq!(m.joints[0].effort, 10.0);
    }

    #[test]
    fn malformed_and_unknown_structures_are_typed_errors() {
        let p = Path::new("bad.urdf");
        assert!(matches!(RobotModel::from_str(p, "<robot name='x'><link"), Err(RobotError::Parse { .. })));
        assert!(matches!(RobotModel::from_str(p, "<notarobot/>"), Err(RobotError::Parse { .. })));
        let orphan = r#"<robot name="x"><link name="a"/><link name="b"/></robot>"#;
        assert!(matches!(RobotModel::from_str(p, orphan), Err(RobotError::Structure { .. })));
        let bad_parent = r#"<robot name="x"><link name="a"/><link name="b"/>
            <joint name="j" type="fixed"><parent link="zz"/><child link="b"/></joint></robot>"#;
        let err = RobotModel::from_str(p, bad_parent).unwrap_err().to_string();
        assert!(err.contains("zz") && err.contains("bad.urdf"), "{err}");
        let missing_mesh = r#"<robot name="x"><link name="a"><collision><geometry><mesh filename="package://nope.obj"/></geometry></collision></link></robot>"#;
        assert!(matches!(RobotModel::from_str(p, missing_mesh), Err(RobotError::MeshNotFound { .. })));
        let negative = r#"<robot name="x"><link name="a"><collision><geometry><sphere radius="-1"/></geometry></collision></link></robot>"#;
        assert!(matches!(RobotModel::from_str(p, negative), Err(RobotError::Value { .. })));
    }
}

//! What to draw: a [`SceneSpec`] lists every visual part of a scene (mesh,
//! texture, material, segmentation id) and where its pose comes from in the
//! physics world (a rigid body, a multibody link's COM frame, the moving
//! belt, or a fixed pose). Built once per scene or episode from the cell, the
//! reference scene or any bodies; the renderer uploads it once and reads only
//! poses per frame. The Panda's visual meshes are read once into
//! [`RobotVisuals`] and shared (`Arc`) by every scene and renderer.
//! Pure CPU work: no GL here, and the world is only read.
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

use nalgebra::{Isometry3, Translation3, Vector3};

use super::mesh::{
    bake_texture, belt_top_mesh, box_mesh, capsule_mesh, crease_normals, cylinder_mesh, hull_mesh, load_obj, simplify, sphere_mesh,
    tiled_floor_mesh, weld, without_faces_facing, BoxUv, HullShading, HullUv, MeshData,
};
use super::segmentation::{legend, SegEntry};
use super::texture::{self, load_texture, TextureData};
use super::RenderError;
use crate::physics::{BodyHandle, ColliderRef, MultiBodyHandle, World};
use crate::robot::{Geometry, RobotModel, SpawnedRobot};
use crate::scene::{Cell, ReferenceScene};
use crate::scene::{ObjectShape, ObjectSpec, Texture};
use crate::scene::{BELT_LENGTH_M, BELT_TOP_Z_M, BELT_WIDTH_M, SURFACE_LENGTH_M};
use crate::scene::{BIN_INNER_M, BIN_WALL_HEIGHT_M, BIN_WALL_THICKNESS_M};

/// Sides of tessellated cylinders (silhouette error r (1 - cos(pi / 64)):
/// 27 um on the can) and sphere segments x rings.
pub const CYLINDER_SEGMENTS: usize = 64;
pub const SPHERE_SEGMENTS: usize = 64;
pub const SPHERE_RINGS: usize = 32;

/// Crease angle of the simplified robot meshes' normals (deg).
pub const CREASE_DEG: f64 = 40.0;

/// Where a part's pose comes from each frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PoseSource {
    /// Never moves (the table).
    Fixed(Isometry3<f64>),
    /// A rigid body's pose (its centre of mass frame).
    Body(BodyHandle),
    /// The COM frame of a multibody link (0 = base), as
    /// `World::link_com_poses` reports it.
    LinkCom { multibody: MultiBodyHandle, link: usize },
    /// The visible 2 m run of the conveyor: the moving surface body's pose
    /// brought back by its travel (so vibrations show, the run stays put).
    BeltRun { surface: BodyHandle },
    /// A rigid body's position in x and y at a fixed height, not turning
    /// with it (a camera-facing occluder that follows an object).
    FollowXy { body: BodyHandle, z_m: f64 },
}

/// Surface response of a part.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Multiplies vertex colour and texture (linear RGBA).
    pub tint: [f32; 4],
    /// Strength of the specular highlight (0 = matte).
    pub specular: f32,
    /// Blinn-Phong exponent.
    pub shininess: f32,
}

impl Material {
    pub const MATTE: Material = Material { tint: [1.0; 4], specular: 0.05, shininess: 8.0 };
    pub const SATIN: Material = Material { tint: [1.0; 4], specular: 0.25, shininess: 24.0 };
    pub const METAL: Material = Material { tint: [1.0; 4], specular: 0.6, shininess: 48.0 };
}

/// A part whose mesh slides along its own y axis with the belt: shifted by
/// the belt's travel modulo `period_m`, then clamped to [`min_m`, `max_m`]
/// (mesh frame), so a periodic pattern moves while the part keeps its
/// extent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scroll {
    pub period_m: f64,
    pub min_m: f64,
    pub max_m: f64,
}

/// One visual part.
#[derive(Debug, Clone)]
pub struct DrawSpec {
    /// Name for the legend ("panda_link3", "belt", "can").
    pub name: String,
    /// Role in the cell: robot, belt, table, bin, object, other.
    pub role: &'static str,
    pub mesh: Arc<MeshData>,
    pub texture: Option<Arc<TextureData>>,
    /// Repeat the texture (tiling surfaces) or clamp it (labels).
    pub texture_repeats: bool,
    pub pose: PoseSource,
    /// The mesh frame in the source's frame.
    pub local: Isometry3<f64>,
    pub material: Material,
    /// The mesh moves with the belt's travel (the belt's top).
    pub scroll: Option<Scroll>,
    /// The collider this part belongs to (None: background id 0).
    pub seg: Option<ColliderRef>,
}

/// Everything a renderer draws for one scene.
#[derive(Debug, Clone, Default)]
pub struct SceneSpec {
    pub parts: Vec<DrawSpec>,
}

impl SceneSpec {
    /// Triangles drawn per frame.
    pub fn triangles(&self) -> usize {
        self.parts.iter().map(|p| p.mesh.triangle_count()).sum()
    }

    /// The segmentation legend of the scene's colliders (seg.json).
    pub fn legend(&self) -> Result<Vec<SegEntry>, RenderError> {
        let named: Vec<(ColliderRef, String, String)> =
            self.parts.iter().filter_map(|p| p.seg.map(|c| (c, p.name.clone(), p.role.to_string()))).collect();
        legend(&named)
    }

    /// World pose of every part's mesh frame now; `scratch` caches the
    /// link COM poses of multibodies between calls (no allocation once warm).
    pub fn poses(
        &self,
        world: &World,
        belt_travel_m: f64,
        scratch: &mut HashMap<MultiBodyHandle, Vec<Isometry3<f64>>>,
        out: &mut Vec<Isometry3<f64>>,
    ) -> Result<(), RenderError> {
        for v in scratch.values_mut() {
            v.clear();
        }
        out.clear();
        for p in &self.parts {
            let source = match p.pose {
                PoseSource::Fixed(pose) => pose,
                PoseSource::Body(b) => world.body_pose(b)?,
                PoseSource::LinkCom { multibody, link } => {
                    let poses = scratch.entry(multibody).or_default();
                    if poses.is_empty() {
                        world.link_com_poses(multibody, poses)?;
                    }
                    *poses.get(link).ok_or_else(|| RenderError::invalid("link", format!("multibody {multibody:?} has no link {link}")))?
                }
                PoseSource::FollowXy { body, z_m } => {
                    let t = world.body_pose(body)?.translation.vector;
                    Isometry3::translation(t.x, t.y, z_m)
                }
                PoseSource::BeltRun { surface } => {
                    world.body_pose(surface)? * Translation3::new(0.0, -belt_run_offset_m(belt_travel_m), 0.0)
                }
            };
            out.push(source * p.local);
        }
        Ok(())
    }
}

/// Along-belt offset of the moving surface's centre from the visible run's
/// centre after `travel_m` (see `scene::conveyor`: its downstream end starts
/// at belt y = +1 and moves with the travel).
pub fn belt_run_offset_m(travel_m: f64) -> f64 {
    BELT_LENGTH_M / 2.0 - SURFACE_LENGTH_M / 2.0 + travel_m
}

/// The Panda's (or any URDF robot's) visual meshes, read once.
#[derive(Debug, Clone)]
pub struct RobotVisuals {
    pub parts: Vec<RobotPart>,
    /// Triangles before and after simplification.
    pub source_triangles: usize,
    pub triangles: usize,
    /// Simplification bound asked for (m), 0 = none, and the largest error
    /// meshoptimizer reported over all meshes (m).
    pub simplify_error_m: f64,
    pub achieved_error_m: f64,
}

/// One visual mesh of one link.
#[derive(Debug, Clone)]
pub struct RobotPart {
    /// Link index in the model (0 = base).
    pub link: usize,
    pub link_name: String,
    /// The mesh frame in the link's COM frame: inertial^-1 * visual origin.
    pub com_from_mesh: Isometry3<f64>,
    pub mesh: Arc<MeshData>,
    pub texture: Option<Arc<TextureData>>,
}

/// Meshes of a URDF geometry with their texture files.
fn geometry_meshes(g: &Geometry, rgba: [f32; 4]) -> Result<Vec<(MeshData, Option<PathBuf>)>, RenderError> {
    Ok(match g {
        Geometry::Box { size_m } => vec![(box_mesh([size_m.x, size_m.y, size_m.z], BoxUv::None, rgba), None)],
        Geometry::Cylinder { radius_m, length_m } => {
            vec![(cylinder_mesh(*radius_m, *length_m, CYLINDER_SEGMENTS, false, rgba, rgba), None)]
        }
        Geometry::Capsule { radius_m, length_m } => vec![(capsule_mesh(*radius_m, *length_m, CYLINDER_SEGMENTS, SPHERE_RINGS, rgba), None)],
        Geometry::Sphere { radius_m } => vec![(sphere_mesh(*radius_m, SPHERE_SEGMENTS, SPHERE_RINGS, false, rgba), None)],
        Geometry::Mesh { path, scale } => load_obj(path, scale, rgba)?.into_iter().map(|p| (p.mesh, p.texture)).collect(),
    })
}

impl RobotVisuals {
    /// Reads every link's visual elements: OBJ meshes with their MTL colours
    /// (times the URDF colour), textures baked into the vertex colours
    /// (`mesh::bake_texture`: the Panda's colors.png is flat colour
    /// regions), primitives tessellated. With `simplify_error_m > 0` meshes
    /// are welded, simplified within that surface error (`mesh::simplify`)
    /// and given crease normals (`mesh::crease_normals`, 40 deg).
    pub fn load(model: &RobotModel, simplify_error_m: f64) -> Result<RobotVisuals, RenderError> {
        let mut textures: HashMap<PathBuf, Arc<TextureData>> = HashMap::new();
        let mut parts = Vec::new();
        let (mut source_triangles, mut triangles, mut achieved_error_m) = (0, 0, 0.0f64);
        for (li, link) in model.links.iter().enumerate() {
            let com_from_link = link.inertial.inverse();
            for v in &link.visuals {
                let rgba = v.rgba.map(|c| c as f32);
                for (mut mesh, tex_path) in geometry_meshes(&v.geometry, rgba)? {
                    if let Some(p) = tex_path.or_else(|| v.texture.clone()) {
                        let tex = match textures.get(&p) {
                            Some(t) => t.clone(),
                            None => {
                                let t = Arc::new(load_texture(&p)?);
                                textures.insert(p, t.clone());
                                t
                            }
                        };
                        bake_texture(&mut mesh, &tex);
                    }
                    source_triangles += mesh.triangle_count();
                    let mesh = if simplify_error_m > 0.0 {
                        let (simple, err) = simplify(&weld(&mesh, false), simplify_error_m);
                        achieved_error_m = achieved_error_m.max(err);
                        crease_normals(&simple, CREASE_DEG)
                    } else {
                        mesh
                    };
                    if mesh.indices.is_empty() {
                        continue;
                    }
                    triangles += mesh.triangle_count();
                    parts.push(RobotPart {
                        link: li,
                        link_name: link.name.clone(),
                        com_from_mesh: com_from_link * v.origin,
                        mesh: Arc::new(mesh),
                        texture: None,
                    });
                }
            }
        }
        Ok(RobotVisuals { parts, source_triangles, triangles, simplify_error_m, achieved_error_m })
    }

    /// Draw parts of a robot spawned in a world.
    pub fn draw_specs(&self, spawned: &SpawnedRobot) -> Vec<DrawSpec> {
        self.parts
            .iter()
            .map(|p| DrawSpec {
                name: p.link_name.clone(),
                role: "robot",
                mesh: p.mesh.clone(),
                texture: p.texture.clone(),
                texture_repeats: false,
                pose: PoseSource::LinkCom { multibody: spawned.handle, link: p.link },
                local: p.com_from_mesh,
                material: Material::SATIN,
                scroll: None,
                seg: Some(ColliderRef::Link(spawned.handle, p.link as i32 - 1)),
            })
            .collect()
    }
}

/// The drawn form of a catalogue object riding as `body`: its shape with the
/// appearance's colours and procedural texture.
pub fn object_spec(spec: &ObjectSpec, body: BodyHandle) -> Result<DrawSpec, RenderError> {
    let base = spec.appearance.base_rgba;
    let white = [1.0f32; 4];
    let (mesh, texture, material) = match (&spec.shape, &spec.appearance.texture) {
        (ObjectShape::Cylinder { radius_m, height_m }, Texture::CanLabel { band_rgba, lid_rgba }) => (
            cylinder_mesh(*radius_m, *height_m, CYLINDER_SEGMENTS, true, white, *lid_rgba),
            Some(texture::can_label(base, *band_rgba, *lid_rgba)),
            Material::METAL,
        ),
        (ObjectShape::Cylinder { radius_m, height_m }, _) => {
            (cylinder_mesh(*radius_m, *height_m, CYLINDER_SEGMENTS, false, base, base), None, Material::SATIN)
        }
        (ObjectShape::Box { size_m }, Texture::CartonPrint { panel_rgba }) => {
            (box_mesh(*size_m, BoxUv::PerFace, white), Some(texture::carton_print(base, *panel_rgba)), Material::MATTE)
        }
        (ObjectShape::Box { size_m }, _) => (box_mesh(*size_m, BoxUv::None, base), None, Material::MATTE),
        (ObjectShape::Hull { points_m }, Texture::AppleSkin { speckle_rgba }) => (
            hull_mesh(points_m, HullShading::Smooth, HullUv::Spherical, white)?,
            Some(texture::apple_skin(base, *speckle_rgba)),
            Material::SATIN,
        ),
        (ObjectShape::Hull { points_m }, _) => (hull_mesh(points_m, HullShading::Flat, HullUv::None, base)?, None, Material::SATIN),
    };
    Ok(DrawSpec {
        name: spec.kind.name().to_string(),
        role: "object",
        mesh: Arc::new(mesh),
        texture: texture.map(Arc::new),
        texture_repeats: matches!(spec.appearance.texture, Texture::AppleSkin { .. } | Texture::CanLabel { .. }),
        pose: PoseSource::Body(body),
        local: Isometry3::identity(),
        material,
        scroll: None,
        seg: Some(ColliderRef::Body(body)),
    })
}

/// A primitive body of any world (tests, custom scenes): a URDF-style
/// geometry in one colour, drawn at the body's pose.
pub fn primitive_spec(name: &str, geometry: &Geometry, rgba: [f32; 4], body: BodyHandle) -> Result<DrawSpec, RenderError> {
    let mut meshes = geometry_meshes(geometry, rgba)?;
    let mut mesh = meshes.remove(0).0;
    for (m, _) in &meshes {
        mesh.append(m);
    }
    Ok(DrawSpec {
        name: name.to_string(),
        role: "other",
        mesh: Arc::new(mesh),
        texture: None,
        texture_repeats: false,
        pose: PoseSource::Body(body),
        local: Isometry3::identity(),
        material: Material::MATTE,
        scroll: None,
        seg: Some(ColliderRef::Body(body)),
    })
}

/// Half side of the drawn table / floor square (m), its tiles and joints (m).
pub const TABLE_HALF_EXTENT_M: f64 = 4.0;
pub const TABLE_TILE_M: f64 = 0.5;
pub const TABLE_JOINT_M: f64 = 0.008;

/// Grey of tile (i, j): a warm grey varied by +-4 % per tile.
fn tile_rgba(i: i32, j: i32) -> [f32; 4] {
    let h = ((i.wrapping_mul(73_856_093) ^ j.wrapping_mul(19_349_663)) as u32).wrapping_mul(0x9e37_79b9) >> 24;
    let g = 0.47 * (0.96 + 0.08 * h as f32 / 255.0);
    [g, g * 0.97, g * 0.92, 1.0]
}

fn table_spec(body: BodyHandle) -> DrawSpec {
    DrawSpec {
        name: "table".into(),
        role: "table",
        mesh: Arc::new(tiled_floor_mesh(TABLE_HALF_EXTENT_M, TABLE_TILE_M, TABLE_JOINT_M, tile_rgba, [0.28, 0.27, 0.25, 1.0])),
        texture: None,
        texture_repeats: false,
        pose: PoseSource::Fixed(Isometry3::identity()),
        local: Isometry3::identity(),
        material: Material::MATTE,
        scroll: None,
        seg: Some(ColliderRef::Body(body)),
    }
}

/// The belt's pattern: one cleat every period (m), the cleat's width (m).
pub const BELT_PERIOD_M: f64 = 0.10;
pub const BELT_CLEAT_M: f64 = 0.007;
/// Colours of the belt: light rubber, darker cleats and sides.
pub const BELT_RGBA: [f32; 4] = [0.80, 0.80, 0.82, 1.0];
pub const BELT_CLEAT_RGBA: [f32; 4] = [0.50, 0.50, 0.52, 1.0];
pub const BELT_SIDE_RGBA: [f32; 4] = [0.55, 0.56, 0.58, 1.0];

/// The belt run (a box 0.40 x 2.0 x 0.10 m centred at `pose`): sides and
/// ends, and the top whose cleats move with the travel. Both are the
/// collider `body`.
fn belt_specs(pose: PoseSource, body: BodyHandle) -> [DrawSpec; 2] {
    let size = [BELT_WIDTH_M, BELT_LENGTH_M, BELT_TOP_Z_M];
    let sides = without_faces_facing(&box_mesh(size, BoxUv::None, BELT_SIDE_RGBA), &Vector3::z());
    let top = belt_top_mesh(BELT_WIDTH_M, BELT_LENGTH_M, BELT_PERIOD_M, BELT_CLEAT_M, BELT_RGBA, BELT_CLEAT_RGBA);
    let part = |name: &str, mesh: MeshData, local: Isometry3<f64>, scroll: Option<Scroll>| DrawSpec {
        name: name.into(),
        role: "belt",
        mesh: Arc::new(mesh),
        texture: None,
        texture_repeats: false,
        pose,
        local,
        material: Material::MATTE,
        scroll,
        seg: Some(ColliderRef::Body(body)),
    };
    let half = BELT_LENGTH_M / 2.0;
    [
        part("belt", sides, Isometry3::identity(), None),
        part(
            "belt",
            top,
            Isometry3::translation(0.0, 0.0, BELT_TOP_Z_M / 2.0),
            Some(Scroll { period_m: BELT_PERIOD_M, min_m: -half, max_m: half }),
        ),
    ]
}

/// Colour of the bins (a dark grey-blue plastic).
pub const BIN_RGBA: [f32; 4] = [0.22, 0.27, 0.35, 1.0];

fn bin_spec(name: String, body: BodyHandle) -> DrawSpec {
    // The same floor and four walls as scene::bins, in the bin's frame.
    let t = BIN_WALL_THICKNESS_M;
    let half_in = BIN_INNER_M / 2.0;
    let (h, off) = (BIN_WALL_HEIGHT_M / 2.0, half_in + t / 2.0);
    let mut mesh = box_mesh([2.0 * (half_in + t), 2.0 * (half_in + t), t], BoxUv::None, BIN_RGBA).transformed(&Isometry3::translation(
        0.0,
        0.0,
        t / 2.0,
    ));
    for (size, at) in [
        ([t, 2.0 * (half_in + t), BIN_WALL_HEIGHT_M], Vector3::new(off, 0.0, h)),
        ([t, 2.0 * (half_in + t), BIN_WALL_HEIGHT_M], Vector3::new(-off, 0.0, h)),
        ([2.0 * (half_in + t), t, BIN_WALL_HEIGHT_M], Vector3::new(0.0, off, h)),
        ([2.0 * (half_in + t), t, BIN_WALL_HEIGHT_M], Vector3::new(0.0, -off, h)),
    ] {
        mesh.append(&box_mesh(size, BoxUv::None, BIN_RGBA).transformed(&Isometry3::translation(at.x, at.y, at.z)));
    }
    DrawSpec {
        name,
        role: "bin",
        mesh: Arc::new(mesh),
        texture: None,
        texture_repeats: false,
        pose: PoseSource::Body(body),
        local: Isometry3::identity(),
        material: Material::SATIN,
        scroll: None,
        seg: Some(ColliderRef::Body(body)),
    }
}

/// The conveyor cell: table, Panda, belt (cleats moving with
/// `Conveyor::travel_m`), bins and the current object, if any.
pub fn cell_scene(cell: &Cell, robot: &RobotVisuals) -> Result<SceneSpec, RenderError> {
    let mut parts = vec![table_spec(cell.table)];
    parts.extend(robot.draw_specs(&cell.panda.spawned));
    parts.extend(belt_specs(PoseSource::BeltRun { surface: cell.conveyor.surface }, cell.conveyor.surface));
    for bin in &cell.bins {
        parts.push(bin_spec(format!("bin_{}", bin.kind.name()), bin.body));
    }
    if let Some(obj) = cell.object() {
        parts.push(object_spec(&obj.spec, obj.body)?);
    }
    Ok(SceneSpec { parts })
}

/// The reference scene: plane, Panda, the static belt box and the can (the
/// catalogue's nominal can appearance).
pub fn reference_scene(scene: &ReferenceScene, robot: &RobotVisuals) -> Result<SceneSpec, RenderError> {
    let mut parts = vec![table_spec(scene.plane)];
    parts.extend(robot.draw_specs(&scene.panda.spawned));
    parts.extend(belt_specs(PoseSource::Body(scene.belt), scene.belt));
    let mut can = ObjectSpec::nominal(crate::scene::ObjectKind::Can);
    can.shape = ObjectShape::Cylinder { radius_m: crate::scene::CAN_RADIUS_M, height_m: crate::scene::CAN_HEIGHT_M };
    parts.push(object_spec(&can, scene.can)?);
    Ok(SceneSpec { parts })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::ObjectKind;

    #[test]
    fn belt_run_stays_over_the_visible_stretch() {
        // At travel 0 the surface's centre is (L - S) / 2 upstream of the run's.
        assert!((belt_run_offset_m(0.0) - (BELT_LENGTH_M - SURFACE_LENGTH_M) / 2.0).abs() < 1e-15);
        assert!((belt_run_offset_m(1.25) - belt_run_offset_m(0.0) - 1.25).abs() < 1e-15);
    }

    #[test]
    fn every_catalogue_object_gets_a_closed_textured_mesh() {
        for kind in ObjectKind::ALL {
            let spec = ObjectSpec::nominal(kind);
            let d = object_spec(&spec, BodyHandle::for_tests(7)).unwrap();
            assert!(d.mesh.triangle_count() >= 8, "{kind}");
            assert_eq!(d.seg, Some(ColliderRef::Body(BodyHandle::for_tests(7))));
            let textured = !matches!(spec.appearance.texture, Texture::Plain);
            assert_eq!(d.texture.is_some(), textured, "{kind}");
            // The mesh spans the shape's height.
            let (lo, hi) = d.mesh.bounds().unwrap();
            assert!(((hi[2] - lo[2]) as f64 - spec.shape.height_m()).abs() < 1e-6, "{kind}");
        }
    }
}

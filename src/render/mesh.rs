//! Triangle meshes on the CPU: the vertex layout the GPU gets, tessellated
//! primitives (box, cylinder, sphere, capsule, convex hull, the tiled
//! floor and the belt's top), OBJ visual meshes (tobj) with their MTL
//! colours and texture paths, texture baking into vertex colours, and the
//! optional simplification (meshoptimizer) with its error bound. Pure:
//! nothing here touches GL or a world.
//!
//! Conventions: triangles wind counter-clockwise seen from outside (the
//! renderer culls back faces); texture coordinates follow images (v = 0 is
//! the first row, v grows downwards); a vertex whose uv is [`NO_UV`] ignores
//! the texture and shows its colour only.
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Point3, Vector3};

use super::RenderError;

/// One vertex as the GPU reads it (48 bytes, `#[repr(C)]`).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Vertex {
    /// Position in the mesh frame (m).
    pub position: [f32; 3],
    /// Unit normal in the mesh frame.
    pub normal: [f32; 3],
    /// Texture coordinate, or [`NO_UV`].
    pub uv: [f32; 2],
    /// Linear RGBA, multiplied with the texture and the draw's tint.
    pub color: [f32; 4],
}

/// The uv of an untextured vertex: far below any real coordinate (tiling
/// textures use metric coordinates of either sign); the shader tests
/// `u > NO_UV_THRESHOLD`.
pub const NO_UV: [f32; 2] = [-1.0e6, -1.0e6];
/// Texture coordinates below this are [`NO_UV`].
pub const NO_UV_THRESHOLD: f32 = -1.0e5;

/// An indexed triangle mesh.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MeshData {
    pub vertices: Vec<Vertex>,
    /// Three per triangle.
    pub indices: Vec<u32>,
}

fn f3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn v3(a: [f32; 3]) -> Vector3<f64> {
    Vector3::new(a[0] as f64, a[1] as f64, a[2] as f64)
}

impl MeshData {
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// Appends another mesh.
    pub fn append(&mut self, other: &MeshData) {
        let base = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.indices.extend(other.indices.iter().map(|i| i + base));
    }

    /// The mesh moved by a rigid transform (normals rotated).
    pub fn transformed(&self, pose: &Isometry3<f64>) -> MeshData {
        let mut out = self.clone();
        for v in &mut out.vertices {
            v.position = f3(&(pose * Point3::from(v3(v.position))).coords);
            v.normal = f3(&(pose.rotation * v3(v.normal)));
        }
        out
    }

    /// Axis-aligned bounds (m), None when empty.
    pub fn bounds(&self) -> Option<([f32; 3], [f32; 3])> {
        let first = self.vertices.first()?.position;
        Some(self.vertices.iter().fold((first, first), |(lo, hi), v| {
            let p = v.position;
            ([lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])], [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])])
        }))
    }

    fn push(&mut self, position: Vector3<f64>, normal: Vector3<f64>, uv: [f32; 2], color: [f32; 4]) -> u32 {
        self.vertices.push(Vertex { position: f3(&position), normal: f3(&normal), uv, color });
        (self.vertices.len() - 1) as u32
    }

    /// A triangle wound so that its geometric normal agrees with `outward`.
    fn tri_oriented(&mut self, a: u32, b: u32, c: u32, outward: &Vector3<f64>) {
        let p = |i: u32| v3(self.vertices[i as usize].position);
        let n = (p(b) - p(a)).cross(&(p(c) - p(a)));
        if n.dot(outward) >= 0.0 {
            self.indices.extend_from_slice(&[a, b, c]);
        } else {
            self.indices.extend_from_slice(&[a, c, b]);
        }
    }
}

/// How a box's faces are textured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoxUv {
    /// No texture.
    None,
    /// Every face shows the whole texture, upright on the side faces.
    PerFace,
    /// Texture coordinates in units of `period_m` of the box's own
    /// coordinates (a tiling texture such as the belt's).
    Metric { period_m: f64 },
}

/// A box of full size `size_m` centred on the origin.
pub fn box_mesh(size_m: [f64; 3], uv: BoxUv, rgba: [f32; 4]) -> MeshData {
    let h = Vector3::new(size_m[0] / 2.0, size_m[1] / 2.0, size_m[2] / 2.0);
    let mut m = MeshData::default();
    for axis in 0..3 {
        for sign in [1.0, -1.0] {
            let mut n = Vector3::zeros();
            n[axis] = sign;
            let (ua, va) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut corners = Vec::with_capacity(4);
            for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let mut p = Vector3::zeros();
                p[axis] = sign * h[axis];
                p[ua] = su * h[ua];
                p[va] = sv * h[va];
                corners.push(p);
            }
            let ids: Vec<u32> = corners
                .iter()
                .map(|p| {
                    let t = match uv {
                        BoxUv::None => NO_UV,
                        BoxUv::PerFace => per_face_uv(p, &n, &h),
                        BoxUv::Metric { period_m } => metric_uv(p, &n, period_m),
                    };
                    m.push(*p, n, t, rgba)
                })
                .collect();
            m.tri_oriented(ids[0], ids[1], ids[2], &n);
            m.tri_oriented(ids[0], ids[2], ids[3], &n);
        }
    }
    m
}

/// Upright face coordinates: side faces have v down the box's z, u to the
/// right of a viewer facing the face; top and bottom use x and y.
fn per_face_uv(p: &Vector3<f64>, n: &Vector3<f64>, h: &Vector3<f64>) -> [f32; 2] {
    if n.z.abs() > 0.5 {
        [(0.5 + p.x / (2.0 * h.x)) as f32, (0.5 - p.y / (2.0 * h.y)) as f32]
    } else {
        let right = Vector3::z().cross(n);
        let half_w = (right.x * h.x).abs() + (right.y * h.y).abs();
        [(0.5 + p.dot(&right) / (2.0 * half_w)) as f32, (0.5 - p.z / (2.0 * h.z)) as f32]
    }
}

fn metric_uv(p: &Vector3<f64>, n: &Vector3<f64>, period_m: f64) -> [f32; 2] {
    if n.z.abs() > 0.5 {
        [(p.x / period_m) as f32, (p.y / period_m) as f32]
    } else if n.x.abs() > 0.5 {
        [(p.y / period_m) as f32, (p.z / period_m) as f32]
    } else {
        [(p.x / period_m) as f32, (p.z / period_m) as f32]
    }
}

/// A cylinder along z centred on the origin with `segments` sides. The side
/// is textured with u around (0 at +x, counter-clockwise) and v from the top
/// rim (0) to the bottom rim (1) when `side_textured`; the caps are plain
/// `cap_rgba`.
pub fn cylinder_mesh(
    radius_m: f64,
    height_m: f64,
    segments: usize,
    side_textured: bool,
    side_rgba: [f32; 4],
    cap_rgba: [f32; 4],
) -> MeshData {
    let segments = segments.max(3);
    let hz = height_m / 2.0;
    let mut m = MeshData::default();
    for k in 0..segments {
        let (a0, a1) = (k as f64 / segments as f64, (k + 1) as f64 / segments as f64);
        let dir = |a: f64| Vector3::new((a * std::f64::consts::TAU).cos(), (a * std::f64::consts::TAU).sin(), 0.0);
        let (d0, d1) = (dir(a0), dir(a1));
        let uv = |a: f64, v: f32| if side_textured { [a as f32, v] } else { NO_UV };
        let i0 = m.push(d0 * radius_m + Vector3::z() * hz, d0, uv(a0, 0.0), side_rgba);
        let i1 = m.push(d1 * radius_m + Vector3::z() * hz, d1, uv(a1, 0.0), side_rgba);
        let i2 = m.push(d1 * radius_m - Vector3::z() * hz, d1, uv(a1, 1.0), side_rgba);
        let i3 = m.push(d0 * radius_m - Vector3::z() * hz, d0, uv(a0, 1.0), side_rgba);
        let out = (d0 + d1) / 2.0;
        m.tri_oriented(i0, i3, i2, &out);
        m.tri_oriented(i0, i2, i1, &out);
    }
    for sign in [1.0, -1.0] {
        let n = Vector3::z() * sign;
        let c = m.push(n * hz, n, NO_UV, cap_rgba);
        let rim: Vec<u32> = (0..segments)
            .map(|k| {
                let a = k as f64 / segments as f64 * std::f64::consts::TAU;
                m.push(Vector3::new(a.cos() * radius_m, a.sin() * radius_m, sign * hz), n, NO_UV, cap_rgba)
            })
            .collect();
        for k in 0..segments {
            m.tri_oriented(c, rim[k], rim[(k + 1) % segments], &n);
        }
    }
    m
}

/// A UV sphere centred on the origin (`segments` around z, `rings` from
/// pole to pole). uv: u around, v from the north pole (0) to the south (1).
pub fn sphere_mesh(radius_m: f64, segments: usize, rings: usize, textured: bool, rgba: [f32; 4]) -> MeshData {
    let mut m = MeshData::default();
    push_sphere_band(&mut m, radius_m, segments.max(3), rings.max(2), 0, rings.max(2), 0.0, textured, rgba);
    m
}

/// Rings `r0..=r1` of a UV sphere whose centre sits at z = `z_center`
/// (a capsule's hemispheres).
#[allow(clippy::too_many_arguments)]
fn push_sphere_band(
    m: &mut MeshData,
    r: f64,
    segments: usize,
    rings: usize,
    r0: usize,
    r1: usize,
    z_center: f64,
    textured: bool,
    rgba: [f32; 4],
) {
    let point = |ring: usize, seg: usize| {
        let theta = std::f64::consts::PI * ring as f64 / rings as f64;
        let phi = std::f64::consts::TAU * seg as f64 / segments as f64;
        let n = Vector3::new(theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos());
        (n * r + Vector3::z() * z_center, n, [seg as f32 / segments as f32, ring as f32 / rings as f32])
    };
    let cols = segments + 1;
    let mut ids = Vec::with_capacity((r1 - r0 + 1) * cols);
    for ring in r0..=r1 {
        for seg in 0..cols {
            let (p, n, uv) = point(ring, seg);
            ids.push(m.push(p, n, if textured { uv } else { NO_UV }, rgba));
        }
    }
    for ring in 0..(r1 - r0) {
        for seg in 0..segments {
            let a = ids[ring * cols + seg];
            let b = ids[ring * cols + seg + 1];
            let c = ids[(ring + 1) * cols + seg + 1];
            let d = ids[(ring + 1) * cols + seg];
            let out = v3(m.vertices[a as usize].normal) + v3(m.vertices[c as usize].normal);
            if ring + r0 != 0 {
                m.tri_oriented(a, b, c, &out);
            }
            if ring + r0 + 1 != rings {
                m.tri_oriented(a, c, d, &out);
            }
        }
    }
}

/// A capsule along z: a cylinder of `length_m` between two hemispheres of
/// `radius_m` (URDF and Bullet convention: total height length + 2 radius).
pub fn capsule_mesh(radius_m: f64, length_m: f64, segments: usize, rings: usize, rgba: [f32; 4]) -> MeshData {
    let rings = (rings.max(2) / 2) * 2;
    let mut m = MeshData::default();
    let hz = length_m / 2.0;
    push_sphere_band(&mut m, radius_m, segments.max(3), rings, 0, rings / 2, hz, false, rgba);
    push_sphere_band(&mut m, radius_m, segments.max(3), rings, rings / 2, rings, -hz, false, rgba);
    let side = cylinder_mesh(radius_m, length_m, segments, false, rgba, rgba);
    // Keep only the side wall of the cylinder (its first 2 * segments triangles).
    let mut wall = MeshData { vertices: side.vertices, indices: side.indices[..segments.max(3) * 6].to_vec() };
    wall.vertices.truncate(segments.max(3) * 4);
    m.append(&wall);
    m
}

/// Shading of a hull's faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HullShading {
    /// One normal per face (prisms, boxes).
    Flat,
    /// Normals averaged over faces meeting at less than 45 deg (a faceted
    /// apple looks round), flat across sharper edges.
    Smooth,
}

/// The faces of the convex hull of `points`: each a polygon of point
/// indices wound counter-clockwise seen from outside. Coplanar points are
/// merged into one polygon. Brute force over point triples: meant for the
/// catalogue's small hulls (under ~150 points). Errors when the points span
/// no volume.
pub fn convex_hull_faces(points: &[Vector3<f64>]) -> Result<Vec<Vec<usize>>, RenderError> {
    let n = points.len();
    if !(4..=400).contains(&n) {
        return Err(RenderError::invalid("hull", format!("{n} points (4..=400 are supported)")));
    }
    let extent = points.iter().fold(0.0f64, |m, p| m.max(p.abs().max()));
    let eps = 1e-9 * extent.max(1e-6);
    let mut planes: Vec<(Vector3<f64>, f64)> = Vec::new();
    let mut faces = Vec::new();
    for i in 0..n {
        for j in (i + 1)..n {
            for k in (j + 1)..n {
                let normal = (points[j] - points[i]).cross(&(points[k] - points[i]));
                let len = normal.norm();
                if len <= eps * extent.max(1e-6) {
                    continue;
                }
                let mut nrm = normal / len;
                let mut d = nrm.dot(&points[i]);
                let (mut above, mut below) = (false, false);
                for p in points {
                    let s = nrm.dot(p) - d;
                    above |= s > eps;
                    below |= s < -eps;
                    if above && below {
                        break;
                    }
                }
                if above && below {
                    continue;
                }
                if above {
                    nrm = -nrm;
                    d = -d;
                }
                if planes.iter().any(|(pn, pd)| (pn - nrm).norm() < 1e-6 && (pd - d).abs() < 10.0 * eps) {
                    continue;
                }
                planes.push((nrm, d));
                let on: Vec<usize> = (0..n).filter(|&q| (nrm.dot(&points[q]) - d).abs() <= eps).collect();
                faces.push(polygon_on_plane(points, &on, &nrm));
            }
        }
    }
    if faces.len() < 4 {
        return Err(RenderError::invalid("hull", "the points span no volume"));
    }
    Ok(faces)
}

/// The convex polygon of coplanar points, counter-clockwise about `normal`
/// (duplicates and points inside edges dropped).
fn polygon_on_plane(points: &[Vector3<f64>], on: &[usize], normal: &Vector3<f64>) -> Vec<usize> {
    let u = if normal.x.abs() < 0.9 { Vector3::x() } else { Vector3::y() };
    let e1 = (u - normal * normal.dot(&u)).normalize();
    let e2 = normal.cross(&e1);
    let mut pts: Vec<(f64, f64, usize)> = on.iter().map(|&q| (points[q].dot(&e1), points[q].dot(&e2), q)).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup_by(|a, b| (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12);
    let cross = |o: &(f64, f64, usize), a: &(f64, f64, usize), b: &(f64, f64, usize)| (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0);
    // Andrew's monotone chain, counter-clockwise in (e1, e2) = about `normal`.
    // Turns smaller than this (m^2) count as straight: points inside edges go.
    let straight = 1e-16;
    let mut hull: Vec<(f64, f64, usize)> = Vec::new();
    for p in &pts {
        while hull.len() >= 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= straight {
            hull.pop();
        }
        hull.push(*p);
    }
    let lower_len = hull.len() + 1;
    for p in pts.iter().rev().skip(1) {
        while hull.len() >= lower_len && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= straight {
            hull.pop();
        }
        hull.push(*p);
    }
    hull.pop();
    hull.into_iter().map(|p| p.2).collect()
}

/// How a hull is textured.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HullUv {
    None,
    /// Spherical: u = longitude about z, v = colatitude, from the centroid.
    Spherical,
}

/// A convex hull mesh of `points` (m, mesh frame).
pub fn hull_mesh(points: &[[f64; 3]], shading: HullShading, uv: HullUv, rgba: [f32; 4]) -> Result<MeshData, RenderError> {
    let pts: Vec<Vector3<f64>> = points.iter().map(|p| Vector3::new(p[0], p[1], p[2])).collect();
    if pts.iter().any(|p| !p.iter().all(|c| c.is_finite())) {
        return Err(RenderError::invalid("hull", "a point is not finite"));
    }
    let faces = convex_hull_faces(&pts)?;
    let face_normal = |f: &Vec<usize>| {
        let mut n = Vector3::zeros();
        for k in 1..f.len() - 1 {
            n += (pts[f[k]] - pts[f[0]]).cross(&(pts[f[k + 1]] - pts[f[0]]));
        }
        n.normalize()
    };
    let normals: Vec<Vector3<f64>> = faces.iter().map(face_normal).collect();
    let mut faces_of_point: HashMap<usize, Vec<usize>> = HashMap::new();
    for (fi, f) in faces.iter().enumerate() {
        for &q in f {
            faces_of_point.entry(q).or_default().push(fi);
        }
    }
    let centroid = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let cos_crease = 45f64.to_radians().cos();
    let mut m = MeshData::default();
    for (fi, f) in faces.iter().enumerate() {
        let nf = normals[fi];
        let mut uvs: Vec<[f32; 2]> = f
            .iter()
            .map(|&q| match uv {
                HullUv::None => NO_UV,
                HullUv::Spherical => {
                    let d = pts[q] - centroid;
                    let lon = d.y.atan2(d.x) / std::f64::consts::TAU + 0.5;
                    let lat = (d.z / d.norm().max(1e-12)).clamp(-1.0, 1.0).acos() / std::f64::consts::PI;
                    [lon as f32, lat as f32]
                }
            })
            .collect();
        if uv == HullUv::Spherical {
            // A face across the longitude seam: unwrap it (the texture repeats).
            let max_u = uvs.iter().map(|t| t[0]).fold(f32::MIN, f32::max);
            for t in &mut uvs {
                if max_u - t[0] > 0.5 {
                    t[0] += 1.0;
                }
            }
        }
        let ids: Vec<u32> = f
            .iter()
            .zip(&uvs)
            .map(|(&q, t)| {
                let n = match shading {
                    HullShading::Flat => nf,
                    HullShading::Smooth => {
                        let s: Vector3<f64> = faces_of_point[&q].iter().map(|&g| normals[g]).filter(|ng| ng.dot(&nf) >= cos_crease).sum();
                        s.normalize()
                    }
                };
                m.push(pts[q], n, *t, rgba)
            })
            .collect();
        for k in 1..ids.len() - 1 {
            m.tri_oriented(ids[0], ids[k], ids[k + 1], &nf);
        }
    }
    Ok(m)
}

/// One part of an OBJ file: the triangles of the materials that share a
/// texture (or have none).
#[derive(Debug, Clone, PartialEq)]
pub struct ObjPart {
    pub mesh: MeshData,
    /// The diffuse texture (`map_Kd`) of these triangles, resolved.
    pub texture: Option<PathBuf>,
}

/// Reads an OBJ visual mesh scaled by `scale`: colours from its MTL (`Kd`
/// times `tint`), texture coordinates kept for textured materials, normals
/// from the file (computed per face when absent). A missing MTL file is not
/// an error (PyBullet ignores it too: pybullet_data's Panda names MTL files
/// it does not ship); every vertex then gets `tint`.
pub fn load_obj(path: &Path, scale: &Vector3<f64>, tint: [f32; 4]) -> Result<Vec<ObjPart>, RenderError> {
    let bad = |reason: String| RenderError::Mesh { path: path.to_path_buf(), reason };
    if !path.is_file() {
        return Err(bad("no such file".into()));
    }
    let opts = tobj::LoadOptions { triangulate: true, single_index: true, ..Default::default() };
    let (models, materials) = tobj::load_obj(path, &opts).map_err(|e| bad(e.to_string()))?;
    let materials = materials.unwrap_or_default();
    let dir = path.parent().unwrap_or(Path::new("."));
    let mut parts: Vec<ObjPart> = Vec::new();
    for model in &models {
        let mesh = &model.mesh;
        let material = mesh.material_id.and_then(|i| materials.get(i));
        let kd = material.and_then(|m| m.diffuse).unwrap_or([1.0, 1.0, 1.0]);
        let alpha = material.and_then(|m| m.dissolve).unwrap_or(1.0);
        let color = [kd[0] as f32 * tint[0], kd[1] as f32 * tint[1], kd[2] as f32 * tint[2], alpha as f32 * tint[3]];
        let texture = material.and_then(|m| m.diffuse_texture.as_ref()).filter(|t| !t.trim().is_empty()).map(|t| dir.join(t.trim()));
        let nverts = mesh.positions.len() / 3;
        if mesh.indices.iter().any(|&i| i as usize >= nverts) {
            return Err(bad(format!("object {:?} has a face index past its {nverts} vertices", model.name)));
        }
        if mesh.positions.iter().any(|c| !c.is_finite()) {
            return Err(bad(format!("object {:?} has a non-finite vertex", model.name)));
        }
        let has_normals = mesh.normals.len() == mesh.positions.len();
        let has_uv = texture.is_some() && mesh.texcoords.len() / 2 == nverts;
        let mut part = MeshData::default();
        let pos = |i: usize| {
            Vector3::new(mesh.positions[3 * i] * scale.x, mesh.positions[3 * i + 1] * scale.y, mesh.positions[3 * i + 2] * scale.z)
        };
        if has_normals {
            for i in 0..nverts {
                let n = Vector3::new(mesh.normals[3 * i] / scale.x, mesh.normals[3 * i + 1] / scale.y, mesh.normals[3 * i + 2] / scale.z);
                let n = if n.norm() > 1e-12 { n.normalize() } else { Vector3::z() };
                let uv = if has_uv { [mesh.texcoords[2 * i] as f32, 1.0 - mesh.texcoords[2 * i + 1] as f32] } else { NO_UV };
                part.push(pos(i), n, uv, color);
            }
            for t in mesh.indices.chunks_exact(3) {
                let (a, b, c) = (t[0], t[1], t[2]);
                let geometric = (pos(b as usize) - pos(a as usize)).cross(&(pos(c as usize) - pos(a as usize)));
                if geometric.norm() > 0.0 {
                    part.indices.extend_from_slice(&[a, b, c]);
                }
            }
        } else {
            for t in mesh.indices.chunks_exact(3) {
                let p: Vec<Vector3<f64>> = t.iter().map(|&i| pos(i as usize)).collect();
                let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
                if n.norm() == 0.0 {
                    continue;
                }
                let n = n.normalize();
                for (k, &i) in t.iter().enumerate() {
                    let uv = if has_uv {
                        [mesh.texcoords[2 * i as usize] as f32, 1.0 - mesh.texcoords[2 * i as usize + 1] as f32]
                    } else {
                        NO_UV
                    };
                    let id = part.push(p[k], n, uv, color);
                    part.indices.push(id);
                }
            }
        }
        let texture = if has_uv { texture } else { None };
        match parts.iter_mut().find(|p| p.texture == texture) {
            Some(existing) => existing.mesh.append(&part),
            None => parts.push(ObjPart { mesh: part, texture }),
        }
    }
    parts.retain(|p| !p.mesh.indices.is_empty());
    if parts.is_empty() {
        return Err(bad("no triangles".into()));
    }
    Ok(parts)
}

impl meshopt::DecodePosition for Vertex {
    fn decode_position(&self) -> [f32; 3] {
        self.position
    }
}

/// Simplifies a mesh by edge collapses (meshoptimizer's quadric
/// simplifier) while the surface moves by at most about `max_error_m`
/// (meshoptimizer's absolute error: the largest distance from a collapsed
/// vertex to the planes of the triangles it stood for). Attribute seams
/// (vertices split for different colours, uv or normals: `weld` first to
/// drop splits that only differ in normal) and open borders are kept.
/// Returns the mesh with only the vertices it still uses and the error
/// meshoptimizer reports.
pub fn simplify(mesh: &MeshData, max_error_m: f64) -> (MeshData, f64) {
    if !(max_error_m > 0.0) || mesh.indices.is_empty() {
        return (mesh.clone(), 0.0);
    }
    let mut achieved = 0.0f32;
    let indices = meshopt::simplify_decoder(
        &mesh.indices,
        &mesh.vertices,
        0,
        max_error_m as f32,
        meshopt::SimplifyOptions::ErrorAbsolute | meshopt::SimplifyOptions::LockBorder,
        Some(&mut achieved),
    );
    (compact(&mesh.vertices, &indices), achieved as f64)
}

/// Merges vertices that are bit-identical in position, uv and colour (and
/// normal, when `keep_normals`; otherwise merged normals are summed and
/// renormalised). OBJ files split a vertex wherever its normal or uv
/// differs; welding first lets the simplifier collapse across those splits.
pub fn weld(mesh: &MeshData, keep_normals: bool) -> MeshData {
    let mut map: HashMap<[u32; 12], u32> = HashMap::new();
    let mut out = MeshData { vertices: Vec::new(), indices: Vec::with_capacity(mesh.indices.len()) };
    for &i in &mesh.indices {
        let v = mesh.vertices[i as usize];
        let n = if keep_normals { v.normal } else { [0.0; 3] };
        let key = [
            v.position[0].to_bits(),
            v.position[1].to_bits(),
            v.position[2].to_bits(),
            n[0].to_bits(),
            n[1].to_bits(),
            n[2].to_bits(),
            v.uv[0].to_bits(),
            v.uv[1].to_bits(),
            v.color[0].to_bits(),
            v.color[1].to_bits(),
            v.color[2].to_bits(),
            v.color[3].to_bits(),
        ];
        let id = *map.entry(key).or_insert_with(|| {
            out.vertices.push(Vertex { normal: n, ..v });
            (out.vertices.len() - 1) as u32
        });
        if !keep_normals {
            let o = &mut out.vertices[id as usize].normal;
            for (o, n) in o.iter_mut().zip(v.normal) {
                *o += n;
            }
        }
        out.indices.push(id);
    }
    if !keep_normals {
        for v in &mut out.vertices {
            let n = v3(v.normal);
            v.normal = if n.norm() > 1e-12 { f3(&n.normalize()) } else { [0.0, 0.0, 1.0] };
        }
    }
    out
}

/// Normals from the geometry: each triangle corner gets the area-weighted
/// mean of the normals of the triangles around its position whose normal
/// is within `crease_deg` of its own (smooth across soft edges, sharp
/// across hard ones). Identical corners are merged again afterwards.
pub fn crease_normals(mesh: &MeshData, crease_deg: f64) -> MeshData {
    let key = |v: &Vertex| [v.position[0].to_bits(), v.position[1].to_bits(), v.position[2].to_bits()];
    let p = |i: u32| v3(mesh.vertices[i as usize].position);
    let faces: Vec<Vector3<f64>> = mesh.indices.chunks_exact(3).map(|t| (p(t[1]) - p(t[0])).cross(&(p(t[2]) - p(t[0])))).collect();
    let mut around: HashMap<[u32; 3], Vec<usize>> = HashMap::new();
    for (f, t) in mesh.indices.chunks_exact(3).enumerate() {
        for &i in t {
            around.entry(key(&mesh.vertices[i as usize])).or_default().push(f);
        }
    }
    let cos_crease = crease_deg.to_radians().cos();
    let mut corners = MeshData { vertices: Vec::with_capacity(mesh.indices.len()), indices: Vec::with_capacity(mesh.indices.len()) };
    for (f, t) in mesh.indices.chunks_exact(3).enumerate() {
        let nf = faces[f].try_normalize(0.0).unwrap_or(Vector3::z());
        for &i in t {
            let v = mesh.vertices[i as usize];
            let sum: Vector3<f64> = around[&key(&v)]
                .iter()
                .map(|&g| faces[g])
                .filter(|ng| ng.try_normalize(0.0).is_some_and(|u| u.dot(&nf) >= cos_crease))
                .sum();
            let n = sum.try_normalize(0.0).unwrap_or(nf);
            corners.vertices.push(Vertex { normal: f3(&n), ..v });
            corners.indices.push((corners.vertices.len() - 1) as u32);
        }
    }
    weld(&corners, true)
}

/// A mesh of the vertices `indices` use, in first-use order.
fn compact(vertices: &[Vertex], indices: &[u32]) -> MeshData {
    let mut remap = vec![u32::MAX; vertices.len()];
    let mut out = MeshData { vertices: Vec::new(), indices: Vec::with_capacity(indices.len()) };
    for &i in indices {
        let r = &mut remap[i as usize];
        if *r == u32::MAX {
            *r = out.vertices.len() as u32;
            out.vertices.push(vertices[i as usize]);
        }
        out.indices.push(*r);
    }
    out
}

/// Multiplies each textured vertex's colour by the texture's bilinear
/// sample at its uv (repeating) and marks it untextured: for textures of
/// flat colour regions, such as the Panda's colors.png, this looks the same
/// and spares the renderer the per-pixel texture fetch.
pub fn bake_texture(mesh: &mut MeshData, texture: &super::texture::TextureData) {
    let (w, h) = (texture.width as i64, texture.height as i64);
    let texel = |x: i64, y: i64| {
        let p = texture.pixel(x.rem_euclid(w) as u32, y.rem_euclid(h) as u32);
        [p[0] as f32 / 255.0, p[1] as f32 / 255.0, p[2] as f32 / 255.0, p[3] as f32 / 255.0]
    };
    for v in &mut mesh.vertices {
        if v.uv[0] <= NO_UV_THRESHOLD {
            continue;
        }
        let (x, y) = (v.uv[0] as f64 * w as f64 - 0.5, v.uv[1] as f64 * h as f64 - 0.5);
        let (x0, y0) = (x.floor() as i64, y.floor() as i64);
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let (a, b, c, d) = (texel(x0, y0), texel(x0 + 1, y0), texel(x0, y0 + 1), texel(x0 + 1, y0 + 1));
        for k in 0..4 {
            let top = a[k] + (b[k] - a[k]) * fx;
            let bottom = c[k] + (d[k] - c[k]) * fx;
            v.color[k] *= top + (bottom - top) * fy;
        }
        v.uv = NO_UV;
    }
}

/// A square floor of `2 half_extent_m` in the z = 0 plane facing +z, laid
/// with tiles of `tile_m` separated by joints of `joint_m`, in per-tile
/// colours from `tile_rgba(i, j)` and `joint_rgba`: texture-free (llvmpipe
/// pays for every textured pixel; a floor covers most of the image).
pub fn tiled_floor_mesh(
    half_extent_m: f64,
    tile_m: f64,
    joint_m: f64,
    tile_rgba: impl Fn(i32, i32) -> [f32; 4],
    joint_rgba: [f32; 4],
) -> MeshData {
    let mut m = MeshData::default();
    let n = Vector3::z();
    let tiles = (2.0 * half_extent_m / tile_m).round().max(1.0) as i32;
    let start = -half_extent_m;
    let quad = |m: &mut MeshData, x0: f64, y0: f64, x1: f64, y1: f64, rgba: [f32; 4]| {
        let ids: Vec<u32> =
            [(x0, y0), (x1, y0), (x1, y1), (x0, y1)].iter().map(|(x, y)| m.push(Vector3::new(*x, *y, 0.0), n, NO_UV, rgba)).collect();
        m.tri_oriented(ids[0], ids[1], ids[2], &n);
        m.tri_oriented(ids[0], ids[2], ids[3], &n);
    };
    let g = joint_m / 2.0;
    for i in 0..tiles {
        for j in 0..tiles {
            let (x0, y0) = (start + i as f64 * tile_m, start + j as f64 * tile_m);
            quad(&mut m, x0 + g, y0 + g, x0 + tile_m - g, y0 + tile_m - g, tile_rgba(i, j));
        }
    }
    let end = start + tiles as f64 * tile_m;
    for k in 0..=tiles {
        let c = start + k as f64 * tile_m;
        quad(&mut m, c - g, start, c + g, end, joint_rgba);
        quad(&mut m, start, c - g, end, c + g, joint_rgba);
    }
    m
}

/// The belt's top surface in the belt's frame (centre of the top at the
/// origin, y along the travel): strips of `period_m`, each a light band
/// and a darker cleat of `cleat_m`, covering y from `-length/2 - period` to
/// `length/2`, so that shifted by any travel in [0, period) and clamped to
/// the run (the renderer's scroll) it still covers the whole run.
pub fn belt_top_mesh(width_m: f64, length_m: f64, period_m: f64, cleat_m: f64, band_rgba: [f32; 4], cleat_rgba: [f32; 4]) -> MeshData {
    let mut m = MeshData::default();
    let n = Vector3::z();
    let (hx, hy) = (width_m / 2.0, length_m / 2.0);
    let periods = (length_m / period_m).ceil() as i32 + 1;
    let mut y = -hy - period_m;
    for _ in 0..periods {
        for (y0, y1, rgba) in [(y, y + period_m - cleat_m, band_rgba), (y + period_m - cleat_m, y + period_m, cleat_rgba)] {
            let ids: Vec<u32> = [(-hx, y0), (hx, y0), (hx, y1), (-hx, y1)]
                .iter()
                .map(|(x, yy)| m.push(Vector3::new(*x, *yy, 0.0), n, NO_UV, rgba))
                .collect();
            m.tri_oriented(ids[0], ids[1], ids[2], &n);
            m.tri_oriented(ids[0], ids[2], ids[3], &n);
        }
        y += period_m;
    }
    m
}

/// The mesh without the faces whose normal points along `normal` (e.g. a
/// box without its top, under a separate top surface).
pub fn without_faces_facing(mesh: &MeshData, normal: &Vector3<f64>) -> MeshData {
    let mut indices = Vec::new();
    for t in mesh.indices.chunks_exact(3) {
        let n: Vector3<f64> = t.iter().map(|&i| v3(mesh.vertices[i as usize].normal)).sum();
        if n.normalize().dot(normal) < 0.999 {
            indices.extend_from_slice(t);
        }
    }
    compact(&mesh.vertices, &indices)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every triangle's winding agrees with its vertices' normals (outward).
    fn assert_outward(m: &MeshData) {
        for t in m.indices.chunks_exact(3) {
            let p = |i: u32| v3(m.vertices[i as usize].position);
            let g = (p(t[1]) - p(t[0])).cross(&(p(t[2]) - p(t[0])));
            if g.norm() < 1e-14 {
                continue;
            }
            let n: Vector3<f64> = t.iter().map(|&i| v3(m.vertices[i as usize].normal)).sum();
            assert!(g.dot(&n) > 0.0, "triangle {t:?} winds inwards");
        }
    }

    /// Volume by the divergence theorem (closed, outward-wound meshes).
    fn volume(m: &MeshData) -> f64 {
        m.indices
            .chunks_exact(3)
            .map(|t| {
                let p = |i: u32| v3(m.vertices[i as usize].position);
                p(t[0]).dot(&p(t[1]).cross(&p(t[2]))) / 6.0
            })
            .sum()
    }

    #[test]
    fn box_is_closed_outward_and_has_its_volume() {
        let m = box_mesh([0.1, 0.2, 0.3], BoxUv::PerFace, [1.0; 4]);
        assert_eq!(m.triangle_count(), 12);
        assert_outward(&m);
        assert!((volume(&m) - 0.006).abs() < 1e-9);
        let (lo, hi) = m.bounds().unwrap();
        assert_eq!(lo, [-0.05, -0.1, -0.15]);
        assert_eq!(hi, [0.05, 0.1, 0.15]);
        // Side faces are upright: the top edge has v = 0.
        assert!(m.vertices.iter().filter(|v| v.normal[2] == 0.0 && v.position[2] > 0.0).all(|v| v.uv[1] == 0.0));
    }

    #[test]
    fn cylinder_sphere_capsule_are_outward_with_close_volumes() {
        let (r, h) = (0.0225, 0.107);
        let c = cylinder_mesh(r, h, 64, true, [1.0; 4], [1.0; 4]);
        assert_outward(&c);
        let exact = std::f64::consts::PI * r * r * h;
        assert!((volume(&c) - exact).abs() / exact < 0.01, "{}", volume(&c));
        let s = sphere_mesh(0.02, 48, 24, true, [1.0; 4]);
        assert_outward(&s);
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.02f64.powi(3);
        assert!((volume(&s) - exact).abs() / exact < 0.01, "{}", volume(&s));
        let k = capsule_mesh(0.02, 0.1, 32, 16, [1.0; 4]);
        assert_outward(&k);
        let exact = std::f64::consts::PI * 0.02f64.powi(2) * 0.1 + 4.0 / 3.0 * std::f64::consts::PI * 0.02f64.powi(3);
        assert!((volume(&k) - exact).abs() / exact < 0.02, "{} vs {exact}", volume(&k));
        let (lo, hi) = k.bounds().unwrap();
        assert!((hi[2] - 0.07).abs() < 1e-6 && (lo[2] + 0.07).abs() < 1e-6);
    }

    #[test]
    fn hull_of_a_prism_has_five_faces_and_its_volume() {
        let pts = crate::scene::prism_hull([0.05, 0.05, 0.12]);
        let v: Vec<Vector3<f64>> = pts.iter().map(|p| Vector3::from(*p)).collect();
        let faces = convex_hull_faces(&v).unwrap();
        assert_eq!(faces.len(), 5);
        let m = hull_mesh(&pts, HullShading::Flat, HullUv::None, [1.0; 4]).unwrap();
        assert_eq!(m.triangle_count(), 2 + 3 * 2);
        assert_outward(&m);
        let exact = 0.5 * 0.05 * 0.05 * 0.12;
        assert!((volume(&m) - exact).abs() < 1e-5 * exact);
    }

    #[test]
    fn hull_of_the_apple_is_closed_and_smooth() {
        let pts = crate::scene::apple_hull([0.046, 0.046, 0.075]);
        let m = hull_mesh(&pts, HullShading::Smooth, HullUv::Spherical, [1.0; 4]).unwrap();
        assert_outward(&m);
        // Close to the volume of the spheroid of its extents (faceted and
        // flattened at the bottom: a bit less).
        let (lo, hi) = m.bounds().unwrap();
        let r = |k: usize| (hi[k] - lo[k]) as f64 / 2.0;
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r(0) * r(1) * r(2);
        let v = volume(&m);
        assert!(v < exact && v > 0.8 * exact, "{v} vs {exact}");
        assert!(m.vertices.iter().all(|v| v.uv[0] >= 0.0 && v.uv[0] <= 1.5));
    }

    #[test]
    fn degenerate_hulls_are_errors() {
        let flat = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]];
        assert!(hull_mesh(&flat, HullShading::Flat, HullUv::None, [1.0; 4]).is_err());
        assert!(hull_mesh(&flat[..3], HullShading::Flat, HullUv::None, [1.0; 4]).is_err());
        let nan = [[f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(hull_mesh(&nan, HullShading::Flat, HullUv::None, [1.0; 4]).is_err());
    }

    #[test]
    fn simplification_keeps_the_surface_within_its_error() {
        let s = sphere_mesh(0.05, 128, 64, false, [1.0; 4]);
        let (d, err) = simplify(&s, 0.0005);
        assert!(d.triangle_count() < s.triangle_count() / 4, "{} -> {}", s.triangle_count(), d.triangle_count());
        assert!(err <= 0.0005 + 1e-9, "{err}");
        // The retained vertices are the sphere's: on its surface.
        for v in &d.vertices {
            assert!((v3(v.position).norm() - 0.05).abs() < 1e-6);
        }
        // meshoptimizer's error is measured from vertices to the original
        // planes; on a curved surface the new triangles' interiors sag a
        // little more (measured here: 0.73 mm at worst for a 0.5 mm bound).
        let worst = d
            .indices
            .chunks_exact(3)
            .map(|t| {
                let c: Vector3<f64> = t.iter().map(|&i| v3(d.vertices[i as usize].position)).sum::<Vector3<f64>>() / 3.0;
                0.05 - c.norm()
            })
            .fold(0.0, f64::max);
        assert!(worst < 1.5 * 0.0005, "{worst}");
        assert_outward(&d);
        assert_eq!(simplify(&s, 0.0).0, s);
    }

    #[test]
    fn welding_and_crease_normals_keep_hard_edges_hard() {
        // A box as a triangle soup with per-face vertices.
        let b = box_mesh([1.0; 3], BoxUv::None, [1.0; 4]);
        let welded = weld(&b, false);
        assert_eq!(welded.vertices.len(), 8, "corners merged");
        let creased = crease_normals(&welded, 40.0);
        assert_eq!(creased.vertices.len(), 24, "90 deg edges stay sharp");
        assert_outward(&creased);
        for v in &creased.vertices {
            let n = v3(v.normal);
            assert!((n.abs().max() - 1.0).abs() < 1e-6, "axis normals: {n:?}");
        }
        // A finely tessellated sphere gets smooth normals.
        let s = crease_normals(&weld(&sphere_mesh(1.0, 32, 16, false, [1.0; 4]), false), 40.0);
        for v in &s.vertices {
            assert!(v3(v.normal).dot(&v3(v.position).normalize()) > 0.99);
        }
    }

    #[test]
    fn baked_texture_colours_the_vertices() {
        let tex = super::super::texture::TextureData { width: 2, height: 1, rgba: vec![255, 0, 0, 255, 0, 0, 255, 255] };
        let mut m = box_mesh([1.0; 3], BoxUv::PerFace, [1.0, 1.0, 1.0, 1.0]);
        m.vertices[0].uv = [0.25, 0.5];
        m.vertices[1].uv = [0.75, 0.5];
        m.vertices[2].uv = NO_UV;
        m.vertices[2].color = [0.5; 4];
        bake_texture(&mut m, &tex);
        assert_eq!(m.vertices[0].color, [1.0, 0.0, 0.0, 1.0]);
        assert_eq!(m.vertices[1].color, [0.0, 0.0, 1.0, 1.0]);
        assert_eq!(m.vertices[2].color, [0.5; 4]);
        assert!(m.vertices.iter().all(|v| v.uv == NO_UV));
    }

    #[test]
    fn floor_and_belt_top_cover_their_area_once() {
        let area = |m: &MeshData| -> f64 {
            m.indices
                .chunks_exact(3)
                .map(|t| {
                    let p = |i: u32| v3(m.vertices[i as usize].position);
                    (p(t[1]) - p(t[0])).cross(&(p(t[2]) - p(t[0]))).norm() / 2.0
                })
                .sum()
        };
        let floor = tiled_floor_mesh(1.0, 0.5, 0.0, |_, _| [1.0; 4], [0.0; 4]);
        assert!((area(&floor) - 4.0).abs() < 1e-6);
        let belt = belt_top_mesh(0.4, 2.0, 0.1, 0.006, [1.0; 4], [0.5; 4]);
        assert!((area(&belt) - 0.4 * 2.1).abs() < 1e-6, "one extra period for the scroll");
        let (lo, hi) = belt.bounds().unwrap();
        assert!((lo[1] + 1.1).abs() < 1e-6 && (hi[1] - 1.0).abs() < 1e-6);
        let open = without_faces_facing(&box_mesh([1.0; 3], BoxUv::None, [1.0; 4]), &Vector3::z());
        assert_eq!(open.triangle_count(), 10);
    }

    #[test]
    fn unreadable_obj_is_a_typed_error_naming_the_file() {
        let err = load_obj(Path::new("/nonexistent/mesh.obj"), &Vector3::repeat(1.0), [1.0; 4]).unwrap_err();
        assert!(matches!(&err, RenderError::Mesh { path, .. } if path.ends_with("mesh.obj")), "{err}");
        let dir = std::env::temp_dir().join(format!("beltgrasp-mesh-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let garbage = dir.join("garbage.obj");
        std::fs::write(&garbage, "v 0 0 0\nv 1 0 0\nf 1 2 7\n").unwrap();
        assert!(matches!(load_obj(&garbage, &Vector3::repeat(1.0), [1.0; 4]), Err(RenderError::Mesh { .. })));
        let good = dir.join("tri.obj");
        std::fs::write(&good, "mtllib missing.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        let parts = load_obj(&good, &Vector3::repeat(2.0), [0.5, 0.5, 0.5, 1.0]).unwrap();
        assert_eq!(parts.len(), 1);
        assert_eq!(parts[0].mesh.triangle_count(), 1);
        assert_eq!(parts[0].mesh.vertices[1].position, [2.0, 0.0, 0.0]);
        assert_eq!(parts[0].mesh.vertices[0].color, [0.5, 0.5, 0.5, 1.0]);
    }
}

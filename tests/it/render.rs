//! The OSMesa camera against geometric truth (pinhole projection, Bullet
//! ray hits, analytic silhouette areas), the cell as the camera sees it,
//! several renderers in one process, typed errors, and the `render` and
//! `bench render` commands. No GPU: Mesa's llvmpipe on the CPU.
use std::path::{Path, PathBuf};
use std::process::Command;

use beltgrasp::config::Config;
use beltgrasp::physics::{BodyHandle, BodyKind, ColliderRef, RigidBodyDesc, ShapeDesc, World};
use beltgrasp::render::{cell_scene, primitive_spec, reference_scene, RobotVisuals, SceneSpec};
use beltgrasp::render::{decode_seg_id, encode_seg_id};
use beltgrasp::render::{look_at, Camera, Intrinsics, GRASP_REGION_MAX_M, GRASP_REGION_MIN_M};
use beltgrasp::render::{ContextOptions, Frame, Lighting, RenderConfig, RenderError, Renderer};
use beltgrasp::robot::{Geometry, Panda, RobotModel};
use beltgrasp::scene::{Cell, ReferenceScene};
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

fn panda() -> Panda {
    Panda::load_default().expect("Panda assets missing: run tools/setup.sh")
}

/// The default camera (1280 x 960 D435i, default pose).
fn default_camera() -> Camera {
    RenderConfig::default().camera().unwrap()
}

fn renderer(camera: Camera) -> Renderer {
    let cfg = RenderConfig::default();
    Renderer::new(camera, cfg.lighting, cfg.background_rgb, &ContextOptions::default()).expect("OSMesa context (install libosmesa6)")
}

/// The conveyor cell with an episode of the embedded config's scene drawn by `seed`.
fn sampled_cell(panda: &Panda, seed: u64) -> Cell {
    let cfg = Config::embedded();
    let mut cell = Cell::new(panda, &cfg.physics).unwrap();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(seed);
    cell.reset(&cfg.scene.sample(&mut rng)).unwrap();
    cell
}

/// A renderer of `camera` holding `cell`'s scene.
fn cell_renderer(panda: &Panda, cell: &Cell, camera: Camera) -> Renderer {
    let visuals = RobotVisuals::load(&panda.model, 0.0005).unwrap();
    let mut r = renderer(camera);
    r.set_scene(&cell_scene(cell, &visuals).unwrap()).unwrap();
    r
}

fn static_body(world: &mut World, shape: ShapeDesc, pose: Isometry3<f64>) -> BodyHandle {
    let s = world.add_shape(&shape).unwrap();
    world.add_body(&RigidBodyDesc::new(s, BodyKind::Static, 0.0, pose)).unwrap()
}

/// Pixels showing `id`: count and centroid (u, v).
fn mask_stats(frame: &Frame, id: u32) -> (usize, Point2<f64>) {
    let (mut n, mut su, mut sv) = (0usize, 0.0, 0.0);
    for y in 0..frame.height {
        for x in 0..frame.width {
            if frame.seg[frame.index(x, y)] == id {
                n += 1;
                su += x as f64;
                sv += y as f64;
            }
        }
    }
    (n, Point2::new(su / n.max(1) as f64, sv / n.max(1) as f64))
}

/// The world point Bullet's ray through pixel (u, v) hits first.
fn ray_hit(world: &World, camera: &Camera, u: f64, v: f64) -> Option<Point3<f64>> {
    let far = camera.deproject_world(u, v, camera.far_m);
    world.ray_test(camera.position(), far).unwrap().map(|h| h.position)
}

#[test]
fn sphere_centre_renders_within_half_a_pixel_of_its_pinhole_projection_and_depth_matches_the_ray_hit() {
    let camera = default_camera();
    let mut r = renderer(camera);
    let mut frame = Frame::default();
    // Spheres of 2 cm over the belt area, on and off the optical axis.
    let centres = [Point3::new(0.5, 0.0, 0.15), Point3::new(0.35, -0.45, 0.12), Point3::new(0.68, 0.4, 0.2), Point3::new(0.1, 0.3, 0.6)];
    let mut worst_px: f64 = 0.0;
    let mut worst_depth: f64 = 0.0;
    for c in centres {
        let mut world = World::with_defaults().unwrap();
        let body = static_body(&mut world, ShapeDesc::Sphere { radius_m: 0.02 }, Isometry3::translation(c.x, c.y, c.z));
        let spec =
            SceneSpec { parts: vec![primitive_spec("sphere", &Geometry::Sphere { radius_m: 0.02 }, [0.8, 0.2, 0.2, 1.0], body).unwrap()] };
        r.set_scene(&spec).unwrap();
        r.render(&world, 0.0, &mut frame).unwrap();
        let id = encode_seg_id(ColliderRef::Body(body)).unwrap();
        let (n, centroid) = mask_stats(&frame, id);
        let (px, _) = camera.project_world(&c).unwrap();
        assert!(n > 500, "the sphere covers {n} px");
        let err = (centroid - px).norm();
        worst_px = worst_px.max(err);
        assert!(err < 0.5, "sphere at {c}: centroid {centroid} vs projection {px}: {err} px");
        // Depth at the pixel nearest the projection vs the ray hit there.
        let (u, v) = (px.x.round(), px.y.round());
        let depth = frame.depth_m[frame.index(u as u32, v as u32)] as f64;
        let hit = ray_hit(&world, &camera, u, v).expect("the ray hits the sphere");
        let hit_depth = camera.to_camera(&hit).z;
        let d_err = (depth - hit_depth).abs();
        worst_depth = worst_depth.max(d_err);
        assert!(d_err < 0.001, "depth {depth} vs ray hit {hit_depth} m");
        // And the deprojected pixel is the hit point.
        assert!((camera.deproject_world(u, v, depth) - hit).norm() < 0.001);
    }
    eprintln!("sphere centroid error <= {worst_px:.4} px, depth error <= {:.4} mm", worst_depth * 1e3);
}

/// Area of the convex hull of 2D points (shoelace on Andrew's hull).
fn convex_area(mut pts: Vec<Point2<f64>>) -> f64 {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    let mut hull: Vec<Point2<f64>> = Vec::new();
    for p in pts.iter() {
        while hull.len() >= 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(*p);
    }
    let lower = hull.len() + 1;
    for p in pts.iter().rev().skip(1) {
        while hull.len() >= lower && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(*p);
    }
    hull.pop();
    (0..hull.len())
        .map(|i| {
            let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        .abs()
        / 2.0
}

#[test]
fn box_segmentation_area_matches_its_analytic_projection() {
    // Face-on: the camera looks along +y at a box centred on its axis, so
    // only the front face shows: area = (fx w / Z) (fy h / Z).
    let k = Intrinsics::d435i_color_1280x960();
    let eye = Point3::new(0.0, -2.0, 0.5);
    let camera = Camera::new(k, look_at(&eye, &Point3::new(0.0, 0.0, 0.5)).unwrap(), 0.1, 6.0).unwrap();
    let mut r = renderer(camera);
    let mut frame = Frame::default();
    let size = [0.40, 0.30, 0.30];
    let mut world = World::with_defaults().unwrap();
    let body = static_body(&mut world, ShapeDesc::Box { half_extents_m: Vector3::from(size) / 2.0 }, Isometry3::translation(0.0, 0.0, 0.5));
    let geometry = Geometry::Box { size_m: Vector3::from(size) };
    r.set_scene(&SceneSpec { parts: vec![primitive_spec("box", &geometry, [0.2, 0.6, 0.3, 1.0], body).unwrap()] }).unwrap();
    r.render(&world, 0.0, &mut frame).unwrap();
    let (n, _) = mask_stats(&frame, encode_seg_id(ColliderRef::Body(body)).unwrap());
    let z = 2.0 - size[1] / 2.0;
    let analytic = (k.fx * size[0] / z) * (k.fy * size[2] / z);
    let rel = (n as f64 - analytic).abs() / analytic;
    eprintln!("face-on box: {n} px vs analytic {analytic:.1} px ({:.3} %)", rel * 100.0);
    assert!(rel < 0.02, "{n} px vs {analytic}");

    // Any pose: a convex body's silhouette is the convex hull of its
    // projected corners.
    let pose = Isometry3::from_parts(Translation3::new(0.12, 0.1, 0.55), UnitQuaternion::from_euler_angles(0.4, -0.3, 0.9));
    let mut world = World::with_defaults().unwrap();
    let body = static_body(&mut world, ShapeDesc::Box { half_extents_m: Vector3::from(size) / 2.0 }, pose);
    r.set_scene(&SceneSpec { parts: vec![primitive_spec("box", &geometry, [0.2, 0.6, 0.3, 1.0], body).unwrap()] }).unwrap();
    r.render(&world, 0.0, &mut frame).unwrap();
    let (n, _) = mask_stats(&frame, encode_seg_id(ColliderRef::Body(body)).unwrap());
    let mut corners = Vec::new();
    for sx in [-0.5, 0.5] {
        for sy in [-0.5, 0.5] {
            for sz in [-0.5, 0.5] {
                let p = pose * Point3::new(sx * size[0], sy * size[1], sz * size[2]);
                corners.push(camera.project_world(&p).unwrap().0);
            }
        }
    }
    let analytic = convex_area(corners);
    let rel = (n as f64 - analytic).abs() / analytic;
    eprintln!("rotated box: {n} px vs analytic {analytic:.1} px ({:.3} %)", rel * 100.0);
    assert!(rel < 0.02, "{n} px vs {analytic}");
}

#[test]
fn depth_of_the_cell_matches_bullet_ray_hits_across_the_image() {
    let panda = panda();
    let mut cell = sampled_cell(&panda, 4);
    for _ in 0..30 {
        cell.step().unwrap();
    }
    cell.world.forward_kinematics(cell.panda.spawned.handle).unwrap();
    let camera = default_camera();
    let mut r = cell_renderer(&panda, &cell, camera);
    let mut frame = Frame::default();
    r.render(&cell.world, cell.conveyor.travel_m(), &mut frame).unwrap();
    // Pixels on flat or primitive surfaces (table, belt, bins, the object):
    // depth and the collider under the pixel both agree with Bullet. The
    // Panda's visual meshes differ from its collision hulls, so its pixels
    // are only checked for naming the Panda.
    let (mut checked, mut worst) = (0, 0.0f64);
    for v in (10..950).step_by(47) {
        for u in (10..1270).step_by(53) {
            let i = frame.index(u, v);
            let (u, v) = (u as f64, v as f64);
            let Some(hit) = world_hit(&cell.world, &camera, u, v) else { continue };
            let seen = decode_seg_id(frame.seg[i]).unwrap();
            if hit.0.is_part_of(cell.panda.spawned.handle) || seen.is_some_and(|c| c.is_part_of(cell.panda.spawned.handle)) {
                continue;
            }
            // Edges: a pixel may see one side while its centre ray hits the other.
            let depth = frame.depth_m[i] as f64;
            let hit_depth = camera.to_camera(&hit.1).z;
            if seen != Some(hit.0) {
                continue;
            }
            worst = worst.max((depth - hit_depth).abs());
            checked += 1;
        }
    }
    eprintln!("{checked} pixels checked against ray hits, worst depth error {:.4} mm", worst * 1e3);
    assert!(checked > 300, "{checked}");
    assert!(worst < 0.001, "{worst} m");
}

fn world_hit(world: &World, camera: &Camera, u: f64, v: f64) -> Option<(ColliderRef, Point3<f64>)> {
    let far = camera.deproject_world(u, v, camera.far_m);
    world.ray_test(camera.position(), far).unwrap().map(|h| (h.collider, h.position))
}

#[test]
fn the_default_camera_sees_the_whole_grasping_region_and_the_panda() {
    let panda = panda();
    let cell = sampled_cell(&panda, 1);
    let visuals = RobotVisuals::load(&panda.model, 0.0005).unwrap();
    let camera = default_camera();
    let mut r = renderer(camera);
    let spec = cell_scene(&cell, &visuals).unwrap();
    r.set_scene(&spec).unwrap();
    let mut frame = Frame::default();
    r.render(&cell.world, 0.0, &mut frame).unwrap();
    let belt = encode_seg_id(ColliderRef::Body(cell.conveyor.surface)).unwrap();
    let (lo, hi) = (GRASP_REGION_MIN_M, GRASP_REGION_MAX_M);
    // Every corner of the region (belt top and 0.12 m above) is on the image
    // with a margin; the belt-top corners show the belt.
    for x in [lo[0] + 0.005, hi[0] - 0.005] {
        for y in [lo[1], hi[1]] {
            for z in [lo[2], hi[2]] {
                let (px, _) = camera.project_world(&Point3::new(x, y, z)).unwrap();
                assert!(px.x > 20.0 && px.y > 20.0 && px.x < 1260.0 && px.y < 940.0, "({x}, {y}, {z}) at {px}");
                if z == lo[2] {
                    assert_eq!(frame.seg[frame.index(px.x.round() as u32, px.y.round() as u32)], belt, "belt at ({x}, {y})");
                }
            }
        }
    }
    // Every Panda link is in view, none cut by the image border.
    let legend = spec.legend().unwrap();
    for e in legend.iter().filter(|e| e.role == "robot" && e.name != "panda_link0") {
        let (n, _) = mask_stats(&frame, e.id);
        assert!(n > 50, "{} shows {n} px", e.name);
    }
    let robot: Vec<u32> = legend.iter().filter(|e| e.role == "robot").map(|e| e.id).collect();
    for x in 0..frame.width {
        for y in [0, frame.height - 1] {
            assert!(!robot.contains(&frame.seg[frame.index(x, y)]), "the Panda touches the image border at ({x}, {y})");
        }
    }
    // The object is visible, in its colour.
    let obj = cell.object().unwrap();
    let (n, c) = mask_stats(&frame, encode_seg_id(ColliderRef::Body(obj.body)).unwrap());
    assert!(n > 300, "object shows {n} px");
    let i = frame.index(c.x as u32, c.y as u32);
    let rgb = &frame.rgb[3 * i..3 * i + 3];
    assert!(rgb[0] > rgb[1] + 40 && rgb[0] > rgb[2] + 40, "the can looks red: {rgb:?}");
}

#[test]
fn simplified_panda_silhouette_stays_within_a_pixel_of_the_full_meshes() {
    let panda = panda();
    let (world, scene) = ReferenceScene::new_world(&panda, &Default::default()).unwrap();
    let camera = default_camera();
    let mut r = renderer(camera);
    let mut masks = Vec::new();
    for error in [0.0, RenderConfig::default().robot_simplify_error_m] {
        let visuals = RobotVisuals::load(&panda.model, error).unwrap();
        r.set_scene(&SceneSpec { parts: visuals.draw_specs(&scene.panda.spawned) }).unwrap();
        let mut frame = Frame::default();
        r.render(&world, 0.0, &mut frame).unwrap();
        masks.push(frame.seg.iter().map(|&id| id != 0).collect::<Vec<bool>>());
        eprintln!("simplify error {error} m: {} triangles", visuals.triangles);
    }
    let (w, h) = (1280i64, 960i64);
    let (full, simple) = (&masks[0], &masks[1]);
    let at = |m: &Vec<bool>, x: i64, y: i64| x >= 0 && y >= 0 && x < w && y < h && m[(y * w + x) as usize];
    let (mut differ, mut far) = (0, 0);
    for y in 0..h {
        for x in 0..w {
            let s = at(simple, x, y);
            if s == at(full, x, y) {
                continue;
            }
            differ += 1;
            // Within a pixel: the full silhouette has a pixel of the same
            // value among the 8 neighbours.
            let near = (-1..=1).any(|dy| (-1..=1).any(|dx| at(full, x + dx, y + dy) == s));
            if !near {
                far += 1;
            }
        }
    }
    let area = full.iter().filter(|&&b| b).count();
    eprintln!("Panda silhouette: {area} px, {differ} differ, {far} more than a pixel away");
    assert_eq!(far, 0);
    assert!((differ as f64) < 0.02 * area as f64);
}

#[test]
fn belt_cleats_move_with_the_travel_and_repeat_every_period() {
    let panda = panda();
    let cfg = Config::embedded();
    let mut cell = Cell::new(&panda, &cfg.physics).unwrap();
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(2);
    let mut episode = cfg.scene.sample(&mut rng);
    episode.speed_mps = 0.05;
    cell.reset(&episode).unwrap();
    cell.remove_object().unwrap();
    let visuals = RobotVisuals::load(&panda.model, 0.0005).unwrap();
    let camera = Camera::new(Intrinsics::from_vertical_fov(320, 240, 42.0).unwrap(), default_camera().world_from_camera, 0.1, 6.0).unwrap();
    let mut r = renderer(camera);
    r.set_scene(&cell_scene(&cell, &visuals).unwrap()).unwrap();
    let belt = encode_seg_id(ColliderRef::Body(cell.conveyor.surface)).unwrap();
    let mut shot = |cell: &Cell| {
        let mut f = Frame::default();
        r.render(&cell.world, cell.conveyor.travel_m(), &mut f).unwrap();
        f
    };
    let a = shot(&cell);
    // 0.05 m/s for 192 steps of 1/240 s: 4 cm of travel.
    for _ in 0..192 {
        cell.step().unwrap();
    }
    let b = shot(&cell);
    // 480 steps in all: one period (10 cm).
    for _ in 192..480 {
        cell.step().unwrap();
    }
    assert!((cell.conveyor.travel_m() - beltgrasp::render::BELT_PERIOD_M).abs() < 1e-9);
    let c = shot(&cell);
    let belt_px = |f: &Frame, g: &Frame| -> (usize, usize) {
        let mut same_seg = 0;
        let mut differ = 0;
        for i in 0..f.seg.len() {
            if f.seg[i] == belt && g.seg[i] == belt {
                same_seg += 1;
                differ += (0..3).any(|k| f.rgb[3 * i + k].abs_diff(g.rgb[3 * i + k]) > 2) as usize;
            }
        }
        (same_seg, differ)
    };
    let (n, moved) = belt_px(&a, &b);
    assert!(n > 10_000, "{n} belt pixels");
    assert!(moved > 300, "after 4 cm the cleats are elsewhere: {moved} of {n} belt pixels changed");
    let (n, repeated) = belt_px(&a, &c);
    assert!(repeated < n / 500, "one period later the belt looks the same: {repeated} of {n} changed");
    assert_eq!(a.seg.iter().filter(|&&s| s == belt).count(), c.seg.iter().filter(|&&s| s == belt).count(), "the belt run stays put");
}

#[test]
fn lighting_parameters_change_the_image() {
    let camera = Camera::new(Intrinsics::from_vertical_fov(160, 120, 42.0).unwrap(), default_camera().world_from_camera, 0.1, 6.0).unwrap();
    let mut world = World::with_defaults().unwrap();
    let body =
        static_body(&mut world, ShapeDesc::Box { half_extents_m: Vector3::new(0.3, 0.6, 0.05) }, Isometry3::translation(0.5, 0.0, 0.05));
    let spec = SceneSpec {
        parts: vec![primitive_spec("box", &Geometry::Box { size_m: Vector3::new(0.6, 1.2, 0.1) }, [0.6, 0.6, 0.6, 1.0], body).unwrap()],
    };
    let mean = |lighting: Lighting| {
        let mut r = Renderer::new(camera, lighting, [0.0; 3], &ContextOptions::default()).unwrap();
        r.set_scene(&spec).unwrap();
        let mut f = Frame::default();
        r.render(&world, 0.0, &mut f).unwrap();
        f.rgb.iter().map(|&v| v as f64).sum::<f64>() / f.rgb.len() as f64
    };
    let base = Lighting::default();
    let mut bright = base.clone();
    bright.lights[0].intensity *= 1.5;
    let (m0, m1) = (mean(base.clone()), mean(bright));
    assert!(m1 > m0 * 1.1, "{m1} vs {m0}");
    let three = Lighting { lights: vec![base.lights[0]; 3], ..Lighting::default() };
    assert!(matches!(Renderer::new(camera, three, [0.0; 3], &ContextOptions::default()), Err(RenderError::Invalid { .. })));
}

/// One frame of the reference scene at 320 x 240 (what a worker renders).
fn reference_frame(panda: &Panda, visuals: &RobotVisuals) -> Frame {
    let (world, scene) = ReferenceScene::new_world(panda, &Default::default()).unwrap();
    let camera = Camera::new(Intrinsics::from_vertical_fov(320, 240, 42.0).unwrap(), default_camera().world_from_camera, 0.1, 6.0).unwrap();
    let mut r = renderer(camera);
    r.set_scene(&reference_scene(&scene, visuals).unwrap()).unwrap();
    let mut f = Frame::default();
    for _ in 0..3 {
        r.render(&world, 0.0, &mut f).unwrap();
    }
    f
}

#[test]
fn renderers_in_two_threads_and_two_in_one_thread_give_the_same_frames() {
    let panda = panda();
    let visuals = RobotVisuals::load(&panda.model, 0.0005).unwrap();
    let single = reference_frame(&panda, &visuals);
    assert!(single.seg.iter().any(|&id| id != 0));
    let frames: Vec<Frame> = std::thread::scope(|s| {
        let hs: Vec<_> = (0..2).map(|_| s.spawn(|| reference_frame(&panda, &visuals))).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for f in &frames {
        assert_eq!(f, &single);
    }
    // Two contexts alive in one thread, used in turn: each call makes its own current.
    let (world, scene) = ReferenceScene::new_world(&panda, &Default::default()).unwrap();
    let small = Camera::new(Intrinsics::from_vertical_fov(320, 240, 42.0).unwrap(), default_camera().world_from_camera, 0.1, 6.0).unwrap();
    let mut a = renderer(small);
    let mut b = renderer(small);
    let spec = reference_scene(&scene, &visuals).unwrap();
    a.set_scene(&spec).unwrap();
    b.set_scene(&SceneSpec::default()).unwrap();
    let (mut fa, mut fb) = (Frame::default(), Frame::default());
    for _ in 0..2 {
        a.render(&world, 0.0, &mut fa).unwrap();
        b.render(&world, 0.0, &mut fb).unwrap();
    }
    assert_eq!(fa, single);
    assert!(fb.seg.iter().all(|&id| id == 0), "b draws its own empty scene");
    // A part without triangles draws nothing and is no error.
    let mut empty = spec.parts[0].clone();
    empty.mesh = std::sync::Arc::new(Default::default());
    b.set_scene(&SceneSpec { parts: vec![empty] }).unwrap();
    b.render(&world, 0.0, &mut fb).unwrap();
    assert!(fb.seg.iter().all(|&id| id == 0));
    drop(a);
    b.render(&world, 0.0, &mut fb).unwrap();
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("beltgrasp-render-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn unreadable_mesh_texture_or_library_are_typed_errors() {
    let dir = temp_dir("assets");
    std::fs::write(dir.join("broken.obj"), "v 0 0 0\nv 1 0 0\nf 1 2 9\n").unwrap();
    std::fs::write(
        dir.join("textured.obj"),
        "mtllib textured.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nusemtl m\nf 1/1 2/2 3/3\n",
    )
    .unwrap();
    std::fs::write(dir.join("textured.mtl"), "newmtl m\nKd 1 1 1\nmap_Kd missing.png\n").unwrap();
    let urdf = |mesh: &str| {
        format!(r#"<robot name="r"><link name="a"><visual><geometry><mesh filename="{mesh}"/></geometry></visual></link></robot>"#)
    };
    let path = dir.join("r.urdf");
    let model = RobotModel::from_str(&path, &urdf("broken.obj")).unwrap();
    match RobotVisuals::load(&model, 0.0) {
        Err(RenderError::Mesh { path, .. }) => assert!(path.ends_with("broken.obj")),
        other => panic!("expected a mesh error, got {other:?}"),
    }
    let model = RobotModel::from_str(&path, &urdf("textured.obj")).unwrap();
    match RobotVisuals::load(&model, 0.0) {
        Err(e @ RenderError::Texture { .. }) => assert!(e.to_string().contains("missing.png"), "{e}"),
        other => panic!("expected a texture error, got {other:?}"),
    }
    let missing = ContextOptions { library: Some(PathBuf::from("/nonexistent/libOSMesa.so.8")) };
    let cfg = RenderConfig::default();
    match Renderer::new(default_camera(), cfg.lighting, cfg.background_rgb, &missing) {
        Err(e @ RenderError::Context { .. }) => assert!(e.to_string().contains("libOSMesa"), "{e}"),
        other => panic!("expected a context error, got {other:?}"),
    }
}

fn beltgrasp(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_beltgrasp")).args(args).output().expect("run beltgrasp");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn png_info(path: &Path) -> (u32, u32, image::ColorType) {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    (img.width(), img.height(), img.color())
}

#[test]
fn render_command_writes_rgb_depth_segmentation_and_camera_files() {
    let dir = temp_dir("cli");
    let out = dir.join("frame");
    let cfg = dir.join("small.toml");
    std::fs::write(&cfg, "[render]\nwidth_px = 320\nheight_px = 240\n[scene]\nobjects = [\"carton\"]\n").unwrap();
    let (code, stdout, err) =
        beltgrasp(&["--config", cfg.to_str().unwrap(), "--seed", "5", "render", "--out", out.to_str().unwrap(), "--noise"]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("320 x 240"), "{stdout}");
    assert_eq!(png_info(&out.join("rgb.png")), (320, 240, image::ColorType::Rgb8));
    assert_eq!(png_info(&out.join("depth.png")), (320, 240, image::ColorType::L16));
    assert_eq!(png_info(&out.join("seg.png")), (320, 240, image::ColorType::Rgb8));
    let cam: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("camera.json")).unwrap()).unwrap();
    assert_eq!(cam["width_px"], 320);
    assert!((cam["vertical_fov_deg"].as_f64().unwrap() - 42.0).abs() < 1e-9);
    assert!(cam["fx"].as_f64().unwrap() > 0.0 && cam["near_m"].as_f64().unwrap() > 0.0);
    assert_eq!(cam["world_from_camera"]["translation_m"].as_array().unwrap().len(), 3);
    let seg: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("seg.json")).unwrap()).unwrap();
    let legend = seg["legend"].as_array().unwrap();
    assert!(legend.iter().any(|e| e["name"] == "carton" && e["role"] == "object"), "{seg}");
    assert!(legend.iter().any(|e| e["name"] == "panda_hand"));
    // Depth in millimetres: the belt top at 1.5-2.5 m from the camera.
    let depth = image::open(out.join("depth.png")).unwrap().into_luma16();
    let mid = depth.get_pixel(160, 150)[0];
    assert!((1200..3000).contains(&mid), "{mid} mm");
    assert!(out.join("config.toml").is_file() && out.join("scene.json").is_file());
    // No temporary folder is left behind, and a second run replaces the files.
    let (code, _, err) = beltgrasp(&["--config", cfg.to_str().unwrap(), "render", "--out", out.to_str().unwrap(), "--scene", "reference"]);
    assert_eq!(code, 0, "{err}");
    let leftovers: Vec<_> =
        std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).filter(|e| e.file_name().to_string_lossy().contains(".tmp-")).collect();
    assert!(leftovers.is_empty());
}

#[test]
fn render_command_rejects_bad_settings_with_one_line() {
    let dir = temp_dir("bad");
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "[render]\nvertical_fov_deg = 200.0\n").unwrap();
    let (code, _, err) = beltgrasp(&["--config", cfg.to_str().unwrap(), "render", "--out", dir.join("x").to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("bad.toml") && err.contains("render.vertical_fov_deg"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn bench_render_prints_one_json_line_with_its_figures() {
    let (code, out, err) = beltgrasp(&["bench", "render", "--json", "--frames", "3", "--warmup", "1"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["bench"], "render");
    assert_eq!((v["width"].as_u64(), v["height"].as_u64()), (Some(1280), Some(960)));
    assert!(v["ms_per_frame"].as_f64().unwrap() > 0.0);
    assert!(v["triangles"].as_u64().unwrap() > 1000);
    assert!(v["lp_num_threads"].as_u64().unwrap() >= 1);
}

#[test]
fn a_region_render_gives_the_whole_renders_pixels_inside_and_keeps_the_rest() {
    let panda = panda();
    let mut cell = sampled_cell(&panda, 4);
    cell.world.forward_kinematics(cell.panda.spawned.handle).unwrap();
    let mut r = cell_renderer(&panda, &cell, default_camera());
    let mut whole = Frame::default();
    r.render(&cell.world, cell.conveyor.travel_m(), &mut whole).unwrap();
    // A frame of the right size holding something else everywhere.
    let mut part =
        Frame { rgb: vec![7; whole.rgb.len()], depth_m: vec![-1.0; whole.depth_m.len()], seg: vec![99; whole.seg.len()], ..whole.clone() };
    let rect = beltgrasp::render::PixelRect { x0: 500, y0: 300, x1: 700, y1: 420 };
    r.render_region(&cell.world, cell.conveyor.travel_m(), &mut part, rect).unwrap();
    let mut inside = 0;
    for v in 0..whole.height {
        for u in 0..whole.width {
            let i = whole.index(u, v);
            if (rect.x0..rect.x1).contains(&(u as usize)) && (rect.y0..rect.y1).contains(&(v as usize)) {
                inside += 1;
                assert_eq!(
                    (part.depth_m[i], part.seg[i], &part.rgb[3 * i..3 * i + 3]),
                    (whole.depth_m[i], whole.seg[i], &whole.rgb[3 * i..3 * i + 3]),
                    "({u}, {v})"
                );
            } else {
                assert_eq!((part.depth_m[i], part.seg[i], part.rgb[3 * i]), (-1.0, 99, 7), "({u}, {v}) outside");
            }
        }
    }
    assert_eq!(inside, 200 * 120);
    // The next whole render clears everything again.
    r.render(&cell.world, cell.conveyor.travel_m(), &mut part).unwrap();
    assert_eq!(part.depth_m, whole.depth_m);
}

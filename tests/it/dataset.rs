//! The dataset module end to end on synthetic sources drawn here (rotated
//! rectangles and discs with known ids on a plain background, not the
//! renderer): labels, augmentation, split and export into a temp folder, then
//! the tree, the label files, the leak-free split, the label geometry of
//! augmented copies against the shapes' exact mapped outlines, reproducibility,
//! and the no-clobber and clean-failure rules.
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use beltgrasp::dataset::{
    augment, build_dataset, label_image, split_counts, BuildOptions, DatasetConfig, DatasetError, Instance, SourceImage, Split,
};
use beltgrasp::dataset::{clip_to_box, convex_hull, min_area_rect, OrientedRect, PixelAffine, PixelPoint};
use beltgrasp::dataset::{read_tree, LabelFormat};
use beltgrasp::scene::ObjectKind;
use beltgrasp::scene::DETECTOR_LABELS;
use image::{Rgb, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const WIDTH_PX: u32 = 320;
const HEIGHT_PX: u32 = 240;

/// Draws one source at any size (paper-sized runs use 1280 x 960).
fn synthetic_source_sized(index: usize, rng: &mut ChaCha8Rng, scale: f64) -> SourceImage {
    let small = synthetic_source(index, rng);
    let (w, h) = ((WIDTH_PX as f64 * scale) as u32, (HEIGHT_PX as f64 * scale) as u32);
    let rgb = image::imageops::resize(&small.source.rgb, w, h, image::imageops::FilterType::Nearest);
    let seg_ids = (0..w * h)
        .map(|i| {
            let (x, y) = (((i % w) as f64 / scale) as u32, ((i / w) as f64 / scale) as u32);
            small.source.seg_ids[(y.min(HEIGHT_PX - 1) * WIDTH_PX + x.min(WIDTH_PX - 1)) as usize]
        })
        .collect::<Vec<u32>>();
    let mut instances = small.source.instances;
    for inst in &mut instances {
        inst.total_pixels_unoccluded = Some(seg_ids.iter().filter(|&&id| id == inst.id).count() as u32);
    }
    SourceImage { rgb, seg_ids, instances }
}

/// A drawn shape with its exact geometry, image frame, pixels.
#[derive(Debug, Clone)]
enum Shape {
    Rect(OrientedRect),
    Disc { center_px: PixelPoint, radius_px: f64 },
}

impl Shape {
    fn contains(&self, p: &PixelPoint) -> bool {
        match self {
            Shape::Rect(r) => r.contains(p),
            Shape::Disc { center_px, radius_px } => (p - center_px).norm() <= *radius_px,
        }
    }

    /// Points on the exact outline (corners, or 720 points of the circle).
    fn outline(&self) -> Vec<PixelPoint> {
        match self {
            Shape::Rect(r) => r.corners_px().to_vec(),
            Shape::Disc { center_px, radius_px } => (0..720)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::PI / 360.0;
                    center_px + nalgebra::Vector2::new(a.cos(), a.sin()) * *radius_px
                })
                .collect(),
        }
    }
}

struct Synthetic {
    source: SourceImage,
    shapes: BTreeMap<u32, Shape>,
}

/// A source with 1-3 shapes; later shapes occlude earlier ones. Kinds cycle
/// through all five so every detector label appears.
fn synthetic_source(index: usize, rng: &mut ChaCha8Rng) -> Synthetic {
    let background = Rgb([90 + (index % 5) as u8 * 10, 95, 100]);
    let mut rgb = RgbImage::from_fn(WIDTH_PX, HEIGHT_PX, |x, y| {
        let shade = ((x + 2 * y) % 16) as u8;
        Rgb([background[0] + shade, background[1] + shade, background[2]])
    });
    let mut seg_ids = vec![0u32; (WIDTH_PX * HEIGHT_PX) as usize];
    let mut instances = Vec::new();
    let mut shapes = BTreeMap::new();
    let count = 1 + index % 3;
    for k in 0..count {
        let id = 10 * (index as u32 + 1) + k as u32 + 1;
        let kind = ObjectKind::ALL[(index + k) % 5];
        let center = PixelPoint::new(rng.random_range(60.0..260.0), rng.random_range(50.0..190.0));
        let shape = match kind {
            ObjectKind::Apple | ObjectKind::Can => Shape::Disc { center_px: center, radius_px: rng.random_range(16.0..30.0) },
            _ => Shape::Rect(OrientedRect::new(
                center,
                rng.random_range(40.0..80.0),
                rng.random_range(20.0..40.0),
                rng.random_range(0.0..3.1),
            )),
        };
        let color = Rgb([(140 + 40 * k) as u8, (110 - 20 * (index % 4)) as u8, 70]);
        let mut total = 0u32;
        for row in 0..HEIGHT_PX {
            for col in 0..WIDTH_PX {
                if shape.contains(&PixelPoint::new(col as f64 + 0.5, row as f64 + 0.5)) {
                    total += 1;
                    seg_ids[(row * WIDTH_PX + col) as usize] = id;
                    rgb.put_pixel(col, row, color);
                }
            }
        }
        instances.push(Instance { id, kind, total_pixels_unoccluded: Some(total) });
        shapes.insert(id, shape);
    }
    if index % 4 == 3 {
        // a 6 x 6 px speck in a corner: below min_visible_pixels (64), dropped and reported
        let id = 10 * (index as u32 + 1) + 9;
        for row in 4..10 {
            for col in 4..10 {
                seg_ids[(row * WIDTH_PX + col) as usize] = id;
                rgb.put_pixel(col, row, Rgb([20, 20, 20]));
            }
        }
        instances.push(Instance { id, kind: ObjectKind::Prism, total_pixels_unoccluded: Some(36) });
    }
    Synthetic { source: SourceImage { rgb, seg_ids, instances }, shapes }
}

fn synthetic_sources(n: usize, seed: u64) -> Vec<Synthetic> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n).map(|i| synthetic_source(i, &mut rng)).collect()
}

/// A dataset of `n_sources` synthetic sources built at `out` (the fuzzed
/// label reader's seed tree).
pub(crate) fn synthetic_dataset(n_sources: usize, seed: u64, out: &Path) -> beltgrasp::dataset::DatasetReport {
    let sources = synthetic_sources(n_sources, seed).into_iter().map(|s| s.source);
    build_dataset(sources, &DatasetConfig::default(), &BuildOptions::default(), &mut ChaCha8Rng::seed_from_u64(seed), out).unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("dataset-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn files(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect()
}

fn numbers(line: &str) -> Vec<f64> {
    line.split(' ').skip(1).map(|v| v.parse().unwrap()).collect()
}

#[test]
fn synthetic_export_has_the_ultralytics_tree_valid_labels_and_a_leak_free_split() {
    let n_sources = 12;
    let out = scratch("export").join("synthetic");
    let cfg = DatasetConfig::default();
    let opts = BuildOptions { preview_images: 6, seed: Some(5), command: Some("test".into()), ..BuildOptions::default() };
    let sources = synthetic_sources(n_sources, 1).into_iter().map(|s| s.source);
    let report = build_dataset(sources, &cfg, &opts, &mut ChaCha8Rng::seed_from_u64(5), &out).unwrap();

    // the tree
    let top = files(&out);
    for name in ["data.yaml", "images", "labels", "detect", "README.md", "report.json", "manifest.jsonl", "dataset_config.toml", "preview"]
    {
        assert!(top.contains(name), "{name} missing from {top:?}");
    }
    assert!(!top.contains("staging"));
    let siblings = files(out.parent().unwrap());
    assert_eq!(siblings, BTreeSet::from(["synthetic".to_string()]), "no temporary folder left");
    assert_eq!(files(&out.join("preview")).len(), 6);
    let yaml = std::fs::read_to_string(out.join("data.yaml")).unwrap();
    assert!(yaml.contains(&format!("path: '{}'", out.display())));
    assert!(yaml.contains("names:\n  0: apple\n  1: cuboid\n  2: cylinder\n  3: soda_can_top\n  4: triangular_prism\n"));
    assert!(std::fs::read_to_string(out.join("detect/data.yaml")).unwrap().contains(&format!("path: '{}'", out.join("detect").display())));
    let saved =
        DatasetConfig::from_toml("dataset_config.toml", &std::fs::read_to_string(out.join("dataset_config.toml")).unwrap()).unwrap();
    assert_eq!(saved, cfg, "the resolved config is saved");

    // the split: by source, 12 -> 6 / 2 (2.4 rounds down) / 4, 3 images each
    let expected = split_counts(n_sources, &cfg.split);
    assert_eq!(expected, [6, 2, 4]);
    let mut split_of_source: BTreeMap<String, BTreeSet<&str>> = BTreeMap::new();
    let mut total_lines = 0usize;
    let mut class_counts = [0usize; 5];
    for split in Split::ALL {
        let images = files(&out.join("images").join(split.dir_name()));
        let labels = files(&out.join("labels").join(split.dir_name()));
        assert_eq!(images.len(), 3 * expected[split.index()], "{split:?}");
        assert_eq!(report.images.get(split), images.len());
        for image in &images {
            let stem = image.strip_suffix(".png").unwrap();
            assert!(labels.contains(&format!("{stem}.txt")), "label of {image}");
            split_of_source.entry(stem[..8].to_string()).or_default().insert(split.dir_name());
            // the detect tree holds the same image (a hard link or a copy)
            let detect_image = out.join("detect/images").join(split.dir_name()).join(image);
            assert_eq!(
                std::fs::read(&detect_image).unwrap(),
                std::fs::read(out.join("images").join(split.dir_name()).join(image)).unwrap()
            );
            let decoded = image::open(out.join("images").join(split.dir_name()).join(image)).unwrap();
            let (w, h) = (decoded.width(), decoded.height());
            assert!((w, h) == (WIDTH_PX, HEIGHT_PX) || (w, h) == (HEIGHT_PX, WIDTH_PX), "{image}: {w} x {h}");

            let obb = std::fs::read_to_string(out.join("labels").join(split.dir_name()).join(format!("{stem}.txt"))).unwrap();
            let detect = std::fs::read_to_string(out.join("detect/labels").join(split.dir_name()).join(format!("{stem}.txt"))).unwrap();
            assert_eq!(obb.lines().count(), detect.lines().count(), "{stem}: one detect line per OBB line");
            for (o, d) in obb.lines().zip(detect.lines()) {
                let class: usize = o.split(' ').next().unwrap().parse().unwrap();
                assert!(class < 5);
                class_counts[class] += 1;
                assert_eq!(d.split(' ').next().unwrap(), class.to_string());
                let corners = numbers(o);
                assert_eq!(corners.len(), 8, "{o}");
                assert!(corners.iter().all(|v| (0.0..=1.0).contains(v)), "{o}");
                // clockwise on screen (positive shoelace area in pixels)
                let poly: Vec<PixelPoint> = corners.chunks(2).map(|c| PixelPoint::new(c[0] * w as f64, c[1] * h as f64)).collect();
                assert!(beltgrasp::dataset::signed_area_px2(&poly) > 0.0, "{o}");
                let b = numbers(d);
                assert_eq!(b.len(), 4, "{d}");
                assert!(b[2] > 0.0 && b[3] > 0.0 && b[0] - b[2] / 2.0 >= -1e-6 && b[0] + b[2] / 2.0 <= 1.0 + 1e-6, "{d}");
                assert!(b[1] - b[3] / 2.0 >= -1e-6 && b[1] + b[3] / 2.0 <= 1.0 + 1e-6, "{d}");
                total_lines += 1;
            }
        }
    }
    assert_eq!(split_of_source.len(), n_sources);
    for (source, splits) in &split_of_source {
        assert_eq!(splits.len(), 1, "{source} is in {splits:?}: the split leaks");
    }
    assert_eq!(total_lines, report.instances.total());
    // Both trees read back (what train-detector checks before Ultralytics) with the report's counts.
    for (yaml, format) in [("data.yaml", LabelFormat::Obb), ("detect/data.yaml", LabelFormat::Detect)] {
        let back = read_tree(&out.join(yaml), format, DETECTOR_LABELS.len()).unwrap();
        assert_eq!((back.images, back.instances, back.background_images), (report.images, report.instances, report.background_images));
        assert_eq!(back.per_class, class_counts.to_vec(), "{yaml}");
    }
    for (k, class) in report.classes.iter().enumerate() {
        assert_eq!(class.label, DETECTOR_LABELS[k]);
        assert_eq!(class.instances.total(), class_counts[k]);
        assert!(class_counts[k] > 0, "{} never labelled", class.label);
    }
    let readme = std::fs::read_to_string(out.join("README.md")).unwrap();
    assert!(readme.contains("leak-free") && readme.contains("Seed: 5.") && readme.contains("| images | 18 | 6 | 12 | 36 |"), "{readme}");
    // sources 3, 7 and 11 have a speck: dropped in each of their 3 images, and said why
    assert_eq!(report.dropped.get("too_few_pixels"), Some(&9), "{:?}", report.dropped);
    let manifest = std::fs::read_to_string(out.join("manifest.jsonl")).unwrap();
    assert_eq!(manifest.matches("\"reason\":\"too_few_pixels\"").count(), 9);
    assert_eq!(manifest.lines().count(), 3 * n_sources);

    // the same seed makes the same dataset; an existing one is not clobbered
    let again = scratch("export-again").join("synthetic");
    let sources = synthetic_sources(n_sources, 1).into_iter().map(|s| s.source);
    let report2 = build_dataset(sources, &cfg, &opts, &mut ChaCha8Rng::seed_from_u64(5), &again).unwrap();
    assert_eq!(std::fs::read_to_string(again.join("manifest.jsonl")).unwrap(), manifest);
    assert_eq!((report2.instances, report2.dropped.clone()), (report.instances, report.dropped.clone()));
    let sources = synthetic_sources(2, 1).into_iter().map(|s| s.source);
    let err = build_dataset(sources, &cfg, &BuildOptions::default(), &mut ChaCha8Rng::seed_from_u64(5), &again).unwrap_err();
    assert!(matches!(err, DatasetError::AlreadyExists { .. }), "{err}");
    let sources = synthetic_sources(2, 1).into_iter().map(|s| s.source);
    let replace = BuildOptions { overwrite: true, ..BuildOptions::default() };
    let small = build_dataset(sources, &cfg, &replace, &mut ChaCha8Rng::seed_from_u64(5), &again).unwrap();
    assert_eq!(small.images.total(), 6);
    assert_eq!(files(again.parent().unwrap()), BTreeSet::from(["synthetic".to_string()]));
}

#[test]
fn a_bad_source_fails_with_its_index_and_leaves_nothing() {
    let dir = scratch("bad");
    let out = dir.join("broken");
    let mut sources: Vec<SourceImage> = synthetic_sources(3, 2).into_iter().map(|s| s.source).collect();
    sources[2].seg_ids.pop();
    let err =
        build_dataset(sources, &DatasetConfig::default(), &BuildOptions::default(), &mut ChaCha8Rng::seed_from_u64(1), &out).unwrap_err();
    assert!(matches!(err, DatasetError::Source { index: 2, .. }), "{err}");
    assert!(err.to_string().starts_with("source image 2: seg_ids has 76799 entries"), "{err}");
    assert!(files(&dir).is_empty(), "left behind: {:?}", files(&dir));
    let err = build_dataset(Vec::new(), &DatasetConfig::default(), &BuildOptions::default(), &mut ChaCha8Rng::seed_from_u64(1), &out)
        .unwrap_err();
    assert!(matches!(err, DatasetError::NoSources));
    assert!(files(&dir).is_empty());
}

/// Pixel-centre rasterisation of an oriented box in a w x h image.
fn box_pixels(rect: &OrientedRect, w: u32, h: u32) -> BTreeSet<usize> {
    (0..w * h).filter(|i| rect.contains(&PixelPoint::new((i % w) as f64 + 0.5, (i / w) as f64 + 0.5))).map(|i| i as usize).collect()
}

fn iou(a: &BTreeSet<usize>, b: &BTreeSet<usize>) -> f64 {
    a.intersection(b).count() as f64 / a.union(b).count() as f64
}

/// The box an augmented copy should have: the shape's exact outline mapped,
/// clipped to the image, minimum-area rectangle.
fn ideal_box(shape: &Shape, map: &PixelAffine, w: u32, h: u32) -> Option<OrientedRect> {
    let mapped: Vec<PixelPoint> = shape.outline().iter().map(|p| map.apply(p)).collect();
    min_area_rect(&clip_to_box(&convex_hull(&mapped), 0.0, 0.0, w as f64, h as f64))
}

#[test]
fn augmented_labels_stay_on_their_objects() {
    let cfg = DatasetConfig::default();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let (mut checked, mut min_ideal_iou, mut min_cover, mut min_mask_iou_rect, mut min_mask_iou_disc) = (0, 1.0f64, 1.0f64, 1.0f64, 1.0f64);
    for synthetic in synthetic_sources(16, 3) {
        let source = &synthetic.source;
        let labels = label_image(&source.seg_ids, WIDTH_PX, HEIGHT_PX, &source.instances, &cfg.labels);
        for _ in 0..4 {
            let copy = augment(source, &labels, &cfg.labels, &cfg.augment, &mut rng);
            let (w, h) = (copy.rgb.width(), copy.rgb.height());
            for label in &copy.labels.kept {
                let shape = &synthetic.shapes[&label.instance_id];
                let mask: BTreeSet<usize> =
                    copy.seg_ids.iter().enumerate().filter(|(_, id)| **id == label.instance_id).map(|(i, _)| i).collect();
                let boxed = box_pixels(&label.obb, w, h);
                // the label covers the instance's pixels in the copy
                let cover = mask.intersection(&boxed).count() as f64 / mask.len() as f64;
                // and matches the box of the shape's exact mapped outline
                let ideal = ideal_box(shape, &copy.output_from_source, w, h).unwrap();
                let ideal_iou = iou(&boxed, &box_pixels(&ideal, w, h));
                let mask_iou = iou(&boxed, &mask);
                assert!(cover >= 0.98, "instance {}: box covers {cover:.3} of its mask; params {:?}", label.instance_id, copy.params);
                let unoccluded = source.instances.iter().find(|i| i.id == label.instance_id).and_then(|i| i.total_pixels_unoccluded)
                    == Some(labels.kept.iter().find(|l| l.instance_id == label.instance_id).map_or(0, |l| l.visible_pixels));
                match shape {
                    _ if !unoccluded => {} // the exact outline is not what is visible
                    Shape::Rect(_) => assert!(
                        ideal_iou > 0.9,
                        "instance {}: IoU with the exact box {ideal_iou:.3}; params {:?}",
                        label.instance_id,
                        copy.params
                    ),
                    // a disc's box has no defined angle (any square fits a circle): compare centre and area
                    Shape::Disc { .. } => {
                        let moved = (label.obb.center_px - ideal.center_px).norm();
                        let area_ratio = label.obb.area_px2() / ideal.area_px2();
                        assert!(
                            moved < 1.0 && (area_ratio - 1.0).abs() < 0.08,
                            "instance {}: centre off by {moved:.2} px, area ratio {area_ratio:.3}",
                            label.instance_id
                        );
                    }
                }
                if unoccluded {
                    match shape {
                        Shape::Rect(_) => min_mask_iou_rect = min_mask_iou_rect.min(mask_iou),
                        Shape::Disc { .. } => min_mask_iou_disc = min_mask_iou_disc.min(mask_iou),
                    }
                }
                if unoccluded && matches!(shape, Shape::Rect(_)) {
                    min_ideal_iou = min_ideal_iou.min(ideal_iou);
                }
                min_cover = min_cover.min(cover);
                checked += 1;
            }
        }
    }
    // IoU of a box with the mask it covers is bounded by the shape: a disc (or
    // the ellipse a shear makes of it) fills pi/4 = 0.785 of its box, less the
    // pixel rounding; a rectangle's parallelogram after shear fills more.
    eprintln!(
        "checked {checked} augmented labels: min coverage {min_cover:.3}, min IoU of rectangles with the exact box {min_ideal_iou:.3}, \
         min IoU with the mask: rectangles {min_mask_iou_rect:.3}, discs {min_mask_iou_disc:.3}"
    );
    assert!(checked > 50, "only {checked} labels checked");
    assert!(min_mask_iou_rect > 0.8 && min_mask_iou_disc > 0.74, "rect {min_mask_iou_rect} disc {min_mask_iou_disc}");
}

/// PAPER.md's shape: 190 sources at 1280 x 960 -> 570 images, 285 / 114 / 171.
/// Slow (minutes on 2 cores, mostly PNG encoding), so ignored by default:
/// `cargo test --release --test dataset -- --ignored --nocapture`.
#[test]
#[ignore]
fn paper_sized_dataset_has_570_images_split_285_114_171() {
    let out = scratch("paper").join("paper");
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let sources: Vec<SourceImage> = (0..190).map(|i| synthetic_source_sized(i, &mut rng, 4.0)).collect();
    let start = std::time::Instant::now();
    let report =
        build_dataset(sources, &DatasetConfig::default(), &BuildOptions::default(), &mut ChaCha8Rng::seed_from_u64(8), &out).unwrap();
    let seconds = start.elapsed().as_secs_f64();
    eprintln!("570 images at 1280 x 960 in {seconds:.1} s ({:.1} images/s) on {} threads", 570.0 / seconds, rayon::current_num_threads());
    eprintln!("{}", std::fs::read_to_string(out.join("README.md")).unwrap().split("## Layout").next().unwrap());
    assert_eq!((report.sources.train, report.sources.val, report.sources.test), (95, 38, 57));
    assert_eq!((report.images.train, report.images.val, report.images.test), (285, 114, 171));
}

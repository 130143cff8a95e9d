//! Every file a user hands the project, fuzzed: generated and mutated inputs
//! (10,000 per loader; `BELTGRASP_FUZZ_CASES` sets another count), seeded, so
//! a failure replays. Each input must give a value or a typed error whose
//! message names the file; a panic, an abort from C++ or a hang fails.
//!
//! The mutator is ours and small (ChaCha8, already a dependency): byte-level
//! edits for broken files, and token-level edits that keep the syntax (numbers
//! swapped for extremes and NaN, values for other types, lines dropped or
//! repeated) for well-formed files with wrong contents. proptest would add
//! shrinking, which a seeded case number replayed by hand does not need.
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn cases() -> usize {
    std::env::var("BELTGRASP_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(10_000)
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("beltgrasp-fuzz-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const EXTREMES: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-0",
    "-1",
    "1e9",
    "18446744073709551616",
    "-9223372036854775809",
    "4294967296",
    "0.0",
    "\"\"",
    "\"x\"",
    "true",
    "[]",
    "{}",
    "[1,2,3]",
    "null",
];
const BYTES: &[u8] = b"\"'<>=[]{}(),:;#\\\n\r\t\0 -+.eE9/";

/// A seeded mutator of files.
struct Mutator {
    rng: ChaCha8Rng,
}

impl Mutator {
    fn new(seed: u64) -> Mutator {
        Mutator { rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    fn range(&mut self, len: usize) -> (usize, usize) {
        if len == 0 {
            return (0, 0);
        }
        let a = self.rng.random_range(0..len);
        let n = self.rng.random_range(1..=64.min(len - a));
        (a, a + n)
    }

    /// One to four byte-level edits: a broken file.
    fn bytes(&mut self, seed: &[u8]) -> Vec<u8> {
        let mut b = seed.to_vec();
        for _ in 0..self.rng.random_range(1..=4) {
            let len = b.len();
            match self.rng.random_range(0..8) {
                0 if len > 0 => {
                    let i = self.rng.random_range(0..len);
                    b[i] ^= 1 << self.rng.random_range(0..8);
                }
                1 if len > 0 => {
                    let i = self.rng.random_range(0..len);
                    b[i] = BYTES[self.rng.random_range(0..BYTES.len())];
                }
                2 => {
                    let at = self.rng.random_range(0..=len);
                    let n = self.rng.random_range(1..=16);
                    let ins: Vec<u8> = (0..n).map(|_| self.rng.next_u32() as u8).collect();
                    b.splice(at..at, ins);
                }
                3 if len > 0 => {
                    let (a, e) = self.range(len);
                    b.drain(a..e);
                }
                4 if len > 0 => {
                    let (a, e) = self.range(len);
                    let chunk = b[a..e].to_vec();
                    let at = self.rng.random_range(0..=b.len());
                    b.splice(at..at, chunk);
                }
                5 => b.truncate(self.rng.random_range(0..=len)),
                6 if len > 8 => {
                    // A 32-bit field overwritten (sizes, offsets, counts of binary formats).
                    let i = self.rng.random_range(0..len - 4);
                    let v: u32 = [0, 1, 0x7fff_ffff, 0xffff_ffff, 0x8000_0000, self.rng.next_u32()][self.rng.random_range(0..6)];
                    b[i..i + 4].copy_from_slice(&v.to_le_bytes());
                }
                _ => {}
            }
        }
        b
    }

    /// Token-level edits of text that keep its syntax mostly whole: a file
    /// that parses with wrong contents; sometimes a byte edit on top.
    fn text(&mut self, seed: &str) -> String {
        let mut lines: Vec<String> = seed.lines().map(str::to_owned).collect();
        for _ in 0..self.rng.random_range(1..=3) {
            if lines.is_empty() {
                break;
            }
            let i = self.rng.random_range(0..lines.len());
            match self.rng.random_range(0..5) {
                0 => {
                    lines.remove(i);
                }
                1 => {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                }
                _ => {
                    // A number (or a quoted value) of the line swapped for an extreme.
                    let l = &lines[i];
                    let spans: Vec<(usize, usize)> = token_spans(l);
                    if let Some(&(a, e)) = spans.get(self.rng.random_range(0..spans.len().max(1))) {
                        let x = EXTREMES[self.rng.random_range(0..EXTREMES.len())];
                        lines[i] = format!("{}{x}{}", &l[..a], &l[e..]);
                    }
                }
            }
        }
        let text = lines.join("\n");
        if self.rng.random_bool(0.2) {
            String::from_utf8_lossy(&self.bytes(text.as_bytes())).into_owned()
        } else {
            text
        }
    }

    /// Half broken bytes, half well-formed text with wrong contents.
    fn any(&mut self, seed: &[u8]) -> Vec<u8> {
        match std::str::from_utf8(seed) {
            Ok(text) if self.rng.random_bool(0.5) => self.text(text).into_bytes(),
            _ => self.bytes(seed),
        }
    }
}

/// Byte spans of the numbers and of the quoted strings in `line`.
fn token_spans(line: &str) -> Vec<(usize, usize)> {
    let b = line.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'"' {
            let start = i;
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += 1;
            }
            spans.push((start, (i + 1).min(b.len())));
            i += 1;
        } else if b[i].is_ascii_digit() || (b[i] == b'-' && b.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            let start = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || b"._eE-+".contains(&b[i])) {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

/// What the inputs of one loader produced.
#[derive(Debug, Default)]
struct Tally {
    loaded: usize,
    errors: std::collections::BTreeMap<String, usize>,
}

/// Runs `load` on `cases()` inputs made by `make` (case number, mutator);
/// asserts no panic and that each error's message names `names`.
fn fuzz(loader: &str, names: &str, mut make: impl FnMut(usize, &mut Mutator), load: impl Fn() -> Result<(), String>) {
    let mut tally = Tally::default();
    for case in 0..cases() {
        let mut m = Mutator::new(0xF022 ^ (case as u64) << 8 ^ loader.len() as u64);
        make(case, &mut m);
        match catch_unwind(AssertUnwindSafe(&load)) {
            Ok(Ok(())) => tally.loaded += 1,
            Ok(Err(msg)) => {
                assert!(msg.contains(names), "{loader}, case {case}: the error does not name {names}: {msg}");
                let kind: String = msg.split(':').nth(1).unwrap_or("").trim().chars().take(40).collect();
                *tally.errors.entry(kind).or_default() += 1;
            }
            Err(_) => panic!("{loader}, case {case}: the loader panicked"),
        }
    }
    let errors: usize = tally.errors.values().sum();
    // Both outcomes reached: the mutations are neither all fatal nor all harmless.
    assert!(cases() < 100 || (tally.loaded > 0 && errors > 0), "{loader}: {tally:?}");
    eprintln!(
        "{}",
        serde_json::json!({"fuzz": loader, "cases": cases(), "loaded": tally.loaded, "typed_errors": errors,
            "error_kinds": tally.errors.len(), "panics": 0})
    );
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn fuzzed_configs_load_or_name_the_file() {
    let dir = temp_dir("config");
    let mut paths: Vec<PathBuf> = std::fs::read_dir("configs").unwrap().map(|e| e.unwrap().path()).collect();
    paths.sort(); // the cases replay by number whatever order the folder lists
    let mut seeds: Vec<String> =
        paths.iter().filter(|p| p.extension().is_some_and(|e| e == "toml")).map(|p| std::fs::read_to_string(p).unwrap()).collect();
    // Every section, resolved; and a run's config with the fitted noise model in [env.perception].
    seeds.push(toml::to_string(&beltgrasp::config::Config::default()).unwrap());
    seeds.push(std::fs::read_to_string("models/stage2-camera/config.toml").unwrap());
    // calibrate's noise_model.toml, an [env.perception] section given to --config.
    seeds.push(std::fs::read_to_string("models/calibration-d435i/noise_model.toml").unwrap());
    let file = dir.join("bad.toml");
    fuzz(
        "config",
        "bad.toml",
        |case, m| write(&file, &m.any(seeds[case % seeds.len()].as_bytes())),
        || beltgrasp::config::Config::load(&file).map(drop).map_err(|e| e.to_string()),
    );
}

#[test]
fn fuzzed_urdfs_load_or_name_the_file() {
    let dir = temp_dir("urdf");
    // The Panda's meshes linked in beside it, so that the well-formed ones find them.
    let assets = std::fs::canonicalize("assets/franka_panda").unwrap();
    std::os::unix::fs::symlink(assets.join("meshes"), dir.join("meshes")).unwrap();
    let seed = std::fs::read_to_string(assets.join("panda.urdf")).unwrap();
    let file = dir.join("panda.urdf");
    fuzz(
        "urdf",
        "panda.urdf",
        |_, m| write(&file, &m.any(seed.as_bytes())),
        || beltgrasp::robot::RobotModel::load(&file).map(drop).map_err(|e| e.to_string()),
    );
}

/// A one-link URDF whose collision and visual geometry is `mesh.obj` beside it.
const MESH_URDF: &str = r#"<robot name="fuzz"><link name="base">
<inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
<visual><geometry><mesh filename="mesh.obj"/></geometry></visual>
<collision><geometry><mesh filename="mesh.obj"/></geometry></collision></link></robot>"#;

#[test]
fn fuzzed_obj_meshes_load_into_a_world_and_a_renderer_or_name_the_file() {
    use beltgrasp::physics::{World, WorldParams};
    use beltgrasp::robot::{RobotModel, SpawnOptions};
    let dir = temp_dir("obj");
    let urdf = dir.join("robot.urdf");
    write(&urdf, MESH_URDF.as_bytes());
    let seeds: Vec<Vec<u8>> = ["finger.obj", "hand.obj", "link0.obj"]
        .iter()
        .filter_map(|n| std::fs::read(Path::new("assets/franka_panda/meshes/collision").join(n)).ok())
        .collect();
    assert!(!seeds.is_empty());
    let mesh = dir.join("mesh.obj");
    let mut world = World::new(&WorldParams::default()).unwrap();
    let world = std::cell::RefCell::new(&mut world);
    let opts = SpawnOptions { base_pose: nalgebra::Isometry3::identity(), fixed_base: true, self_collision: false };
    fuzz(
        "obj",
        "mesh.obj",
        |case, m| write(&mesh, &m.any(&seeds[case % seeds.len()])),
        || {
            let model = RobotModel::load(&urdf).map_err(|e| e.to_string())?;
            model.spawn(&mut world.borrow_mut(), &opts).map_err(|e| e.to_string())?;
            beltgrasp::render::RobotVisuals::load(&model, 0.0005).map(drop).map_err(|e| e.to_string())
        },
    );
}

#[test]
fn fuzzed_calibrations_load_or_name_the_file() {
    let dir = temp_dir("calibration");
    let seeds = [
        std::fs::read("models/calibration/calibration.json").unwrap(),
        std::fs::read("models/calibration-d435i/calibration.json").unwrap(),
    ];
    let file = dir.join("calibration.json");
    fuzz(
        "calibration",
        "calibration.json",
        |case, m| write(&file, &m.any(&seeds[case % 2])),
        || beltgrasp::localize::Calibration::load(&dir).map(drop).map_err(|e| e.to_string()),
    );
}

#[test]
fn fuzzed_checkpoints_load_or_name_the_file() {
    let src = Path::new("models/stage1/checkpoints");
    let name = std::fs::read_to_string(src.join("latest")).unwrap().trim().to_string();
    let dir = temp_dir("checkpoint");
    let ck = dir.join("checkpoints").join(&name);
    std::fs::create_dir_all(&ck).unwrap();
    let files = ["model.safetensors", "state.json", "optim.safetensors"];
    let seeds: Vec<Vec<u8>> = files.iter().map(|f| std::fs::read(src.join(&name).join(f)).unwrap()).collect();
    let latest = name.clone() + "\n";
    fuzz(
        "checkpoint",
        dir.to_str().unwrap(),
        |case, m| {
            for (f, s) in files.iter().zip(&seeds) {
                write(&ck.join(f), s);
            }
            write(&dir.join("checkpoints/latest"), latest.as_bytes());
            match case % 7 {
                0..=2 => write(&ck.join("model.safetensors"), &m.bytes(&seeds[0])),
                3..=4 => write(&ck.join("state.json"), &m.any(&seeds[1])),
                5 => write(&ck.join("optim.safetensors"), &m.bytes(&seeds[2])),
                _ => write(&dir.join("checkpoints/latest"), &m.bytes(latest.as_bytes())),
            }
        },
        || {
            // What eval reads (plain Rust), then what train --init / --resume reads (libtorch).
            beltgrasp::rl::Policy::load(&dir).map_err(|e| e.to_string())?;
            beltgrasp::learn::load_policy(&dir).map(drop).map_err(|e| e.to_string())
        },
    );
}

#[test]
fn fuzzed_images_for_detect_load_or_name_the_file() {
    let dir = temp_dir("image");
    let mut png = Vec::new();
    let img = image::RgbImage::from_fn(40, 30, |x, y| image::Rgb([(x * 6) as u8, (y * 8) as u8, 128]));
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).unwrap();
    let mut gif = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut gif), image::ImageFormat::Gif).unwrap();
    let seeds = [png, gif];
    let file = dir.join("frame.png");
    fuzz(
        "image",
        "frame.png",
        |case, m| write(&file, &m.bytes(&seeds[case % 2])),
        || beltgrasp::app::detector::read_image(&file).map(drop).map_err(|e| format!("{e:#}")),
    );
}

/// Rewrites the zip `seed` with one member's bytes mutated (CRCs correct):
/// what reaches libtorch's own readers rather than the zip's checks.
fn mutate_member(seed: &[u8], m: &mut Mutator) -> Vec<u8> {
    use std::io::{Read, Write};
    let mut zin = zip::ZipArchive::new(std::io::Cursor::new(seed)).unwrap();
    let pick = m.rng.random_range(0..zin.len());
    let mut out = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for i in 0..zin.len() {
        let mut f = zin.by_index(i).unwrap();
        let name = f.name().to_string();
        let mut bytes = Vec::new();
        f.read_to_end(&mut bytes).unwrap();
        if i == pick {
            bytes = m.any(&bytes);
        }
        out.start_file(name, opts).unwrap();
        out.write_all(&bytes).unwrap();
    }
    out.finish().unwrap().into_inner()
}

#[test]
fn fuzzed_torchscript_detectors_load_or_name_the_file() {
    let dir = temp_dir("torchscript");
    let seed = std::fs::read("tests/fixtures/tiny_detector.torchscript").unwrap();
    let file = dir.join("detector.torchscript");
    fuzz(
        "torchscript",
        "detector.torchscript",
        |case, m| write(&file, &if case % 2 == 0 { m.bytes(&seed) } else { mutate_member(&seed, m) }),
        || beltgrasp::detect::Detector::load(&file, &beltgrasp::scene::DETECTOR_LABELS).map(drop).map_err(|e| e.to_string()),
    );
}

#[test]
fn fuzzed_dataset_trees_read_back_or_name_the_file() {
    use beltgrasp::dataset::{read_tree, LabelFormat};
    let dir = temp_dir("dataset");
    let root = dir.join("ds");
    crate::dataset::synthetic_dataset(4, 3, &root);
    // Every label file, data.yaml and one image of each tree, as written, in name order.
    let listed = |dir: PathBuf| {
        let mut v: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
        v.sort();
        v
    };
    let mut files: Vec<(PathBuf, Vec<u8>)> = Vec::new();
    for tree in ["", "detect/"] {
        files.push((root.join(format!("{tree}data.yaml")), Vec::new()));
        for split in ["train", "val", "test"] {
            files.extend(listed(root.join(format!("{tree}labels/{split}"))).into_iter().map(|p| (p, Vec::new())));
        }
        files.push((listed(root.join(format!("{tree}images/train"))).remove(0), Vec::new()));
    }
    for (path, bytes) in &mut files {
        *bytes = std::fs::read(path).unwrap();
    }
    let touched = std::cell::Cell::new(None::<usize>);
    let stray = std::cell::RefCell::new(None::<PathBuf>);
    let tree = std::cell::Cell::new(0usize);
    fuzz(
        "dataset",
        root.to_str().unwrap(),
        |case, m| {
            if let Some(i) = touched.take() {
                write(&files[i].0, &files[i].1);
            }
            let i = m.rng.random_range(0..files.len());
            let (path, seed) = &files[i];
            tree.set(path.strip_prefix(&root).unwrap().starts_with("detect") as usize);
            match case % 10 {
                // A label file or data.yaml: wrong contents or broken bytes; the image: broken bytes.
                0..=6 if path.extension().is_some_and(|e| e == "png") => write(path, &m.bytes(seed)),
                0..=6 => write(path, &m.any(seed)),
                7 => write(path, b""),
                8 => std::fs::remove_file(path).unwrap(),
                // A label file of the other tree's format, or a stray label file.
                _ => {
                    let other = &files[m.rng.random_range(0..files.len())];
                    write(&path.with_file_name("stray.txt"), &other.1);
                    *stray.borrow_mut() = Some(path.with_file_name("stray.txt"));
                }
            }
            touched.set(Some(i));
        },
        || {
            let (yaml, format) = if tree.get() == 1 { ("detect/data.yaml", LabelFormat::Detect) } else { ("data.yaml", LabelFormat::Obb) };
            let result = read_tree(&root.join(yaml), format, 5).map(drop).map_err(|e| e.to_string());
            if let Some(path) = stray.borrow_mut().take() {
                std::fs::remove_file(path).unwrap();
            }
            result
        },
    );
}

#[test]
fn the_mutator_is_seeded_and_token_spans_find_numbers_and_strings() {
    let seed = b"speed_mps = 0.05\nname = \"can\"\n";
    assert_eq!(Mutator::new(3).any(seed), Mutator::new(3).any(seed));
    assert_ne!(Mutator::new(3).any(seed), Mutator::new(4).any(seed));
    assert_eq!(token_spans("a = -1.5e3, b = \"x y\""), vec![(4, 10), (16, 21)]);
}

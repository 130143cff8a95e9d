//! Perception: the letterbox against OpenCV, the Rust detector against
//! Ultralytics' own `predict` on the committed model, bad model files,
//! hand-eye calibration and the bias regression, and the full camera
//! pipeline in the evaluation loop (with an occluder).
use std::path::{Path, PathBuf};
use std::process::Command;

use beltgrasp::detect::Detector;
use beltgrasp::detect::Letterbox;
use beltgrasp::scene::DETECTOR_LABELS;

const MODEL: &str = "models/detector/detector.torchscript";

fn beltgrasp(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_beltgrasp")).args(args).output().expect("run beltgrasp");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("beltgrasp-perception-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A few rendered frames with objects: a small gen-dataset run's images.
fn rendered_images(name: &str, sources: usize) -> Vec<PathBuf> {
    let dir = scratch(name);
    let out = dir.join("ds");
    let (code, _, err) = beltgrasp(&["gen-dataset", "--sources", &sources.to_string(), "--out", out.to_str().unwrap(), "--seed", "7"]);
    assert_eq!(code, 0, "{err}");
    let mut imgs: Vec<PathBuf> = ["train", "val", "test"]
        .iter()
        .flat_map(|s| std::fs::read_dir(out.join("images").join(s)).unwrap().map(|e| e.unwrap().path()))
        .filter(|p| p.to_string_lossy().contains("_orig"))
        .collect();
    imgs.sort();
    imgs
}

fn python(args: &[&str]) -> String {
    let out = Command::new("python3").args(args).output().expect("python3 (tools/setup.sh installs Ultralytics)");
    assert!(out.status.success(), "python3 {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn letterbox_resize_is_bit_identical_to_opencv() {
    let imgs = rendered_images("letterbox", 2);
    let dir = scratch("letterbox-cv");
    for img in imgs.iter().take(2) {
        let rgb = image::open(img).unwrap().to_rgb8();
        let lb = Letterbox::new(rgb.width(), rgb.height(), 416);
        let ours = beltgrasp::detect::resize_linear_u8c3(
            rgb.as_raw(),
            rgb.width() as usize,
            rgb.height() as usize,
            lb.new_w as usize,
            lb.new_h as usize,
        );
        let cv = dir.join("cv.png");
        python(&[
            "-c",
            "import cv2,sys; im=cv2.imread(sys.argv[1]); cv2.imwrite(sys.argv[2], cv2.resize(im,(int(sys.argv[3]),int(sys.argv[4])),interpolation=cv2.INTER_LINEAR))",
            img.to_str().unwrap(),
            cv.to_str().unwrap(),
            &lb.new_w.to_string(),
            &lb.new_h.to_string(),
        ]);
        let theirs = image::open(&cv).unwrap().to_rgb8();
        let differ = ours.iter().zip(theirs.as_raw()).filter(|(a, b)| a != b).count();
        assert_eq!(differ, 0, "{}: {differ} bytes differ from cv2.resize", img.display());
    }
}

#[derive(serde::Deserialize, Debug)]
struct Det {
    class: usize,
    confidence: f64,
    cx: f64,
    cy: f64,
    w: f64,
    h: f64,
    angle_rad: f64,
}

#[derive(serde::Deserialize, Debug)]
struct Line {
    image: PathBuf,
    detections: Vec<Det>,
}

fn lines(text: &str) -> Vec<Line> {
    text.lines().filter(|l| l.starts_with('{')).map(|l| serde_json::from_str(l).unwrap()).collect()
}

#[test]
fn rust_detections_match_ultralytics_predict() {
    let imgs = rendered_images("parity", 8);
    let paths: Vec<&str> = imgs.iter().map(|p| p.to_str().unwrap()).collect();
    let mut args = vec!["detect", "--detector", MODEL];
    args.extend(&paths);
    let (code, out, err) = beltgrasp(&args);
    assert_eq!(code, 0, "{err}");
    let ours = lines(&out);
    let mut py = vec!["tools/detector/predict_detector.py", "--model", MODEL, "--imgsz", "416"];
    py.extend(&paths);
    let theirs = lines(&python(&py));
    assert_eq!(ours.len(), imgs.len());
    assert_eq!(theirs.len(), imgs.len());
    let mut total = 0;
    for (a, b) in ours.iter().zip(&theirs) {
        assert_eq!(a.image, b.image);
        assert_eq!(a.detections.len(), b.detections.len(), "{}: {:?} vs {:?}", a.image.display(), a.detections, b.detections);
        for (x, y) in a.detections.iter().zip(&b.detections) {
            total += 1;
            assert_eq!(x.class, y.class, "{}", a.image.display());
            for (p, q, what) in [(x.cx, y.cx, "cx"), (x.cy, y.cy, "cy"), (x.w, y.w, "w"), (x.h, y.h, "h")] {
                assert!((p - q).abs() <= 1.0, "{}: {what} {p} vs {q}", a.image.display());
            }
            assert!(
                (x.angle_rad - y.angle_rad).abs().to_degrees() <= 1.0,
                "{}: angle {} vs {}",
                a.image.display(),
                x.angle_rad,
                y.angle_rad
            );
            assert!((x.confidence - y.confidence).abs() <= 1e-3, "{}: confidence {} vs {}", a.image.display(), x.confidence, y.confidence);
        }
    }
    assert!(total >= imgs.len(), "the committed detector found only {total} objects in {} frames", imgs.len());
}

/// A copy of the model with its names replaced (the archive rewritten).
fn model_with_names(names: &str, out: &Path) {
    use std::io::{Read, Write};
    let mut zin = zip::ZipArchive::new(std::fs::File::open(MODEL).unwrap()).unwrap();
    let mut zout = zip::ZipWriter::new(std::fs::File::create(out).unwrap());
    for i in 0..zin.len() {
        let mut f = zin.by_index(i).unwrap();
        let name = f.name().to_string();
        let mut bytes = Vec::new();
        f.read_to_end(&mut bytes).unwrap();
        if name.ends_with("extra/config.txt") {
            let mut meta: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            meta["names"] = serde_json::from_str(names).unwrap();
            bytes = serde_json::to_vec(&meta).unwrap();
        }
        let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
        zout.start_file(name, opts).unwrap();
        zout.write_all(&bytes).unwrap();
    }
    zout.finish().unwrap();
}

#[test]
fn bad_detector_files_get_one_clear_error() {
    let dir = scratch("bad-models");
    let missing = dir.join("missing.torchscript");
    let text = dir.join("notes.torchscript");
    std::fs::write(&text, "not a model").unwrap();
    let three = dir.join("three.torchscript");
    model_with_names(r#"{"0": "apple", "1": "cuboid", "2": "cylinder"}"#, &three);
    for (path, needle) in [(&missing, "no such file"), (&text, "not a TorchScript archive"), (&three, "expected 5 classes")] {
        let err = Detector::load(path, &DETECTOR_LABELS).err().unwrap_or_else(|| panic!("{} loaded", path.display())).to_string();
        assert!(err.contains(&path.display().to_string()) && err.contains(needle), "{err}");
        let (code, _, stderr) = beltgrasp(&["detect", "--detector", path.to_str().unwrap(), "Cargo.toml"]);
        assert_ne!(code, 0);
        assert!(stderr.contains(needle), "{stderr}");
    }
    // The right names load.
    let same = dir.join("same.torchscript");
    model_with_names(r#"{"0": "apple", "1": "cuboid", "2": "cylinder", "3": "soda_can_top", "4": "triangular_prism"}"#, &same);
    Detector::load(&same, &DETECTOR_LABELS).expect("a faithful copy loads");
}

#[test]
fn calibrate_finds_the_camera_and_the_regression_beats_raw() {
    let dir = scratch("calibrate");
    let out = dir.join("cal");
    let (code, stdout, err) = beltgrasp(&[
        "calibrate",
        "--out",
        out.to_str().unwrap(),
        "--instances",
        "40",
        "--fit",
        "20",
        "--poses",
        "24",
        "--json",
        "--seed",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let he = &r["hand_eye"];
    assert!(he["poses_used"].as_u64().unwrap() >= 12, "{he}");
    assert!(he["translation_error_m"].as_f64().unwrap() < 0.003, "{he}");
    assert!(he["rotation_error_deg"].as_f64().unwrap() < 0.2, "{he}");
    let (raw, cor) = (r["rmse_raw_m"].as_f64().unwrap(), r["rmse_corrected_m"].as_f64().unwrap());
    assert!(cor < raw && cor < 0.012, "raw {raw} corrected {cor}");
    for f in ["calibration.json", "report.json", "instances.csv", "table1.md", "fig4.png", "fig5.png", "noise_model.toml"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert_eq!(std::fs::read_to_string(out.join("instances.csv")).unwrap().lines().count(), 41);
    assert!(std::fs::read_to_string(out.join("table1.md")).unwrap().contains("-3.90e-4"));
    // The written calibration loads; a second run refuses to overwrite.
    beltgrasp::localize::Calibration::load(&out).expect("loads");
    let (code, _, err) = beltgrasp(&["calibrate", "--out", out.to_str().unwrap(), "--instances", "40", "--fit", "20"]);
    assert_ne!(code, 0);
    assert!(err.contains("exists"), "{err}");
    // A corrupt calibration names its file.
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\"version\": 1}").unwrap();
    let e = beltgrasp::localize::Calibration::load(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.json") && e.contains("not a calibration file"), "{e}");
}

#[test]
fn a_stage1_policy_runs_through_the_full_camera_pipeline() {
    let (code, out, err) =
        beltgrasp(&["eval", "--checkpoint", "models/stage1-camera", "--episodes", "2", "--perception", "full", "--json"]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let p = &r["pipeline"];
    assert!(p["frames"].as_u64().unwrap() >= 20, "{p}");
    assert!(p["detected"].as_u64().unwrap() as f64 >= 0.8 * p["frames"].as_u64().unwrap() as f64, "{p}");
    assert!(p["mean_error_m"].as_f64().unwrap() < 0.02, "{p}");
    assert_eq!(r["perception"], "full");
    // Occlusion: the plate hides the asked share of the object.
    let (code, out, err) = beltgrasp(&[
        "eval",
        "--checkpoint",
        "models/stage1-camera",
        "--episodes",
        "1",
        "--perception",
        "full",
        "--occlusion",
        "0.5",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let achieved = r["pipeline"]["occlusion_achieved"].as_f64().unwrap();
    assert!((achieved - 0.5).abs() < 0.05, "hidden share {achieved}");
    // Occlusion without the camera is refused.
    let (code, _, err) = beltgrasp(&["eval", "--checkpoint", "models/stage1", "--episodes", "1", "--occlusion", "0.2"]);
    assert_ne!(code, 0);
    assert!(err.contains("--perception full"), "{err}");
    let (code, _, err) = beltgrasp(&["eval", "--checkpoint", "models/stage1", "--episodes", "1", "--track"]);
    assert_ne!(code, 0);
    assert!(err.contains("--perception full"), "{err}");
}

/// `eval` of models/stage1-camera through the full pipeline, 2 episodes,
/// plus `extra`: its JSON report.
fn stage1_camera_eval(extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["eval", "--checkpoint", "models/stage1-camera", "--episodes", "2", "--perception", "full", "--json"];
    args.extend_from_slice(extra);
    let (code, out, err) = beltgrasp(&args);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str::<serde_json::Value>(out.trim()).unwrap()
}

#[test]
fn the_track_keeps_the_d435i_drift_of_an_occluded_approach_from_the_policy() {
    // With D435i-like depth the hand hides the can's top in the last frames of
    // the approach and the located point sinks (by up to ~1-2 cm before the
    // surface fit's spatial filter, under 1 cm with it); the track's
    // prediction keeps the policy's error well under the located one, and the
    // policy reaches the zone without touching the can either way.
    let eval = |extra: &[&str]| stage1_camera_eval(&[&["--calibration", "models/calibration-d435i"], extra].concat());
    let tracked = eval(&["--track", "--detect-every", "1", "--latency-ms", "0"]);
    let p = &tracked["pipeline"];
    assert!(p["max_error_m"].as_f64().unwrap() < 0.6 * p["located_max_error_m"].as_f64().unwrap(), "{p}");
    assert_eq!(tracked["success_rate"], 1.0, "{tracked}");
    let raw = eval(&["--no-track", "--latency-ms", "0"]);
    let p = &raw["pipeline"];
    assert_eq!(p["refused_by_track"], 0, "{p}");
    assert!(p["located_max_error_m"].as_f64().unwrap() < 0.012, "{p}");
    assert_eq!(raw["success_rate"], 1.0, "{raw}");
}

#[test]
fn the_track_carries_a_fully_hidden_object_to_the_grasp() {
    // models/stage1-camera reaches the zone at about 1.5 s (0.05 m/s): the camera
    // sees nothing for the half second before, and 67 ms late all along. The track's
    // prediction brings the gripper to the can all the same.
    let r = stage1_camera_eval(&[
        "--calibration",
        "models/calibration",
        "--track",
        "--detect-every",
        "1",
        "--latency-ms",
        "67",
        "--hidden-s",
        "0.95-1.45",
    ]);
    assert_eq!(r["success_rate"], 1.0, "{r}");
    let t = r["mean_time_to_reach_s"].as_f64().unwrap();
    assert!(t > 1.45 && t < 1.7, "the zone is reached after the hidden half second: {t} s");
    let p = &r["pipeline"];
    assert!(p["mean_error_m"].as_f64().unwrap() < 0.005, "{p}");
    assert_eq!(p["latency_ms"], 67.0, "{p}");
}

#[test]
fn the_detector_skips_frames_the_track_carries_without_losing_accuracy() {
    // D435i-like depth, the detector on one frame in four: the frames between
    // localize the last box carried along the track, and the located points
    // stay as accurate as with the detector on every frame.
    let eval = |every: &str| {
        stage1_camera_eval(&["--calibration", "models/calibration-d435i", "--track", "--detect-every", every, "--latency-ms", "0"])
    };
    let (all, skip) = (eval("1"), eval("4"));
    let (pa, ps) = (&all["pipeline"], &skip["pipeline"]);
    assert_eq!(pa["detector_frames"], pa["frames"], "{pa}");
    let (frames, run) = (ps["frames"].as_u64().unwrap(), ps["detector_frames"].as_u64().unwrap());
    assert!(run * 3 < frames && run * 5 > frames, "{ps}");
    assert_eq!(ps["detected"], ps["frames"], "{ps}");
    assert_eq!(skip["success_rate"], 1.0, "{skip}");
    let (ea, es) = (pa["located_mean_error_m"].as_f64().unwrap(), ps["located_mean_error_m"].as_f64().unwrap());
    assert!(es < 1.25 * ea + 2e-4, "located mean error {es} m skipping, {ea} m not");
    // Without the track nothing carries the box.
    let (code, _, err) =
        beltgrasp(&["eval", "--checkpoint", "models/stage1-camera", "--perception", "full", "--no-track", "--detect-every", "4"]);
    assert_ne!(code, 0);
    assert!(err.contains("--detect-every needs the track"), "{err}");
}

#[test]
fn reproduce_writes_its_tables_and_refuses_bad_rows() {
    let dir = scratch("reproduce");
    let out = dir.join("t4");
    let (code, stdout, err) = beltgrasp(&[
        "--seed",
        "3",
        "reproduce",
        "table4",
        "--perception",
        "oracle",
        "--episodes",
        "2",
        "--objects",
        "can",
        "--speeds",
        "0.05-0.07,0.18-0.22",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let rows = r["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!((rows[0]["paper_pct"].as_f64(), rows[1]["paper_pct"].as_f64()), (Some(86.0), Some(2.0)));
    for f in ["table4.json", "table4.md", "table4.png"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    for row in rows {
        // Every episode the success rate does not count is a failure, and no other.
        let failed = (2.0 * (1.0 - row["success_pct"].as_f64().unwrap() / 100.0)).round() as u64;
        assert_eq!(row["failed"].as_u64(), Some(failed), "{row}");
    }
    let md = std::fs::read_to_string(out.join("table4.md")).unwrap();
    assert!(md.contains("| can 0.05-0.07 |"), "{md}");
    // One Table 5 row through the camera, with its oracle twin beside.
    let (code, stdout, err) = beltgrasp(&[
        "reproduce",
        "table5",
        "--rows",
        "occlusion 50 %",
        "--episodes",
        "1",
        "--checkpoint",
        "models/stage1-camera",
        "--out",
        dir.join("t5").to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let row = &r["rows"][0];
    assert_eq!(row["occlusion"], 0.5, "{row}");
    assert!(row["oracle_success_pct"].is_number() && row["pipeline"]["frames"].as_u64().unwrap() > 10, "{row}");
    // Each table's default policy is its own.
    let quick = ["--episodes", "1", "--perception", "oracle", "--no-oracle", "--json", "--out"];
    for (rows, policy) in [
        (["table4", "--objects", "can", "--speeds", "0.05-0.07"].as_slice(), "models/stage2-camera-ends"),
        (["table5", "--rows", "base"].as_slice(), "models/stage2-robust"),
    ] {
        let out = dir.join(format!("default-{}", rows[0]));
        let (code, stdout, err) = beltgrasp(&[&["reproduce"], rows, &quick, &[out.to_str().unwrap()]].concat());
        assert_eq!(code, 0, "{err}");
        let r: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
        assert_eq!(r["checkpoint"], policy, "{rows:?}");
        // Table 5's prism rows run the prism's own policy.
        let prism = if rows[0] == "table5" { serde_json::json!({"prism": "models/stage2-prism"}) } else { serde_json::json!({}) };
        assert_eq!(r["checkpoint_for"], prism, "{rows:?}");
    }
    // An object's rows can run a policy of their own; the replay commands name it.
    let out = dir.join("per-object");
    let (code, stdout, err) = beltgrasp(
        &[
            &["reproduce", "table5", "--rows", "base,triangular prism", "--checkpoint-for", "prism=models/stage1"],
            &quick[..quick.len() - 1],
            &["--out", out.to_str().unwrap()],
        ]
        .concat(),
    );
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    assert_eq!((&r["checkpoint"], &r["checkpoint_for"]["prism"]), (&"models/stage2-robust".into(), &"models/stage1".into()), "{r}");
    assert_eq!((&r["rows"][0]["checkpoint"], &r["rows"][1]["checkpoint"]), (&"models/stage2-robust".into(), &"models/stage1".into()));
    for f in r["rows"][1]["failures"].as_array().unwrap() {
        assert!(f["replay"].as_str().unwrap().contains("--checkpoint models/stage1 "), "{f}");
    }
    assert!(std::fs::read_to_string(out.join("table5.md")).unwrap().contains("(prism rows: `models/stage1`)"));
    // Bad input: one clear error each, nothing run.
    for (args, needle) in [
        (vec!["reproduce", "table5", "--checkpoint-for", "banana=models/stage1"], "unknown object \"banana\""),
        (vec!["reproduce", "table5", "--checkpoint-for", "prism"], "not OBJECT=CHECKPOINT"),
        (vec!["reproduce", "table5", "--checkpoint-for", "prism=/nonexistent", "--perception", "oracle"], "/nonexistent"),
        (vec!["reproduce", "table5", "--rows", "wobble"], "unknown row \"wobble\""),
        (vec!["reproduce", "table4", "--objects", "banana"], "unknown object"),
        (vec!["reproduce", "table4", "--speeds", "0.1-1.5"], "outside"),
        (vec!["reproduce", "table4", "--checkpoint", "/nonexistent", "--perception", "oracle"], "/nonexistent"),
        (vec!["reproduce", "table4", "--calibration", "/nowhere", "--perception", "noise"], "/nowhere"),
    ] {
        let (code, _, err) = beltgrasp(&args);
        assert_ne!(code, 0, "{args:?}");
        assert!(err.contains(needle) && !err.contains("panicked"), "{args:?}: {err}");
    }
}

#[test]
fn missing_perception_files_are_named_in_the_error() {
    let dir = scratch("missing");
    let nothing = dir.join("nothing");
    let (code, _, err) = beltgrasp(&["calibrate", "--out", dir.join("cal").to_str().unwrap(), "--detector", nothing.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("nothing") && err.contains("no such file"), "{err}");
    let (code, _, err) = beltgrasp(&[
        "eval",
        "--checkpoint",
        "models/stage1",
        "--episodes",
        "1",
        "--perception",
        "noise",
        "--calibration",
        nothing.to_str().unwrap(),
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("nothing") && err.contains("cannot read the calibration"), "{err}");
    let (code, _, err) = beltgrasp(&["train-detector", "--dataset", nothing.to_str().unwrap(), "--out", dir.join("det").to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("data.yaml"), "{err}");
    let (code, _, err) = beltgrasp(&["calibrate", "--out", dir.join("cal").to_str().unwrap(), "--instances", "10", "--fit", "10"]);
    assert_ne!(code, 0);
    assert!(err.contains("--fit"), "{err}");
}

#[test]
fn train_detector_names_a_damaged_label_before_ultralytics_reads_it() {
    let dir = scratch("damaged-dataset");
    let ds = dir.join("ds");
    let (code, _, err) = beltgrasp(&["--seed", "6", "gen-dataset", "--sources", "3", "--out", ds.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let label = std::fs::read_dir(ds.join("labels/train")).unwrap().next().unwrap().unwrap().path();
    std::fs::write(&label, "0 0.1 0.1 0.3 0.1 0.3 0.2 0.1\n").unwrap();
    let out = dir.join("det");
    let (code, _, err) = beltgrasp(&["train-detector", "--dataset", ds.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains(label.to_str().unwrap()) && err.contains("line 1: 8 fields, expected 9"), "{err}");
    assert!(!out.exists(), "nothing started");
    std::fs::remove_dir_all(&dir).ok();
}

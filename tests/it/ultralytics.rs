//! Ultralytics itself accepts what gen-dataset writes: its own dataset scan
//! and loader for the OBB task (every label parsed, nothing corrupt, no
//! warning) and a 1-epoch yolov8n-obb training at 160 px, offline
//! (tools/detector/check_dataset.py; tools/setup.sh installs ultralytics pinned).
use std::process::Command;

#[test]
fn ultralytics_scans_loads_and_trains_one_epoch_on_a_generated_dataset() {
    let dir = std::env::temp_dir().join(format!("beltgrasp-ul-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("ds");
    let gen = Command::new(env!("CARGO_BIN_EXE_beltgrasp"))
        .args(["--seed", "6", "gen-dataset", "--sources", "6", "--out", out.to_str().unwrap()])
        .output()
        .expect("run beltgrasp");
    assert!(gen.status.success(), "{}", String::from_utf8_lossy(&gen.stderr));
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tools/detector/check_dataset.py");
    let check = Command::new("python3")
        .arg(&script)
        .arg(&out)
        .args(["--task", "both", "--train", "--imgsz", "160"])
        .env("YOLO_OFFLINE", "1")
        .env("YOLO_AUTOINSTALL", "false")
        .output()
        .expect("run python3 (tools/setup.sh installs ultralytics)");
    let stdout = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&check.stderr));
    let summary: serde_json::Value = serde_json::from_str(stdout.trim().lines().last().unwrap()).unwrap();
    assert_eq!(summary["ok"], true, "{summary}");
    assert!(summary["problems"].as_array().unwrap().is_empty(), "{summary}");
    for tree in summary["trees"].as_array().unwrap() {
        for split in ["train", "val", "test"] {
            assert_eq!(tree["splits"][split]["corrupt"], 0, "{tree}");
        }
    }
    assert_eq!(summary["train"].as_array().unwrap().len(), 2, "one epoch per task");
    std::fs::remove_dir_all(&dir).ok();
}

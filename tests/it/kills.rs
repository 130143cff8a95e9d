//! Every command that writes outputs, killed with SIGKILL at random moments
//! (seeded): its final path is either absent or whole (the files of an
//! uninterrupted run), and the next run succeeds and leaves nothing stale
//! beside it. `train`'s twenty kills are in train.rs.
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};

const KILLS: usize = 5;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("beltgrasp-kills-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The files under `root`, relative to it (a file alone: its own name).
fn tree(root: &Path) -> BTreeSet<PathBuf> {
    fn walk(dir: &Path, root: &Path, out: &mut BTreeSet<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, root, out);
            } else {
                out.insert(p.strip_prefix(root).unwrap().to_path_buf());
            }
        }
    }
    let mut out = BTreeSet::new();
    if root.is_dir() {
        walk(root, root, &mut out);
    } else if root.exists() {
        out.insert(PathBuf::from(root.file_name().unwrap()));
    }
    out
}

fn run(args: &[String]) -> Duration {
    let t = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_beltgrasp")).args(args).stdout(Stdio::null()).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    t.elapsed()
}

/// Runs `args` and SIGKILLs it after `at` unless it ended first (then it
/// counts as no kill); returns whether it was killed.
fn run_and_kill_after(args: &[String], at: Duration) -> bool {
    let mut child = Command::new(env!("CARGO_BIN_EXE_beltgrasp")).args(args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    std::thread::sleep(at);
    let killed = child.try_wait().unwrap().is_none();
    if killed {
        child.kill().unwrap();
    }
    child.wait().unwrap();
    killed
}

/// Runs `args` (which write `out`) once whole for reference, then `KILLS`
/// times killed at a random moment of that run's length, then once more whole.
fn killed_at_random(name: &str, out_name: &str, args: impl Fn(&Path) -> Vec<String>) {
    let dir = scratch(name);
    let reference = dir.join("reference").join(out_name);
    std::fs::create_dir_all(reference.parent().unwrap()).unwrap();
    let length = run(&args(&reference));
    let whole = tree(&reference);
    assert!(!whole.is_empty());
    let work = dir.join("work");
    std::fs::create_dir_all(&work).unwrap();
    let out = work.join(out_name);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(name.len() as u64 * 31);
    let mut killed = 0;
    while killed < KILLS {
        let at = length.mul_f64(rng.random_range(0.05..0.95));
        killed += run_and_kill_after(&args(&out), at) as usize;
        if out.exists() {
            // The rename landed before the kill: the output is whole.
            assert_eq!(tree(&out), whole, "{name}: killed after {at:?}, {} is not whole", out.display());
            if out.is_dir() {
                std::fs::remove_dir_all(&out).unwrap();
            } else {
                std::fs::remove_file(&out).unwrap();
            }
        }
    }
    run(&args(&out));
    assert_eq!(tree(&out), whole, "{name}: the run after the kills");
    let beside: Vec<_> = std::fs::read_dir(&work).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(beside, vec![std::ffi::OsString::from(out_name)], "{name}: stale files beside the output");
    std::fs::remove_dir_all(&dir).ok();
}

fn strings(v: &[&str], out: &Path) -> Vec<String> {
    v.iter().map(|s| s.to_string()).chain([out.to_str().unwrap().to_string()]).collect()
}

#[test]
fn render_killed_at_random_moments_leaves_nothing_half_written() {
    killed_at_random("render", "out", |out| strings(&["--seed", "2", "render", "--noise", "--out"], out));
}

#[test]
fn gen_dataset_killed_at_random_moments_leaves_nothing_half_written() {
    killed_at_random("gen-dataset", "out", |out| {
        strings(&["--seed", "4", "gen-dataset", "--sources", "3", "--preview", "1", "--out"], out)
    });
}

#[test]
fn calibrate_killed_at_random_moments_leaves_nothing_half_written() {
    killed_at_random("calibrate", "out", |out| {
        strings(&["--seed", "3", "calibrate", "--instances", "30", "--fit", "15", "--poses", "16", "--out"], out)
    });
}

#[test]
fn reproduce_killed_at_random_moments_leaves_nothing_half_written() {
    killed_at_random("reproduce", "out", |out| {
        strings(
            &[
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
                "0.05-0.07",
                "--out",
            ],
            out,
        )
    });
}

#[test]
fn record_killed_at_random_moments_leaves_nothing_half_written() {
    killed_at_random("record", "episode.gif", |out| {
        strings(&["record", "--checkpoint", "models/stage1", "--width", "160", "--height", "120", "--fps", "10", "--out"], out)
    });
}

/// The processes whose command line mentions `path` (a killed command's
/// children, if they outlived it).
fn processes_on(path: &Path) -> Vec<String> {
    let needle = path.to_str().unwrap();
    std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(|e| std::fs::read(e.ok()?.path().join("cmdline")).ok())
        .map(|c| String::from_utf8_lossy(&c).replace('\0', " "))
        .filter(|c| c.contains(needle))
        .collect()
}

/// The epochs of Ultralytics' results.csv, in file order.
fn epochs(results: &Path) -> Vec<u32> {
    let text = std::fs::read_to_string(results).unwrap_or_default();
    text.lines().skip(1).map(|l| l.split(',').next().unwrap().trim().parse::<f64>().unwrap() as u32).collect()
}

#[test]
fn train_detector_killed_at_random_moments_resumes_into_one_whole_run() {
    use beltgrasp::detect::Detector;
    use beltgrasp::scene::DETECTOR_LABELS;
    let dir = scratch("train-detector");
    let dataset = dir.join("ds");
    run(&strings(&["--seed", "6", "gen-dataset", "--sources", "6", "--out"], &dataset));
    let args = |out: &Path| {
        let flags = ["--seed", "1", "train-detector", "--epochs", "3", "--imgsz", "64", "--batch", "8", "--threads", "1", "--dataset"];
        let mut v = strings(&flags, &dataset);
        v.extend(["--out".into(), out.to_str().unwrap().into()]);
        if out.join("ultralytics").exists() {
            v.push("--resume".into());
        }
        v
    };
    let length = run(&args(&dir.join("reference")));
    let out = dir.join("work");
    let results = out.join("ultralytics/results.csv");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let mut killed = 0;
    while killed < KILLS {
        let at = length.mul_f64(rng.random_range(0.1..0.9));
        killed += run_and_kill_after(&args(&out), at) as usize;
        // Ultralytics died with it (its death signal), so nothing writes on beside the next run.
        let deadline = Instant::now() + Duration::from_secs(5);
        while !processes_on(&out).is_empty() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(50));
        }
        assert_eq!(processes_on(&out), Vec::<String>::new(), "killed after {at:?}: its children live on");
        // The final files are absent or whole; the epochs so far are each listed once.
        if out.join("detector.torchscript").exists() {
            Detector::load(&out.join("detector.torchscript"), &DETECTOR_LABELS).unwrap();
        }
        if out.join("metrics.json").exists() {
            serde_json::from_slice::<serde_json::Value>(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
        }
        let e = epochs(&results);
        assert!(e.windows(2).all(|w| w[0] < w[1]) || e.is_empty(), "killed after {at:?}: results.csv epochs {e:?}");
        if out.join("detector.torchscript").exists() {
            std::fs::remove_dir_all(&out).unwrap();
        }
    }
    let last = Command::new(env!("CARGO_BIN_EXE_beltgrasp")).args(args(&out)).output().unwrap();
    let log = String::from_utf8_lossy(&last.stderr);
    assert!(last.status.success(), "{log}");
    // Off a terminal, progress is plain lines (here at least each epoch's end),
    // unless the kill came after the last epoch.
    let plain = log.lines().any(|l| l.starts_with("[progress] ") && l.contains("epoch 3/3") && l.contains("mAP50"));
    assert!(plain || log.contains("had trained all its epochs"), "{log}");
    assert_eq!(epochs(&results), vec![1, 2, 3], "the run after the kills");
    Detector::load(&out.join("detector.torchscript"), &DETECTOR_LABELS).unwrap();
    let metrics: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["epochs"], 3);
    let stale: Vec<_> = tree(&out).into_iter().filter(|p| p.to_string_lossy().contains(".tmp-")).collect();
    assert!(stale.is_empty(), "stale temporary files: {stale:?}");
    std::fs::remove_dir_all(&dir).ok();
}

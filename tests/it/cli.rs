//! The `beltgrasp` binary: JSON output of the benches, and one clear error
//! naming the file and the field, with a non-zero exit, on bad input.
use std::process::Command;

fn beltgrasp(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_beltgrasp")).args(args).output().expect("run beltgrasp");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("beltgrasp-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn bench_physics_prints_one_json_line_with_its_figures() {
    let (code, out, err) = beltgrasp(&["bench", "physics", "--json", "--runs", "1", "--steps", "200", "--warmup", "10"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["bench"], "physics");
    assert_eq!(v["threads"], 1);
    assert!(v["steps_per_s"].as_f64().unwrap() > 0.0);
    assert!(v["us_per_step"].as_f64().unwrap() > 0.0);
    // The can stands on the belt: the scene has contacts.
    assert!(v["contacts_at_end"].as_u64().unwrap() > 0);
}

#[test]
fn bench_env_and_bench_ppo_print_their_breakdown_at_60_hz() {
    let (code, out, err) = beltgrasp(&["bench", "env", "--json", "--envs", "4", "--steps", "20", "--substeps", "4"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["bench"], "env");
    assert_eq!(v["control_hz"], 60.0);
    assert!(v["env_steps_per_s"].as_f64().unwrap() > 0.0);

    let (code, out, err) = beltgrasp(&["bench", "ppo", "--json", "--envs", "4", "--updates", "2", "--substeps", "4"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), 1, "{out}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["bench"], "ppo");
    assert_eq!((v["substeps"].as_u64(), v["control_hz"].as_f64()), (Some(4), Some(60.0)));
    // One update timed after the warm-up one: 2048 steps.
    assert_eq!(v["env_steps_timed"], 2048);
    let f = |k: &str| v[k].as_f64().unwrap();
    assert!(f("env_steps_per_s") > 0.0);
    assert!(f("env_step_s") > 0.0 && f("policy_forward_s") > 0.0 && f("update_s") > 0.0);
    assert!(f("env_step_s") + f("policy_forward_s") <= f("rollout_s"), "{v}");
    let (code, _, err) = beltgrasp(&["bench", "ppo", "--json", "--updates", "1"]);
    assert_ne!(code, 0);
    assert!(err.contains("--updates"), "{err}");
}

#[test]
fn bench_physics_runs_several_worlds_in_parallel() {
    let (code, out, err) = beltgrasp(&["bench", "physics", "--json", "--threads", "2", "--runs", "1", "--steps", "100", "--warmup", "10"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["threads"], 2);
}

#[test]
fn a_nonsensical_config_value_names_the_file_and_field() {
    let p = temp_file("negative_dt.toml", "[physics]\ndt_s = -0.01\n");
    let (code, _, err) = beltgrasp(&["--config", p.to_str().unwrap(), "bench", "physics", "--json"]);
    assert_ne!(code, 0);
    assert!(err.contains("negative_dt.toml") && err.contains("physics.dt_s"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "one clear sentence: {err}");
}

#[test]
fn an_unknown_config_field_is_rejected() {
    let p = temp_file("typo.toml", "[physics]\nsolver_iteration = 10\n");
    let (code, _, err) = beltgrasp(&["--config", p.to_str().unwrap(), "config"]);
    assert_ne!(code, 0);
    assert!(err.contains("typo.toml") && err.contains("solver_iteration"), "{err}");
}

#[test]
fn a_missing_config_file_is_an_error_not_a_panic() {
    let (code, _, err) = beltgrasp(&["--config", "/nonexistent/beltgrasp.toml", "config"]);
    assert_ne!(code, 0);
    assert!(err.contains("/nonexistent/beltgrasp.toml") && !err.contains("panicked"), "{err}");
}

#[test]
fn a_missing_robot_asset_names_the_path() {
    let p = temp_file("no_panda.toml", "[assets]\npanda_urdf = \"/nonexistent/panda.urdf\"\n");
    let (code, _, err) = beltgrasp(&["--config", p.to_str().unwrap(), "bench", "physics", "--json"]);
    assert_ne!(code, 0);
    assert!(err.contains("/nonexistent/panda.urdf") && !err.contains("panicked"), "{err}");
}

#[test]
fn config_prints_the_resolved_configuration() {
    let (code, out, err) = beltgrasp(&["config"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("solver_iterations = 50"), "{out}");
}

#[test]
fn demo_runs_one_cycle_and_names_the_outcome_last() {
    let (code, out, err) = beltgrasp(&["demo", "--object", "can", "--speed", "0.05", "--seed", "1"]);
    assert_eq!(code, 0, "{err}");
    // The scripted cycle places a can riding at 0.05 m/s (seed 1 reaches the
    // zone at 0.91 s and places it after 5.08 s of simulated time).
    assert_eq!(out.trim().lines().last(), Some("placed"), "{out}");
    assert!(out.contains("grasp") && out.contains("lift"), "phases are printed: {out}");
}

#[test]
fn demo_rejects_a_negative_speed_and_an_unknown_object() {
    let (code, _, err) = beltgrasp(&["demo", "--speed", "-0.1"]);
    assert_ne!(code, 0);
    assert!(err.contains("--speed") && err.contains("-0.1 m/s is outside [0, 1]"), "{err}");
    let (code, _, err) = beltgrasp(&["demo", "--object", "banana"]);
    assert_ne!(code, 0);
    assert!(err.contains("banana"), "{err}");
}

#[test]
fn a_scene_range_whose_low_end_exceeds_its_high_end_names_the_field() {
    let p = temp_file("bad_range.toml", "[scene]\nspeed_mps = { min = 0.2, max = 0.1 }\n");
    let (code, _, err) = beltgrasp(&["--config", p.to_str().unwrap(), "demo"]);
    assert_ne!(code, 0);
    assert!(err.contains("bad_range.toml") && err.contains("scene.speed_mps") && err.contains("exceeds"), "{err}");
    let p = temp_file("bad_object.toml", "[scene]\nobjects = [\"banana\"]\n");
    let (code, _, err) = beltgrasp(&["--config", p.to_str().unwrap(), "demo"]);
    assert_ne!(code, 0);
    assert!(err.contains("bad_object.toml") && err.contains("banana"), "{err}");
}

#[test]
fn eval_scripted_prints_a_json_table() {
    let (code, out, err) = beltgrasp(&["eval", "scripted", "--objects", "can", "--trials", "2", "--speeds", "0.05", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["cells"][0]["trials"], 2);
    assert_eq!(v["cells"][0]["object"], "can");
}

#[test]
fn gen_dataset_renders_scenes_into_an_ultralytics_tree_and_refuses_to_clobber_it() {
    let dir = std::env::temp_dir().join(format!("beltgrasp-gen-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("ds");
    let (code, stdout, err) =
        beltgrasp(&["--seed", "4", "gen-dataset", "--sources", "4", "--out", out.to_str().unwrap(), "--preview", "1"]);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    let images: u64 = ["train", "val", "test"].iter().map(|s| report["images"][s].as_u64().unwrap()).sum();
    assert_eq!(images, 12, "4 sources and 2 augmented copies each");
    // stderr is a pipe: the progress bar's last state comes as a plain line.
    assert!(err.lines().any(|l| l.starts_with("[progress] 4/4 (100.0 %)")), "{err}");
    for f in ["data.yaml", "README.md", "config.toml", "detect", "images/train", "labels/train"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // Every OBB label line: a class 0-4 and 8 normalised coordinates.
    for split in ["train", "val", "test"] {
        for e in std::fs::read_dir(out.join("labels").join(split)).unwrap() {
            for line in std::fs::read_to_string(e.unwrap().path()).unwrap().lines() {
                let v: Vec<f64> = line.split_whitespace().map(|t| t.parse().unwrap()).collect();
                assert_eq!(v.len(), 9, "{line}");
                assert!((0.0..=4.0).contains(&v[0]));
                assert!(v[1..].iter().all(|c| (0.0..=1.0).contains(c)), "{line}");
            }
        }
    }
    let (code, _, err) = beltgrasp(&["gen-dataset", "--sources", "1", "--out", out.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains(out.to_str().unwrap()), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bench_soak_prints_memory_resets_and_blowups() {
    let (code, out, err) = beltgrasp(&["bench", "soak", "--json", "--steps", "4000", "--warmup-steps", "1000", "--envs", "4"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!((v["bench"].as_str(), v["env_steps"].as_u64(), v["envs"].as_u64()), (Some("soak"), Some(4000), Some(4)));
    assert!(v["rss_start_kib"].as_u64().unwrap() > 0 && v["rss_end_kib"].as_u64().unwrap() > 0);
    // 1000 steps per env with 200-step episodes: every env reset at least 4 times.
    assert!(v["resets"].as_u64().unwrap() >= 16, "{v}");
    assert_eq!(v["nan_events"], 0);
    assert!(v["env_steps_per_s"].as_f64().unwrap() > 0.0);
}

/// Issue 39: a run no longer than the default warm-up (1,000,000 env steps)
/// timed nothing and traced nothing; the default warm-up is now a tenth of the run.
#[test]
fn bench_soak_shorter_than_the_old_warm_up_reports_throughput_and_a_trace() {
    let (code, out, err) = beltgrasp(&["bench", "soak", "--json", "--steps", "2000", "--envs", "4"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(v["env_steps_per_s"].as_f64().unwrap() > 0.0, "{v}");
    let trace = v["rss_trace_kib"].as_array().unwrap();
    assert!(trace.len() >= 10, "{v}");
    let steps: Vec<u64> = trace.iter().map(|r| r["env_steps"].as_u64().unwrap()).collect();
    assert!(steps.windows(2).all(|w| w[0] < w[1]), "{steps:?}");
    assert_eq!((steps[0], steps[steps.len() - 1]), (0, 2000), "{steps:?}");
    // A warm-up as long as the run leaves nothing to time: refused in the flags' words.
    let (code, _, err) = beltgrasp(&["bench", "soak", "--json", "--steps", "2000", "--warmup-steps", "2000", "--envs", "4"]);
    assert_ne!(code, 0);
    assert!(err.contains("--warmup-steps") && err.contains("--steps"), "{err}");
}

/// stdout as exactly one JSON document (serde_json refuses anything after it).
fn one_json_document(args: &[&str]) -> serde_json::Value {
    let (code, out, err) = beltgrasp(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: stdout is not one JSON document ({e}): {out}"))
}

/// `--json` means one JSON document on stdout and nothing else, on every
/// command that has it (the fast ones here; the progress and info lines go to stderr).
#[test]
fn every_json_flag_prints_one_json_document_and_nothing_else() {
    let dir = std::env::temp_dir().join(format!("beltgrasp-json-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let path = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let (t4, gif, frame) = (path("t4"), path("e.gif"), path("frame"));
    let lines: Vec<Vec<&str>> = vec![
        vec!["demo", "--object", "can", "--speed", "0.05", "--seed", "1", "--json"],
        vec!["eval", "--checkpoint", "models/stage1", "--episodes", "1", "--json"],
        vec!["eval", "scripted", "--objects", "can", "--trials", "1", "--speeds", "0.05", "--json"],
        vec!["record", "--checkpoint", "models/stage1", "--out", &gif, "--width", "64", "--height", "48", "--fps", "5", "--json"],
        vec!["reproduce", "table4", "--perception", "oracle", "--episodes", "1", "--objects", "can", "--speeds", "0.05-0.07"],
        vec!["bench", "physics", "--json", "--runs", "1", "--steps", "50", "--warmup", "5"],
        vec!["bench", "memory", "--json", "--worlds", "5", "--steps", "50"],
        vec!["bench", "render", "--json", "--frames", "1", "--warmup", "0"],
        vec!["bench", "soak", "--json", "--steps", "400", "--envs", "2"],
        vec!["bench", "startup", "--json", "--runs", "1"],
        vec!["bench", "env", "--json", "--envs", "2", "--steps", "5"],
    ];
    for mut args in lines {
        if args[0] == "reproduce" {
            args.extend(["--checkpoint", "models/stage1", "--no-oracle", "--out", &t4, "--json"]);
        }
        one_json_document(&args);
        // --quiet changes nothing on stdout.
        one_json_document(&[&["-q"], args.as_slice()].concat());
    }
    // detect: one JSON line per image (JSON Lines), or with --json one list.
    let (code, _, err) = beltgrasp(&["render", "--out", &frame]);
    assert_eq!(code, 0, "{err}");
    let image = format!("{frame}/rgb.png");
    let list = one_json_document(&["detect", "--json", &image, &image]);
    assert_eq!(list.as_array().map(Vec::len), Some(2), "{list}");
    let (code, out, err) = beltgrasp(&["detect", "--model", "models/detector/detector.torchscript", &image, &image]);
    assert_eq!(code, 0, "the old --model still works: {err}");
    assert_eq!(out.lines().count(), 2, "{out}");
    assert!(out.lines().all(|l| serde_json::from_str::<serde_json::Value>(l).is_ok()), "{out}");
    // demo's phases go to stderr beside the report.
    let (_, _, err) = beltgrasp(&["demo", "--object", "can", "--speed", "0.05", "--seed", "1", "--json"]);
    assert!(err.contains("grasp") && err.trim().lines().last() == Some("placed"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn completions_print_a_script_that_knows_the_subcommands() {
    let (code, out, err) = beltgrasp(&["completions", "bash"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("_beltgrasp") && out.contains("reproduce") && out.contains("gen-dataset"), "{out}");
    for shell in ["zsh", "fish", "elvish", "powershell"] {
        let (code, out, err) = beltgrasp(&["completions", shell]);
        assert_eq!(code, 0, "{shell}: {err}");
        assert!(out.contains("calibrate"), "{shell}: {out}");
    }
    let (code, _, err) = beltgrasp(&["completions", "tcsh"]);
    assert_ne!(code, 0);
    assert!(err.contains("tcsh"), "{err}");
}

#[test]
fn the_help_has_examples_the_pipeline_defaults_and_no_source_paths() {
    let (code, out, _) = beltgrasp(&["--help"]);
    assert_eq!(code, 0);
    assert!(out.contains("Examples:") && out.contains("beltgrasp eval --checkpoint"), "{out}");
    assert!(out.contains("--quiet") && out.contains("--verbose"), "{out}");
    // The pipeline's defaults are said where eval's flags are, and no help names a source file.
    let (_, eval, _) = beltgrasp(&["eval", "--help"]);
    assert!(eval.contains("[default: 67") && eval.contains("[default: 4") && eval.contains("models/calibration-d435i"), "{eval}");
    for cmd in [&["eval"][..], &["reproduce", "table4"], &["calibrate"], &["gen-dataset"], &["bench", "perception"], &["train"]] {
        let (_, help, _) = beltgrasp(&[cmd, &["--help"]].concat());
        assert!(!help.contains("src/") && !help.contains("PAPER.md"), "{cmd:?}: {help}");
    }
}

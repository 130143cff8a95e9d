//! The trainer end to end through the binary: a short run writes its config,
//! checkpoints, CSV and TensorBoard metrics and a learning curve; a killed
//! run resumes without losing or repeating updates, into the same run as
//! one never killed; eval reads the
//! checkpoint; corrupt or mismatched checkpoints are refused.
use std::path::{Path, PathBuf};
use std::process::Command;

fn beltgrasp(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_beltgrasp")).args(args).output().expect("run beltgrasp");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("beltgrasp-train-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const TINY: &str = "[env]\nmax_steps = 40\n\n[ppo]\ntotal_steps = 512\nnum_envs = 4\nthreads = 2\nsteps_per_update = 128\nminibatch_size = 64\nepochs = 2\ncheckpoint_every = 2\n";

fn tiny_config(dir: &Path) -> PathBuf {
    let p = dir.join("tiny.toml");
    std::fs::write(&p, TINY).unwrap();
    p
}

/// The columns of metrics.csv that hold times, which no two runs share.
const TIMED_COLUMNS: [&str; 2] = ["charts/SPS", "time/wall_s"];

/// metrics.csv's rows as (column name, value) pairs, in order.
fn csv_rows(run: &Path) -> Vec<Vec<(String, f64)>> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_string).collect();
    lines.map(|l| header.iter().cloned().zip(l.split(',').map(|v| v.parse().unwrap_or(f64::NAN))).collect()).collect()
}

/// One column of metrics.csv by name.
fn column(run: &Path, key: &str) -> Vec<f64> {
    csv_rows(run).iter().map(|r| r.iter().find(|(k, _)| k == key).unwrap_or_else(|| panic!("no column {key}")).1).collect()
}

#[test]
fn a_short_run_writes_everything_and_a_killed_run_resumes() {
    let dir = scratch("run");
    let cfg = tiny_config(&dir);
    let runs = dir.join("runs");
    let (code, out, err) =
        beltgrasp(&["--config", cfg.to_str().unwrap(), "--seed", "3", "train", "--name", "t", "--runs-dir", runs.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
    assert_eq!(summary["global_step"], 512);
    let run = runs.join("t");
    for f in [
        "config.toml",
        "metrics.csv",
        "learning_curve.png",
        "checkpoints/latest",
        "checkpoints/update-000004/model.safetensors",
        "checkpoints/update-000004/optim.safetensors",
        "checkpoints/update-000004/state.json",
        "checkpoints/update-000002/state.json",
    ] {
        assert!(run.join(f).exists(), "{f} missing");
    }
    let tb: Vec<_> = std::fs::read_dir(run.join("tb")).unwrap().collect();
    assert_eq!(tb.len(), 1);
    assert!(std::fs::metadata(tb[0].as_ref().unwrap().path()).unwrap().len() > 100);
    assert_eq!(column(&run, "update"), vec![1.0, 2.0, 3.0, 4.0]);
    let uninterrupted = learning_columns(&run);
    assert!(run.join("checkpoints/update-000002/episodes.safetensors").exists());

    // A second start without --resume refuses to overwrite the run.
    let (code, _, err) = beltgrasp(&["--config", cfg.to_str().unwrap(), "train", "--name", "t", "--runs-dir", runs.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("--resume"), "{err}");

    // "Kill" after update 4 with the last checkpoint at update 2: drop the
    // newer checkpoint and point latest back; the logs keep updates 3 and 4
    // (and a torn last row), as a killed run leaves them.
    std::fs::remove_dir_all(run.join("checkpoints/update-000004")).unwrap();
    std::fs::write(run.join("checkpoints/latest"), "update-000002").unwrap();
    let mut csv = std::fs::OpenOptions::new().append(true).open(run.join("metrics.csv")).unwrap();
    std::io::Write::write_all(&mut csv, b"640,5,0.5").unwrap();
    drop(csv);
    // The kill also tore a checkpoint write: a staged folder with half a
    // model file and a staged `latest`, of a process that no longer runs.
    let torn = run.join("checkpoints/.update-000004.tmp-2147483646");
    std::fs::create_dir_all(&torn).unwrap();
    let model = std::fs::read(run.join("checkpoints/update-000002/model.safetensors")).unwrap();
    std::fs::write(torn.join("model.safetensors"), &model[..model.len() / 2]).unwrap();
    std::fs::write(run.join("checkpoints/.latest.tmp-2147483646"), "update-0000").unwrap();
    let (code, out, err) = beltgrasp(&[
        "--config",
        cfg.to_str().unwrap(),
        "--seed",
        "3",
        "train",
        "--name",
        "t",
        "--runs-dir",
        runs.to_str().unwrap(),
        "--resume",
    ]);
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
    assert_eq!(summary["global_step"], 512);
    // No update lost or repeated: updates 1..4 exactly once, steps continuous.
    assert_eq!(column(&run, "update"), vec![1.0, 2.0, 3.0, 4.0]);
    assert_eq!(column(&run, "global_step"), vec![128.0, 256.0, 384.0, 512.0]);
    // And the same run: the episodes in flight at update 2 (24 of their 40
    // steps taken) were replayed, so updates 3 and 4 repeat the killed run's
    // rows to the bit, its episodes ending where they ended.
    assert!(same_rows(&learning_columns(&run), &uninterrupted), "{:?}\n{:?}", learning_columns(&run), uninterrupted);
    // TensorBoard holds each step once too: the killed run's steps past the
    // checkpoint were dropped from its event file.
    let tb = beltgrasp::learn::read_scalars(&run.join("tb")).unwrap();
    let steps: Vec<i64> = tb.iter().filter(|(tag, _, _)| tag == "charts/episodes").map(|(_, s, _)| *s).collect();
    assert_eq!(steps, vec![128, 256, 384, 512]);
    // The torn write is gone and its update was written whole.
    let mut left: Vec<String> =
        std::fs::read_dir(run.join("checkpoints")).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    left.sort();
    assert_eq!(left, ["latest", "update-000002", "update-000004"]);
    beltgrasp::learn::load_policy(&run.join("checkpoints/update-000004")).unwrap();

    // Eval reads the checkpoint and reports every rate.
    let (code, out, err) = beltgrasp(&["eval", "--checkpoint", run.to_str().unwrap(), "--episodes", "2", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    for k in ["success_rate", "reach_rate", "pick_place_rate", "collision_rate"] {
        let r = v[k].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&r), "{k} = {r}");
    }
    assert_eq!(v["episodes"], 2);
    // Every scripted-cycle miss follows a reached zone and has a named reason.
    let misses = v["grasp_misses_by_reason"].as_object().expect("grasp_misses_by_reason");
    let known = ["belt", "table", "bin", "object", "other", "not_lifted", "object_lost", "timeout"];
    assert!(misses.keys().all(|k| known.contains(&k.as_str())), "{misses:?}");
    let missed: u64 = misses.values().map(|n| n.as_u64().unwrap()).sum();
    assert!(missed as f64 <= v["reach_rate"].as_f64().unwrap() * 2.0 + 1e-9);
    // Where the zone was entered from: given exactly when it was entered.
    let reached = v["reach_rate"].as_f64().unwrap() > 0.0;
    assert_eq!(v["mean_offset_at_reach_m"].is_array(), reached, "{v}");
    assert_eq!(v["mean_tilt_at_reach_deg"].is_f64(), reached, "{v}");
    if reached {
        let tilt = v["max_tilt_at_reach_deg"].as_f64().unwrap();
        assert!((0.0..=180.0).contains(&tilt), "{tilt}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn same_seed_gives_the_same_training_curve() {
    let dir = scratch("det");
    let cfg = tiny_config(&dir);
    let runs = dir.join("runs");
    for name in ["a", "b"] {
        let (code, _, err) = beltgrasp(&[
            "--config",
            cfg.to_str().unwrap(),
            "--seed",
            "9",
            "train",
            "--name",
            name,
            "--runs-dir",
            runs.to_str().unwrap(),
            "--total-steps",
            "256",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    // Every metric but the times (charts/SPS, time/wall_s) is identical.
    let strip = |rows: Vec<Vec<(String, f64)>>| {
        rows.into_iter()
            .map(|r| r.into_iter().filter(|(k, _)| !TIMED_COLUMNS.contains(&k.as_str())).map(|(k, v)| (k, v.to_bits())).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(csv_rows(&runs.join("a"))), strip(csv_rows(&runs.join("b"))));
    let wa = std::fs::read(runs.join("a/checkpoints/update-000002/model.safetensors")).unwrap();
    let wb = std::fs::read(runs.join("b/checkpoints/update-000002/model.safetensors")).unwrap();
    assert_eq!(wa, wb, "bit-identical weights");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn corrupt_and_mismatched_checkpoints_are_refused_with_a_clear_error() {
    let dir = scratch("bad");
    let cfg = tiny_config(&dir);
    let runs = dir.join("runs");
    let train = ["--config", cfg.to_str().unwrap(), "train", "--name", "c", "--runs-dir", runs.to_str().unwrap(), "--total-steps", "256"];
    let (code, _, err) = beltgrasp(&train);
    assert_eq!(code, 0, "{err}");
    let ck = runs.join("c/checkpoints/update-000002");

    // Truncated weights.
    let model = ck.join("model.safetensors");
    let bytes = std::fs::read(&model).unwrap();
    std::fs::write(&model, &bytes[..bytes.len() / 2]).unwrap();
    let (code, _, err) = beltgrasp(&["eval", "--checkpoint", ck.to_str().unwrap(), "--episodes", "1"]);
    assert_ne!(code, 0);
    assert!(err.contains("model.safetensors") && !err.contains("panicked"), "{err}");
    std::fs::write(&model, &bytes).unwrap();

    // A state.json claiming another network shape.
    let state_path = ck.join("state.json");
    let state = std::fs::read_to_string(&state_path).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&state).unwrap();
    v["shape"]["hidden"] = serde_json::json!(32);
    std::fs::write(&state_path, serde_json::to_string(&v).unwrap()).unwrap();
    let (code, _, err) = beltgrasp(&["eval", "--checkpoint", ck.to_str().unwrap(), "--episodes", "1"]);
    assert_ne!(code, 0);
    assert!(err.contains("shape") || err.contains("size"), "{err}");

    // A corrupt state.json.
    std::fs::write(&state_path, "{ not json").unwrap();
    let (code, _, err) = beltgrasp(&["eval", "--checkpoint", ck.to_str().unwrap(), "--episodes", "1"]);
    assert_ne!(code, 0);
    assert!(err.contains("state.json") && err.contains("corrupt"), "{err}");
    std::fs::write(&state_path, &state).unwrap();

    // A torn record of the episodes in flight stops the resume, naming it.
    let episodes = ck.join("episodes.safetensors");
    let bytes = std::fs::read(&episodes).unwrap();
    std::fs::write(&episodes, &bytes[..bytes.len() / 2]).unwrap();
    let resume = [&train[..], &["--resume"]].concat();
    let (code, _, err) = beltgrasp(&resume);
    assert_ne!(code, 0);
    assert!(err.contains("episodes.safetensors") && err.contains("episodes in flight") && !err.contains("panicked"), "{err}");
    // One action changed (as another machine's physics would take the
    // episode elsewhere): the replay ends elsewhere, is warned of, and the run goes on.
    let file = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> =
        file.tensors().into_iter().map(|(name, t)| (name, t.shape().to_vec(), t.data().to_vec())).collect();
    let env0 = tensors.iter_mut().find(|(name, _, _)| name == "env0").unwrap();
    assert!(env0.1[0] > 0, "env 0 is inside an episode at the checkpoint");
    env0.2[..4].copy_from_slice(&(-0.9f32).to_le_bytes());
    let views: Vec<(String, safetensors::tensor::TensorView)> = tensors
        .iter()
        .map(|(name, shape, data)| {
            (name.clone(), safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), data).unwrap())
        })
        .collect();
    std::fs::write(&episodes, safetensors::serialize(views, &None).unwrap()).unwrap();
    let (code, _, err) = beltgrasp(&resume);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("1 of 4 episodes in flight did not replay to where they stood"), "{err}");
    std::fs::write(&episodes, &bytes).unwrap();
    let (code, _, err) = beltgrasp(&resume);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("warning"), "{err}");

    // Resuming with another seed than the run's.
    let mut other_seed = resume.to_vec();
    other_seed.splice(0..0, ["--seed", "99"]);
    let (code, _, err) = beltgrasp(&other_seed);
    assert_ne!(code, 0);
    assert!(err.contains("started with seed") && err.contains("resume it with seed"), "{err}");

    // Resuming with a config that disagrees with the run's.
    let other = dir.join("other.toml");
    std::fs::write(&other, TINY.replace("epochs = 2", "epochs = 3")).unwrap();
    let (code, _, err) =
        beltgrasp(&["--config", other.to_str().unwrap(), "train", "--name", "c", "--runs-dir", runs.to_str().unwrap(), "--resume"]);
    assert_ne!(code, 0);
    assert!(err.contains("config differs"), "{err}");

    // Not a checkpoint at all.
    let (code, _, err) = beltgrasp(&["eval", "--checkpoint", dir.to_str().unwrap(), "--episodes", "1"]);
    assert_ne!(code, 0);
    assert!(err.contains("not a checkpoint"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_stage_can_start_from_another_runs_weights_and_refuses_a_mismatched_one() {
    let dir = scratch("init");
    let cfg = tiny_config(&dir);
    let runs = dir.join("runs");
    let (code, _, err) = beltgrasp(&[
        "--config",
        cfg.to_str().unwrap(),
        "train",
        "--name",
        "s1",
        "--runs-dir",
        runs.to_str().unwrap(),
        "--total-steps",
        "128",
    ]);
    assert_eq!(code, 0, "{err}");
    let stage2 = dir.join("stage2.toml");
    std::fs::write(&stage2, format!("{TINY}\n[scene]\nobjects = [\"can\", \"carton\"]\nspeed_mps = {{ min = 0.03, max = 0.22 }}\n"))
        .unwrap();
    let init = runs.join("s1");
    // `train --total-steps 128 --init s1` of `cfg` into runs/NAME.
    let train_from_s1 = |cfg: &Path, name: &str| {
        let args = ["--config", cfg.to_str().unwrap(), "train", "--name", name, "--runs-dir", runs.to_str().unwrap()];
        beltgrasp(&[&args[..], &["--total-steps", "128", "--init", init.to_str().unwrap()]].concat())
    };
    let (code, _, err) = train_from_s1(&stage2, "s2");
    assert_eq!(code, 0, "{err}");
    // The off-policy learners have no curriculum transfer: one error, in the CLI's words.
    let sac = ["--config", stage2.to_str().unwrap(), "train", "--name", "sac", "--runs-dir", runs.to_str().unwrap(), "--algo", "sac"];
    let (code, _, err) = beltgrasp(&[&sac[..], &["--total-steps", "128", "--init", init.to_str().unwrap()]].concat());
    assert_ne!(code, 0);
    assert!(err.contains("--init") && err.contains("--algo sac"), "{err}");
    // The transferred run continued the first run's observation statistics:
    // its count is the first run's plus the 128 observations it saw itself.
    let state = |run: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(runs.join(run).join("checkpoints/update-000001/state.json")).unwrap();
        serde_json::from_str(&text).unwrap()
    };
    let count = |run: &str| state(run)["obs_rms"]["count"].as_f64().unwrap();
    assert!((count("s2") - count("s1") - 128.0).abs() < 1e-6, "{} vs {}", count("s2"), count("s1"));
    // With `[ppo] init_obs_count` the loaded statistics count as that many steps.
    let fresh = dir.join("fresh.toml");
    std::fs::write(&fresh, std::fs::read_to_string(&stage2).unwrap().replace("[ppo]\n", "[ppo]\ninit_obs_count = 5.0\n")).unwrap();
    let (code, _, err) = train_from_s1(&fresh, "s5");
    assert_eq!(code, 0, "{err}");
    assert!((count("s5") - 5.0 - 128.0).abs() < 1e-6, "{}", count("s5"));
    // A run that also observes the speed starts from the paper-layout run:
    // the statistics gain a 16th input, its mean the scene's middle speed at first.
    let speed = dir.join("speed.toml");
    let speed_toml = TINY.replace("[env]\n", "[env]\nobservation = \"speed\"\n") + "\n[scene]\nspeed_mps = { min = 0.1, max = 0.1 }\n";
    std::fs::write(&speed, speed_toml).unwrap();
    let (code, _, err) = train_from_s1(&speed, "s4");
    assert_eq!(code, 0, "{err}");
    let v = state("s4");
    let mean: Vec<f64> = v["obs_rms"]["mean"].as_array().unwrap().iter().map(|m| m.as_f64().unwrap()).collect();
    assert_eq!((mean.len(), v["shape"]["obs_dim"].as_i64()), (16, Some(16)));
    assert!((mean[15] - 0.1).abs() < 0.02, "the speed's mean {}", mean[15]);
    // Its policy evaluates on its own layout.
    let (code, out, err) = beltgrasp(&["eval", "--checkpoint", runs.join("s4").to_str().unwrap(), "--episodes", "1", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("success_rate"), "{out}");
    let wider = dir.join("wider.toml");
    std::fs::write(&wider, TINY.replace("[ppo]\n", "[ppo]\nhidden = 32\n")).unwrap();
    let (code, _, err) = train_from_s1(&wider, "s3");
    assert_ne!(code, 0);
    assert!(err.contains("differs") || err.contains("shape"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_second_run_without_a_name_goes_to_a_new_folder() {
    let dir = scratch("auto");
    let cfg = tiny_config(&dir);
    let runs = dir.join("runs");
    for _ in 0..2 {
        let (code, _, err) =
            beltgrasp(&["--config", cfg.to_str().unwrap(), "train", "--runs-dir", runs.to_str().unwrap(), "--total-steps", "128"]);
        assert_eq!(code, 0, "{err}");
    }
    // Named after the config file: tiny, then tiny-2.
    assert!(runs.join("tiny/checkpoints/latest").exists());
    assert!(runs.join("tiny-2/checkpoints/latest").exists());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn twenty_kills_at_random_moments_lose_and_repeat_no_update() {
    use rand::{Rng, SeedableRng};
    let dir = scratch("kills");
    // 200 updates of 256 env steps (more than 20 short lives can finish), a
    // checkpoint after every one, so kills land in start-up, rollouts,
    // updates and checkpoint writes alike.
    let cfg = dir.join("kills.toml");
    let toml = TINY
        .replace("total_steps = 512", "total_steps = 51200")
        .replace("steps_per_update = 128", "steps_per_update = 256")
        .replace("checkpoint_every = 2", "checkpoint_every = 1");
    std::fs::write(&cfg, toml).unwrap();
    let runs = dir.join("runs");
    let run = runs.join("k");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(14);
    let (mut kills, mut starts) = (0, 0);
    loop {
        let mut args = vec!["--config", cfg.to_str().unwrap(), "train", "--name", "k", "--runs-dir", runs.to_str().unwrap()];
        if run.join("checkpoints/latest").exists() {
            args.push("--resume");
        }
        starts += 1;
        assert!(starts < 200, "the run never finished");
        let mut child = Command::new(env!("CARGO_BIN_EXE_beltgrasp"))
            .args(&args)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        if kills < 20 {
            std::thread::sleep(std::time::Duration::from_millis(rng.random_range(100..900)));
            if child.try_wait().unwrap().is_none() {
                child.kill().unwrap(); // SIGKILL
                child.wait().unwrap();
                kills += 1;
                // The checkpoint `latest` names is whole and loads.
                if let Ok(name) = std::fs::read_to_string(run.join("checkpoints/latest")) {
                    beltgrasp::learn::load_policy(&run.join("checkpoints").join(name.trim())).expect("latest loads after a kill");
                }
                continue;
            }
        }
        let out = child.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        break;
    }
    assert_eq!(kills, 20, "every kill landed in a running train");
    // Every update once, in order, in the CSV and in TensorBoard.
    let updates: Vec<f64> = (1..=200).map(f64::from).collect();
    assert_eq!(column(&run, "update"), updates);
    let tb = beltgrasp::learn::read_scalars(&run.join("tb")).unwrap();
    let steps: Vec<i64> = tb.iter().filter(|(tag, _, _)| tag == "charts/episodes").map(|(_, s, _)| *s).collect();
    assert_eq!(steps, (1..=200).map(|u| u * 256).collect::<Vec<i64>>());
    // And it is the run that was never killed, row for row: the weights,
    // statistics, RNG and episodes in flight all came back.
    let (code, _, err) =
        beltgrasp(&["--config", cfg.to_str().unwrap(), "train", "--name", "straight", "--runs-dir", runs.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(same_rows(&learning_columns(&run), &learning_columns(&runs.join("straight"))), "the killed run differs from the straight one");
    // Every checkpoint loads; no temporary is left behind.
    for entry in std::fs::read_dir(run.join("checkpoints")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name == "latest" || name.starts_with("update-"), "left behind: {name}");
        if name != "latest" {
            beltgrasp::learn::load_policy(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn train_into_a_log_file_writes_plain_progress_lines() {
    let dir = scratch("progress");
    let cfg = tiny_config(&dir);
    let runs = dir.join("runs");
    // stderr is a pipe here, not a terminal: the bar draws nothing, the lines come instead.
    let out = Command::new(env!("CARGO_BIN_EXE_beltgrasp"))
        .env("BELTGRASP_PROGRESS_S", "0.05")
        .args(["--config", cfg.to_str().unwrap(), "train", "--name", "p", "--runs-dir", runs.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("[progress] ")).collect();
    assert!(!lines.is_empty() && lines.iter().all(|l| l.contains("/512 (")), "{err}");
    assert!(lines.iter().any(|l| l.contains("steps/s")), "the bar's message is in the line: {lines:?}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_full_disk_stops_the_run_with_a_clear_error_and_keeps_the_last_checkpoint() {
    let dir = scratch("full");
    let cfg = tiny_config(&dir);
    let runs = dir.join("runs");
    let run = runs.join("f");
    let base = ["--config", cfg.to_str().unwrap(), "train", "--name", "f", "--runs-dir", runs.to_str().unwrap()];
    let (code, _, err) = beltgrasp(&base);
    assert_eq!(code, 0, "{err}");
    let latest = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
    // The resumed run may write no file over 64 KiB (`ulimit -f`, with SIGXFSZ
    // ignored so that the write fails with EFBIG as on a full disk, rather than
    // killing the process): the Adam state of its next checkpoint does not fit.
    let mut args: Vec<&str> = base.to_vec();
    args.extend(["--resume", "--total-steps", "1024"]);
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    let script = format!("ulimit -f 64; trap '' XFSZ; exec '{}' {}", env!("CARGO_BIN_EXE_beltgrasp"), quoted.join(" "));
    let out = Command::new("bash").args(["-c", &script]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("safetensors") && err.contains(run.to_str().unwrap()), "one error naming the file: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(std::fs::read_to_string(run.join("checkpoints/latest")).unwrap(), latest, "latest unchanged");
    beltgrasp::learn::load_policy(&run.join("checkpoints").join(latest.trim())).expect("the last good checkpoint loads");
    // With room again the run resumes from it and finishes, its log one run.
    let (code, _, err) = beltgrasp(&args);
    assert_eq!(code, 0, "{err}");
    let updates = column(&run, "update");
    assert!(updates.windows(2).all(|w| w[1] == w[0] + 1.0) && updates[0] == 1.0 && *updates.last().unwrap() == 8.0, "{updates:?}");
    let stale: Vec<_> = std::fs::read_dir(run.join("checkpoints"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n != "latest" && !n.starts_with("update-"))
        .collect();
    assert!(stale.is_empty(), "{stale:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A small off-policy config: 2 envs, learning from step 64, a checkpoint every 128 steps.
const TINY_OFFPOLICY: &str = "[env]\nmax_steps = 40\n\n[offpolicy]\ntotal_steps = 256\nnum_envs = 2\nthreads = 1\nbuffer_size = 300\nbatch_size = 32\nhidden = 32\nlog_every = 64\ncheckpoint_every = 128\n\n[offpolicy.sac]\nlearning_starts = 64\n\n[offpolicy.td3]\nlearning_starts = 64\n\n[offpolicy.ddpg]\nlearning_starts = 64\n";

/// metrics.csv without the columns that hold times.
fn learning_columns(run: &Path) -> Vec<Vec<(String, f64)>> {
    csv_rows(run).into_iter().map(|r| r.into_iter().filter(|(k, _)| !TIMED_COLUMNS.contains(&k.as_str())).collect()).collect()
}

fn same_rows(a: &[Vec<(String, f64)>], b: &[Vec<(String, f64)>]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| x.iter().zip(y).all(|((k1, v1), (k2, v2))| k1 == k2 && (v1 == v2 || (v1.is_nan() && v2.is_nan()))))
}

#[test]
fn sac_td3_and_ddpg_train_checkpoint_with_their_buffer_resume_exactly_and_evaluate() {
    let dir = scratch("offpolicy");
    let cfg = dir.join("off.toml");
    std::fs::write(&cfg, TINY_OFFPOLICY).unwrap();
    let runs = dir.join("runs");
    let train = |algo: &str, name: &str, extra: &[&str]| {
        let mut args = vec![
            "--config",
            cfg.to_str().unwrap(),
            "--seed",
            "5",
            "train",
            "--algo",
            algo,
            "--name",
            name,
            "--runs-dir",
            runs.to_str().unwrap(),
        ];
        args.extend(extra);
        let (code, out, err) = beltgrasp(&args);
        assert_eq!(code, 0, "{algo} {extra:?}: {err}");
        out
    };
    for algo in ["sac", "td3", "ddpg"] {
        // Straight through to 384 steps, and to 256 then resumed to 384.
        train(algo, &format!("{algo}-straight"), &["--total-steps", "384"]);
        let out = train(algo, algo, &[]);
        let summary: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
        assert_eq!(summary["global_step"], 256, "{algo}");
        let run = runs.join(algo);
        // Checkpoints at 128 and 256 steps; the buffer only in the latest.
        for f in [
            "config.toml",
            "learning_curve.png",
            "checkpoints/step-0000000128/model.safetensors",
            "checkpoints/step-0000000256/replay.safetensors",
        ] {
            assert!(run.join(f).exists(), "{algo}: {f} missing");
        }
        assert!(!run.join("checkpoints/step-0000000128/replay.safetensors").exists(), "{algo}: an older buffer stayed");
        let state: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(run.join("checkpoints/step-0000000256/state.json")).unwrap()).unwrap();
        assert_eq!(state["algo"], algo);
        // 192 steps after learning starts, one gradient step each.
        assert_eq!(state["offpolicy"]["critic_updates"], 192, "{algo}");
        assert_eq!(column(&run, "update"), vec![1.0, 2.0, 3.0, 4.0]);
        let q = column(&run, "losses/qf1_values");
        assert!(q[0].is_nan() && q[1..].iter().all(|v| v.is_finite()), "{algo}: Q logged once learning starts: {q:?}");
        let alpha = column(&run, "losses/alpha");
        assert_eq!(alpha.iter().all(|a| a.is_finite()), algo == "sac", "{algo}: {alpha:?}");

        train(algo, algo, &["--resume", "--total-steps", "384"]);
        assert!(
            same_rows(&learning_columns(&run), &learning_columns(&runs.join(format!("{algo}-straight")))),
            "{algo}: the resumed run's metrics differ from the straight run's"
        );

        // eval acts through the actor of the checkpoint.
        let (code, out, err) =
            beltgrasp(&["eval", "--checkpoint", run.to_str().unwrap(), "--episodes", "2", "--perception", "oracle", "--json"]);
        assert_eq!(code, 0, "{algo}: {err}");
        let report: serde_json::Value = serde_json::from_str(out.trim().lines().last().unwrap()).unwrap();
        assert_eq!(report["episodes"], 2);
        let (code, _, err) = beltgrasp(&["eval", "--checkpoint", run.to_str().unwrap(), "--episodes", "1", "--stochastic"]);
        if algo == "sac" {
            assert_ne!(code, 0);
            assert!(err.contains("stochastic") && err.contains("SAC"), "{err}");
        } else {
            assert_eq!(code, 0, "{algo}: {err}");
        }
    }
    // A run resumed under another learner is refused by name.
    let (code, _, err) = beltgrasp(&[
        "--config",
        cfg.to_str().unwrap(),
        "train",
        "--algo",
        "td3",
        "--name",
        "sac",
        "--runs-dir",
        runs.to_str().unwrap(),
        "--resume",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("config differs") || err.contains("not a td3 checkpoint"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reproduce_fig14_trains_each_learner_over_its_seeds_once_and_draws_their_bands() {
    let dir = scratch("fig14");
    let cfg = dir.join("fig14.toml");
    let toml = format!("{TINY}\n{}", TINY_OFFPOLICY.replace("[env]\nmax_steps = 40\n", "").replace("log_every = 64", "log_every = 128"));
    std::fs::write(&cfg, toml).unwrap();
    let out = dir.join("out");
    let args = [
        "--config",
        cfg.to_str().unwrap(),
        "reproduce",
        "fig14",
        "--seeds",
        "2",
        "--steps",
        "512",
        "--algos",
        "ppo,ddpg",
        "--eval-episodes",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ];
    let (code, stdout, err) = beltgrasp(&args);
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(stdout.trim().lines().last().unwrap()).unwrap();
    let arms = report["arms"].as_array().unwrap();
    assert_eq!(arms.iter().map(|a| a["arm"].as_str().unwrap()).collect::<Vec<_>>(), ["ppo", "ddpg"]);
    for a in arms {
        assert_eq!(a["seeds"], serde_json::json!([0, 1]));
        assert!(a["wall_s"].as_f64().unwrap() > 0.0 && a["paper_wall_s"].as_f64().unwrap() > 3600.0, "{a}");
        // Each seed's run evaluated on 2 held-out episodes, on the policy's mean and with its noise.
        for key in ["eval_success", "eval_stochastic_success"] {
            let evals = a[key].as_array().unwrap();
            assert_eq!(evals.len(), 2, "{key}: {a}");
            assert!(evals.iter().all(|v| [0.0, 0.5, 1.0].contains(&v.as_f64().unwrap())), "{key}: {a}");
        }
        let band = &a["by_steps"];
        let (lo, mean, hi) = (band["lo"].as_array().unwrap(), band["mean"].as_array().unwrap(), band["hi"].as_array().unwrap());
        assert!(!mean.is_empty(), "{a}");
        for k in 0..mean.len() {
            assert!(lo[k].as_f64() <= mean[k].as_f64() && mean[k].as_f64() <= hi[k].as_f64(), "{a}");
        }
    }
    for f in [
        "fig14.csv",
        "fig14.json",
        "fig14.md",
        "fig14.png",
        "runs/ppo-seed0/metrics.csv",
        "runs/ddpg-seed1/checkpoints/latest",
        "runs/ddpg-seed1/eval-2-seed1000003.json",
        "runs/ddpg-seed1/eval-2-seed1000003-stochastic.json",
        "finished/ppo-seed0/run.json",
        "finished/ppo-seed0/metrics.csv",
        "finished/ddpg-seed1/eval-2-seed1000003.json",
        "finished/ddpg-seed1/eval-2-seed1000003-stochastic.json",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // The same runs two at a time (--jobs 2): each run is the same run, so the report is too.
    let side_by_side = dir.join("side-by-side");
    let mut jobs: Vec<&str> = args.to_vec();
    jobs[13] = side_by_side.to_str().unwrap();
    jobs.extend(["--jobs", "2"]);
    let (code, stdout, err) = beltgrasp(&jobs);
    assert_eq!(code, 0, "{err}");
    let parallel: serde_json::Value = serde_json::from_str(stdout.trim().lines().last().unwrap()).unwrap();
    for arm in 0..2 {
        for key in ["seeds", "final_success", "eval_success", "eval_stochastic_success", "by_steps"] {
            assert_eq!(parallel["arms"][arm][key], report["arms"][arm][key], "arm {arm}, {key}");
        }
    }
    // A finished run trained on to more steps is evaluated again, on its new last checkpoint.
    let mut longer: Vec<&str> = jobs[..14].to_vec();
    (longer[5], longer[7], longer[9]) = ("1", "768", "ddpg");
    let (code, _, err) = beltgrasp(&longer);
    assert_eq!(code, 0, "{err}");
    let run = side_by_side.join("runs/ddpg-seed0");
    let latest = std::fs::read_to_string(run.join("checkpoints/latest")).unwrap();
    for file in ["eval-2-seed1000003.json", "eval-2-seed1000003-stochastic.json"] {
        let eval: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(run.join(file)).unwrap()).unwrap();
        assert!(eval["checkpoint"].as_str().unwrap().ends_with(latest.trim()), "{file}: {eval} is not of {latest}");
    }
    // Again: every run is finished, so nothing trains and the report is the same.
    let before = std::fs::metadata(out.join("runs/ddpg-seed1/metrics.csv")).unwrap().modified().unwrap();
    let (code, again, err) = beltgrasp(&args);
    assert_eq!(code, 0, "{err}");
    assert_eq!(std::fs::metadata(out.join("runs/ddpg-seed1/metrics.csv")).unwrap().modified().unwrap(), before);
    let again: serde_json::Value = serde_json::from_str(again.trim().lines().last().unwrap()).unwrap();
    assert_eq!(again["arms"][1]["final_success"], report["arms"][1]["final_success"]);
    // --report-only with a third seed asked for: the two finished seeds, nothing trained.
    let mut report_only: Vec<&str> = args.to_vec();
    report_only[5] = "3";
    report_only.push("--report-only");
    let (code, stdout, err) = beltgrasp(&report_only);
    assert_eq!(code, 0, "{err}");
    let partial: serde_json::Value = serde_json::from_str(stdout.trim().lines().last().unwrap()).unwrap();
    assert_eq!(partial["arms"][0]["seeds"], serde_json::json!([0, 1]), "{partial}");
    assert!(!out.join("runs/ppo-seed2").exists());
    // The runs' folders gone (another machine), their records alone give the same report.
    std::fs::remove_dir_all(out.join("runs")).unwrap();
    let (code, recorded, err) = beltgrasp(&report_only);
    assert_eq!(code, 0, "{err}");
    let recorded: serde_json::Value = serde_json::from_str(recorded.trim().lines().last().unwrap()).unwrap();
    for key in ["seeds", "final_success", "eval_success", "eval_stochastic_success", "by_steps"] {
        assert_eq!(recorded["arms"][1][key], report["arms"][1][key], "{key}");
    }
    assert!(!out.join("runs").exists(), "a recorded run was trained again");
    // A record of another length is not this experiment's: with --steps 256 nothing is finished.
    let mut shorter = report_only.clone();
    shorter[7] = "256";
    let (code, _, err) = beltgrasp(&shorter);
    assert_ne!(code, 0);
    assert!(err.contains("no finished run"), "{err}");
    // Nothing finished: one error naming the runs folder.
    let empty = dir.join("empty");
    let mut none: Vec<&str> = args.to_vec();
    none[13] = empty.to_str().unwrap();
    none.push("--report-only");
    let (code, _, err) = beltgrasp(&none);
    assert_ne!(code, 0);
    assert!(err.contains("no finished run") && err.contains("empty"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reproduce_fig16_adds_the_reward_terms_one_by_one_and_names_an_unknown_arm() {
    let dir = scratch("fig16");
    let cfg = tiny_config(&dir);
    let out = dir.join("out");
    let base = ["--config", cfg.to_str().unwrap(), "reproduce", "fig16", "--seeds", "1", "--steps", "256", "--eval-episodes", "1"];
    let (code, _, err) = beltgrasp(&[&base[..], &["--arms", "base,dist,bonus", "--out", out.to_str().unwrap()]].concat());
    assert_ne!(code, 0);
    assert!(err.contains("unknown arm \"bonus\"") && err.contains("t_left"), "{err}");
    let (code, stdout, err) = beltgrasp(&[&base[..], &["--arms", "base,curriculum", "--out", out.to_str().unwrap(), "--json"]].concat());
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(stdout.trim().lines().last().unwrap()).unwrap();
    assert_eq!(report["arms"].as_array().unwrap().len(), 2);
    // Table A1 times Fig. 14's runs only.
    assert!(report["arms"][0]["paper_wall_s"].is_null(), "{report}");
    // The base arm pays success and collision only; the curriculum arm all of Eq. 14, from Stage 1.
    let config = |arm: &str| std::fs::read_to_string(out.join(format!("runs/{arm}-seed0/config.toml"))).unwrap();
    let (b, c) = (config("base"), config("curriculum"));
    assert!(b.contains("distance = false") && b.contains("time_bonus = false") && b.contains("objects = [\"carton\"]"), "{b}");
    assert!(c.contains("distance = true") && c.contains("time_bonus = true"), "{c}");
    let command = std::fs::read_to_string(out.join("runs/curriculum-seed0/command.txt")).unwrap();
    assert!(command.contains("arm curriculum"), "{command}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reproduce_fig15_restarts_the_stage1_statistics_count_in_its_third_arm_and_names_an_unknown_arm() {
    let dir = scratch("fig15");
    let cfg = tiny_config(&dir);
    let out = dir.join("out");
    let base = ["--config", cfg.to_str().unwrap(), "reproduce", "fig15", "--seeds", "1", "--steps", "128", "--eval-episodes", "1"];
    let (code, _, err) = beltgrasp(&[&base[..], &["--arms", "from-stage1,warm", "--out", out.to_str().unwrap()]].concat());
    assert_ne!(code, 0);
    assert!(err.contains("unknown arm \"warm\"") && err.contains("from-stage1-fresh-stats"), "{err}");
    let arms = "from-stage1,from-stage1-fresh-stats";
    let (code, _, err) = beltgrasp(&[&base[..], &["--arms", arms, "--out", out.to_str().unwrap(), "--json"]].concat());
    assert_eq!(code, 0, "{err}");
    let count = |arm: &str| -> f64 {
        let text = std::fs::read_to_string(out.join(format!("runs/{arm}-seed0/checkpoints/update-000001/state.json"))).unwrap();
        serde_json::from_str::<serde_json::Value>(&text).unwrap()["obs_rms"]["count"].as_f64().unwrap()
    };
    // models/stage1's million steps of statistics carried on, or counted as one update's batch (128 here).
    assert!(count("from-stage1") > 1e6, "{}", count("from-stage1"));
    assert!((count("from-stage1-fresh-stats") - 128.0 - 128.0).abs() < 1e-6, "{}", count("from-stage1-fresh-stats"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn reproduce_physics_trains_under_cheaper_physics_and_evaluates_under_the_configs() {
    let dir = scratch("physics");
    let cfg = tiny_config(&dir);
    let out = dir.join("out");
    let base = ["--config", cfg.to_str().unwrap(), "reproduce", "physics", "--seeds", "1", "--steps", "256", "--eval-episodes", "1"];
    for (settings, needle) in [("parity,it0", "\"it0\""), ("dt100", "whole number"), ("fast", "not itN")] {
        let (code, _, err) = beltgrasp(&[&base[..], &["--settings", settings, "--out", out.to_str().unwrap()]].concat());
        assert_ne!(code, 0, "{settings}");
        assert!(err.contains(needle) && !err.contains("panicked"), "{settings}: {err}");
    }
    let (code, stdout, err) =
        beltgrasp(&[&base[..], &["--settings", "parity,dt120-it10", "--out", out.to_str().unwrap(), "--json"]].concat());
    assert_eq!(code, 0, "{err}");
    let report: serde_json::Value = serde_json::from_str(stdout.trim().lines().last().unwrap()).unwrap();
    assert_eq!(report["arms"].as_array().unwrap().len(), 2);
    // The cheap arm trains at half the steps per action with 10 iterations, the control period kept.
    let config = std::fs::read_to_string(out.join("runs/dt120-it10-seed0/config.toml")).unwrap();
    assert!(config.contains("solver_iterations = 10") && config.contains("substeps = 2"), "{config}");
    // Its evaluation ran the config's physics at the policy's control period: 40 actions of 1/60 s
    // (4 steps of 1/240 s each, not 2) before the truncation.
    let eval: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("runs/dt120-it10-seed0/eval-1-seed1000003.json")).unwrap()).unwrap();
    let failure = &eval["failures"][0];
    assert_eq!(failure["what"], "truncated", "{eval}");
    assert!((failure["time_s"].as_f64().unwrap() - 40.0 / 60.0).abs() < 1e-9, "{eval}");
    // The trade-off: each setting benched in turn, against its runs' evaluation under parity.
    let bench = ["--settings", "parity,dt120-it10", "--out", out.to_str().unwrap(), "--report-only", "--json"];
    let (code, stdout, err) = beltgrasp(&[&base[..], &bench[..], &["--bench-rounds", "2", "--bench-updates", "2"]].concat());
    assert_eq!(code, 0, "{err}");
    let both: serde_json::Value = serde_json::from_str(stdout.trim().lines().last().unwrap()).unwrap();
    assert_eq!(both["arms"], report["arms"], "--report-only gives the same report");
    let points = both["tradeoff"]["points"].as_array().unwrap();
    assert_eq!(points.iter().map(|p| p["setting"].as_str().unwrap()).collect::<Vec<_>>(), ["parity", "dt120-it10"]);
    for (p, arm) in points.iter().zip(report["arms"].as_array().unwrap()) {
        let rounds = p["env_steps_per_s"].as_array().unwrap();
        assert_eq!(rounds.len(), 2, "{p}");
        assert!(rounds.iter().all(|v| v.as_f64().unwrap() > 0.0), "{p}");
        assert_eq!(p["eval_success"], arm["eval_success"], "{p}");
    }
    assert_eq!(points[0]["over_parity"], 1.0);
    for f in ["tradeoff.json", "tradeoff.md", "tradeoff.png", "physics.md"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    let (code, _, err) = beltgrasp(&[&base[..], &bench[..], &["--bench-rounds", "101"]].concat());
    assert_ne!(code, 0);
    assert!(err.contains("--bench-rounds"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

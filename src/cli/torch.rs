//! The handlers of the commands (and the parts of commands) that need
//! libtorch: the learner, the detector, the calibration. Built with the
//! `torch` feature only; a build without it has torch_absent.rs in this
//! file's place, which hands these command lines to the torch build.
use beltgrasp::app::calibrate::{calibrate as run_calibration, CalibrateOptions, CalibrateOptionsError, MIN_FIT, MIN_INSTANCES, MIN_POSES};
use beltgrasp::app::detector::{detect_images, train_detector as run_detector_training, DetectorTask, TrainDetectorOptions};
use beltgrasp::app::train::{train as run_training, TrainOptions};
use beltgrasp::learn::UpdateStats;
use beltgrasp::localize::Method;

use std::path::PathBuf;

use beltgrasp::app::bench;

use super::bench::BenchCommand;
use super::camera::{CalibrateArgs, DetectArgs, MethodArg, TaskArg, TrainDetectorArgs};
use super::reproduce::ReproduceCommand;
use super::train::TrainArgs;
use super::{print_json, Context};

/// This is the torch build: every command runs here.
pub fn hand_off() -> anyhow::Result<()> {
    Ok(())
}

// ---- train ----

/// A run that cannot start as asked, said in the words of the flags that ask.
fn train_error_in_flag_words(e: anyhow::Error) -> anyhow::Error {
    use beltgrasp::app::train::RunError;
    match e.downcast_ref::<RunError>() {
        Some(RunError::BadName { name }) => anyhow::anyhow!("--name {name:?}: a run name is one plain folder name"),
        Some(RunError::NothingToResume { dir }) => anyhow::anyhow!("--resume: {} has no checkpoint to resume from", dir.display()),
        Some(RunError::RunExists { dir }) => {
            anyhow::anyhow!("{} already holds a run: pass --resume to continue it or --name for a new one", dir.display())
        }
        Some(RunError::ResumeAndInit) => anyhow::anyhow!("--resume and --init exclude each other"),
        None => match e.downcast_ref::<beltgrasp::learn::TrainError>() {
            Some(beltgrasp::learn::TrainError::InitNeedsPpo { algo }) => {
                anyhow::anyhow!("--init (a PPO curriculum transfer) is not available for --algo {}", algo.name())
            }
            _ => e,
        },
    }
}

pub fn train(cx: &Context, a: &TrainArgs) -> anyhow::Result<()> {
    let opts = TrainOptions {
        name: a.name.clone(),
        runs_dir: a.runs_dir.clone(),
        resume: a.resume,
        init: a.init.clone(),
        algo: a.algo,
        total_steps: a.total_steps,
        noise_model: a.noise_model.clone(),
        noise_floor_m: a.noise_floor_m,
        latency_s: a.latency_ms / 1e3,
        track: a.track,
        config_path: cx.config_path.clone(),
        command_line: std::env::args().collect::<Vec<_>>().join(" "),
        seed: cx.seed,
    };
    let mut config = cx.config.clone();
    config.algo = a.algo.unwrap_or(config.algo);
    let total = a.total_steps.unwrap_or(beltgrasp::app::train::total_steps(&config));
    let bar = cx.progress(total, "{bar:32} {pos:>9}/{len} steps  {msg}  {elapsed} (eta {eta})", false);
    let mut smoothed: Option<f64> = None;
    let mut on_update = |s: &UpdateStats| {
        bar.set_position(s.global_step.min(total));
        if s.success_rate.is_finite() {
            smoothed = Some(smoothed.map_or(s.success_rate, |m| 0.8 * m + 0.2 * s.success_rate));
        }
        bar.set_message(format!("{:>6.0} steps/s  success {:>5.1}%", s.sps, 100.0 * smoothed.unwrap_or(0.0)));
        if cx.verbose {
            bar.suspend(|| {
                eprintln!(
                    "update {}/{}: {} steps, {:.0} steps/s, success {:.3}, collisions {:.3}, return {:.2}, {} episodes, \
                     value loss {:.4}, policy loss {:.4}, entropy {:.3}, kl {:.4}",
                    s.update,
                    s.num_updates,
                    s.global_step,
                    s.sps,
                    s.success_rate,
                    s.collision_rate,
                    s.episodic_return,
                    s.episodes,
                    s.value_loss,
                    s.policy_loss,
                    s.entropy,
                    s.approx_kl
                )
            });
        }
    };
    let report = run_training(&cx.config, &opts, &mut on_update).map_err(train_error_in_flag_words)?;
    bar.finish();
    print_json(&report, true)
}

// ---- detect, train-detector, calibrate ----

pub fn detect(a: &DetectArgs) -> anyhow::Result<()> {
    if a.json {
        let mut images = Vec::new();
        detect_images(&a.detector, a.conf, a.iou, &a.images, |line| images.push(line))?;
        return print_json(&images, true);
    }
    detect_images(&a.detector, a.conf, a.iou, &a.images, |line| println!("{line}"))
}

pub fn train_detector(cx: &Context, a: &TrainDetectorArgs) -> anyhow::Result<()> {
    let task = match a.task {
        TaskArg::Obb => DetectorTask::Obb,
        TaskArg::Detect => DetectorTask::Detect,
    };
    run_detector_training(&TrainDetectorOptions {
        dataset: a.dataset.clone(),
        out: a.out.clone(),
        task,
        imgsz: a.imgsz,
        epochs: a.epochs,
        batch: a.batch,
        threads: a.threads,
        resume: a.resume,
        seed: cx.seed,
    })
}

pub fn calibrate(cx: &Context, a: &CalibrateArgs) -> anyhow::Result<()> {
    let panda = beltgrasp::app::load_panda(&cx.config)?;
    let frames = (a.instances + a.yaw_instances) as u64;
    let bar = cx.progress(frames, "{bar:40} {pos}/{len} study frames  {elapsed} (eta {eta})", a.json);
    let on_frame = || bar.inc(1);
    let opts = CalibrateOptions {
        out: &a.out,
        detector: &a.detector,
        instances: a.instances,
        fit: a.fit,
        poses: a.poses,
        yaw_instances: a.yaw_instances,
        method: match a.method {
            MethodArg::SurfaceFit => Method::SurfaceFit,
            MethodArg::BoxMedian => Method::BoxMedian,
        },
        seed: cx.seed,
        overwrite: a.overwrite,
        on_frame: &on_frame,
    };
    let report = run_calibration(&cx.config, &panda, &opts);
    bar.finish();
    print_json(&report.map_err(calibrate_error_in_flag_words)?, a.json)
}

/// Calibration options the app refuses, said in the words of the flags that set them.
fn calibrate_error_in_flag_words(e: anyhow::Error) -> anyhow::Error {
    match e.downcast_ref::<CalibrateOptionsError>() {
        Some(CalibrateOptionsError::StudySize { instances, fit }) => {
            anyhow::anyhow!("--instances must be >= {MIN_INSTANCES} and --fit in [{MIN_FIT}, instances), got {instances} and {fit}")
        }
        Some(CalibrateOptionsError::TooFewPoses(poses)) => anyhow::anyhow!("--poses must be at least {MIN_POSES}, got {poses}"),
        Some(CalibrateOptionsError::OutExists(out)) => anyhow::anyhow!("{}: exists (pass --overwrite to replace it)", out.display()),
        None => e,
    }
}

// ---- bench env, ppo, offpolicy, perception ----

/// The benches of the learner and the camera pipeline (bench.rs runs the others).
pub fn bench(cx: &Context, command: BenchCommand) -> anyhow::Result<()> {
    let (config, seed) = (&cx.config, cx.seed);
    match command {
        BenchCommand::Env(a) => {
            let opts = bench::EnvBenchOptions { envs: a.vec.envs, threads: a.vec.threads, steps: a.steps, substeps: a.vec.substeps };
            print_json(&bench::env(config, seed, &opts)?, a.json)
        }
        BenchCommand::Ppo(a) => {
            let opts = bench::PpoBenchOptions { envs: a.vec.envs, threads: a.vec.threads, updates: a.updates, substeps: a.vec.substeps };
            print_json(&bench::ppo(config, seed, &opts)?, a.json)
        }
        BenchCommand::Offpolicy(a) => {
            let opts = bench::OffPolicyBenchOptions {
                algos: a.algos,
                steps: a.steps,
                warmup: a.warmup,
                envs: a.envs,
                threads: a.threads,
                replay_ratio: a.replay_ratio,
            };
            print_json(&bench::offpolicy(config, seed, &opts)?, a.json)
        }
        BenchCommand::Perception(a) => {
            let opts = bench::PerceptionBenchOptions {
                frames: a.frames,
                detector: a.detector,
                calibration: a.calibration,
                checkpoint: a.checkpoint,
                torch_threads: a.torch_threads,
                pipeline_episodes: a.pipeline_episodes,
                detect_every: a.detect_every,
            };
            print_json(&bench::perception(config, seed, &opts)?, a.json)
        }
        _ => unreachable!("bench.rs runs the benches that need no libtorch"),
    }
}

// ---- reproduce fig14, fig15, fig16, physics ----

/// `reproduce fig14|fig15|fig16`: the experiment's arms over the seeds.
pub fn experiment(cx: &Context, command: &ReproduceCommand) -> anyhow::Result<()> {
    use beltgrasp::app::arms::{self, Experiment};
    use beltgrasp::app::learning::{self, ExperimentOptions};
    let (experiment, a, arms) = match command {
        ReproduceCommand::Fig14(f) => (Experiment::Fig14, &f.common, arms::fig14_arms(&cx.config, &f.algos)),
        ReproduceCommand::Fig15(f) => (Experiment::Fig15, &f.common, arms::fig15_arms(&cx.config, &f.init, &f.arms)),
        ReproduceCommand::Fig16(f) => (Experiment::Fig16, &f.common, arms::fig16_arms(&cx.config, &f.init, &f.arms)),
        ReproduceCommand::Physics(f) => (Experiment::Physics, &f.common, arms::physics_arms(&cx.config, &f.settings)?),
        _ => unreachable!("a learning experiment"),
    };
    let seeds: Vec<u64> = (0..a.seeds as u64).map(|k| cx.seed + k).collect();
    let runs = (arms.len() * a.seeds) as u64;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("results").join(experiment.name()));
    let opts = ExperimentOptions {
        experiment,
        arms,
        seeds,
        steps: a.steps,
        out,
        grid_points: 50,
        eval_episodes: a.eval_episodes,
        report_only: a.report_only,
        jobs: a.jobs,
    };
    let bar = cx.progress(runs * a.steps, "{bar:40} {pos}/{len} env steps  {msg}  {elapsed} (eta {eta})", a.json);
    // Each run's env steps so far (the runs in flight report from their own threads).
    let steps = std::sync::Mutex::new(std::collections::BTreeMap::<String, u64>::new());
    let report = learning::run(&opts, &|name, _, s| {
        let mut steps = steps.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        steps.insert(name.to_string(), s.global_step.min(a.steps));
        bar.set_position(steps.values().sum());
        bar.set_message(format!("{name}: success {:.2}", s.success_rate));
    })?;
    bar.finish();
    // The physics experiment's trade-off: its settings benched after the report.
    let tradeoff = match command {
        ReproduceCommand::Physics(f) if f.bench_rounds > 0 => {
            let bench = beltgrasp::app::bench::PpoBenchOptions { envs: 16, threads: 2, updates: f.bench_updates, substeps: None };
            let t = beltgrasp::app::tradeoff::measure(&opts.arms, &report, cx.seed, f.bench_rounds, &bench)?;
            beltgrasp::app::tradeoff::write(&t, &report.out)?;
            Some(t)
        }
        _ => None,
    };
    if a.json {
        let mut json = serde_json::to_value(&report)?;
        if let Some(t) = tradeoff {
            json["tradeoff"] = serde_json::to_value(t)?;
        }
        return print_json(&json, true);
    }
    print!("{}", learning::markdown(&report));
    if let Some(t) = &tradeoff {
        print!("\n{}", beltgrasp::app::tradeoff::markdown(t));
    }
    cx.info(format_args!("Written: {}", report.out.display()));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibration_options_that_cannot_run_are_refused_in_the_flags_words() {
        let e = calibrate_error_in_flag_words(CalibrateOptionsError::StudySize { instances: 10, fit: 10 }.into()).to_string();
        assert_eq!(e, "--instances must be >= 8 and --fit in [4, instances), got 10 and 10");
        let e = calibrate_error_in_flag_words(CalibrateOptionsError::TooFewPoses(3).into()).to_string();
        assert_eq!(e, "--poses must be at least 4, got 3");
        let e = calibrate_error_in_flag_words(CalibrateOptionsError::OutExists(PathBuf::from("runs/cal")).into()).to_string();
        assert_eq!(e, "runs/cal: exists (pass --overwrite to replace it)");
        assert_eq!(calibrate_error_in_flag_words(anyhow::anyhow!("other")).to_string(), "other");
    }
}

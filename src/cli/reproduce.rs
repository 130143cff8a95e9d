//! `beltgrasp reproduce table4|table5|fig14`: PAPER.md's evaluation tables,
//! each row an evaluation through the camera pipeline by default, and its
//! learning experiments, each arm trained over several seeds; printed beside
//! the paper's figures and written to --out.
use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};

use beltgrasp::app::arms::{Fig15Arm, Fig16Arm, PhysicsSetting};
use beltgrasp::app::eval::PerceptionMode;
use beltgrasp::app::reproduce::{markdown, run_rows, table4_rows, table5_rows, ReproduceOptions, Row, VibrationReading};
use beltgrasp::scene::ObjectKind;

use super::eval::PerceptionArg;
use super::pipeline::PipelineArgs;
use super::values::{count, fig15_arm, fig16_arm, number_in, object, object_checkpoint, physics_setting, speed_bins, SpeedBins};
use super::{print_json, set_lp_threads, Context};

#[derive(Debug, Subcommand)]
pub enum ReproduceCommand {
    /// The paper's Table 4: success per object and belt-speed bin.
    Table4(Table4Args),
    /// The paper's Table 5: the robustness rows (vibration, occlusion, compensation removed,
    /// other objects), soda can at 0.05-0.07 m/s unless the row says otherwise.
    Table5(Table5Args),
    /// The paper's Fig. 14 and Table A1: PPO, SAC, TD3 and DDPG on Stage 1 over several seeds,
    /// success against env steps and wall-clock (mean, 95 % bootstrap CI), their times beside the paper's.
    Fig14(Fig14Args),
    /// The paper's Fig. 15: Stage 2 learning from the Stage 1 checkpoint against from scratch, over seeds.
    Fig15(Fig15Args),
    /// The paper's Fig. 16: the reward terms and the curriculum added one by one on the carton at
    /// 0.05-0.07 m/s (and the tilt term beside them), over seeds, each run evaluated at its end.
    Fig16(Fig16Args),
    /// Training under cheaper physics (fewer solver iterations, longer time steps) on the config's
    /// stage, each run evaluated under the config's own physics (PyBullet's): what each setting
    /// saves in env steps/s against what its policies keep of their success.
    Physics(PhysicsArgs),
}

/// What the learning experiments take.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Seeds per arm (the global --seed and the ones after it).
    #[arg(long, default_value_t = 3, value_parser = count(1..=100))]
    pub(super) seeds: usize,
    /// Env steps per run.
    #[arg(long, default_value_t = 1_000_000, value_parser = clap::value_parser!(u64).range(1..=1_000_000_000))]
    pub(super) steps: u64,
    /// Output folder: runs/ (one resumable run per arm and seed), finished/ (each finished run's
    /// curve and evaluations, all a later report needs: commit it) and <figure>.csv, .json, .md,
    /// .png (default results/<figure>).
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    /// Held-out episodes each finished run is evaluated on (`eval`, seed 1000003; 0: none).
    #[arg(long, default_value_t = 100, value_parser = count(0..=100_000))]
    pub(super) eval_episodes: usize,
    /// Print one JSON line instead of the table.
    #[arg(long)]
    pub(super) json: bool,
    /// Train nothing: report the runs already finished under --out (arms with none are left out;
    /// a finished run not yet evaluated is evaluated).
    #[arg(long)]
    pub(super) report_only: bool,
    /// Runs trained side by side, each on the threads its config gives it (`[ppo] threads`,
    /// `[offpolicy] threads`); the runs and their reports are the same as one at a time. On two
    /// cores two one-thread TD3 runs side by side took 25 s where one after the other took 47.
    #[arg(long, default_value_t = 1, value_parser = count(1..=64))]
    pub(super) jobs: usize,
}

#[derive(Debug, Args)]
pub struct Fig14Args {
    #[command(flatten)]
    pub(super) common: ExperimentArgs,
    /// The learners, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "ppo,sac,td3,ddpg")]
    pub(super) algos: Vec<beltgrasp::rl::Algo>,
}

#[derive(Debug, Args)]
pub struct Fig15Args {
    #[command(flatten)]
    pub(super) common: ExperimentArgs,
    /// The Stage 1 checkpoint the transfer starts from.
    #[arg(long, default_value = "models/stage1")]
    pub(super) init: PathBuf,
    /// The arms, comma-separated: from-stage1, from-scratch, from-stage1-fresh-stats.
    #[arg(long, value_delimiter = ',', default_value = "from-stage1,from-scratch,from-stage1-fresh-stats", value_parser = fig15_arm)]
    pub(super) arms: Vec<Fig15Arm>,
}

#[derive(Debug, Args)]
pub struct Fig16Args {
    #[command(flatten)]
    pub(super) common: ExperimentArgs,
    /// The Stage 1 checkpoint of the curriculum arm.
    #[arg(long, default_value = "models/stage1")]
    pub(super) init: PathBuf,
    /// The arms, comma-separated: base, dist, align, t_left, curriculum, tilt.
    #[arg(long, value_delimiter = ',', default_value = "base,dist,align,t_left,curriculum,tilt", value_parser = fig16_arm)]
    pub(super) arms: Vec<Fig16Arm>,
}

#[derive(Debug, Args)]
pub struct PhysicsArgs {
    #[command(flatten)]
    pub(super) common: ExperimentArgs,
    /// The settings, comma-separated: parity, or parts joined by '-': itN (solver iterations),
    /// dtN (time step 1/N s, the control period kept), resE (residual threshold 1e-E), kp (the
    /// motors' position gains rescaled to keep parity's response per second at another step).
    #[arg(long, value_delimiter = ',', default_value = "parity,it20,it10,it5,dt120,dt120-it10", value_parser = physics_setting)]
    pub(super) settings: Vec<PhysicsSetting>,
    /// After the report, `bench ppo` (16 envs, 2 threads) of every setting, the settings in turn
    /// over this many rounds (run it on an otherwise idle machine, e.g. with --report-only), and
    /// tradeoff.json, .md and .png under --out: each setting's median env steps/s against its
    /// runs' success under parity. 0: no bench.
    #[arg(long, default_value_t = 0, value_parser = count(0..=100))]
    pub(super) bench_rounds: usize,
    /// PPO updates per bench (each 2048 env steps by default; the first untimed).
    #[arg(long, default_value_t = 24, value_parser = clap::value_parser!(u64).range(2..=100_000))]
    pub(super) bench_updates: u64,
}

/// Table 4's default policy: Stage 2 trained through the camera's errors, latency and track, weighted to the carton's slow speeds, then to both ends of the belt's range.
const TABLE4_POLICY: &str = "models/stage2-camera-ends";
/// Table 5's: the same trained on four objects and random vibrations (its rows' objects and shakes).
const TABLE5_POLICY: &str = "models/stage2-robust";
/// Table 5's policies of their own for some objects (used when neither --checkpoint nor --checkpoint-for is given).
const TABLE5_POLICY_FOR: &[(ObjectKind, &str)] = &[(ObjectKind::Prism, "models/stage2-prism")];

/// What both tables take.
#[derive(Debug, Args)]
pub struct CommonArgs {
    /// The policy: a checkpoint folder, a run folder or its checkpoints/ folder (default: each
    /// table's best committed policy, models/stage2-camera-ends / models/stage2-robust; their
    /// cards say why).
    #[arg(long)]
    pub(super) checkpoint: Option<PathBuf>,
    /// Policies of their own for some objects' rows, comma-separated OBJECT=CHECKPOINT (for
    /// example prism=models/stage2-prism, Table 5's default without --checkpoint).
    #[arg(long, value_delimiter = ',', value_parser = object_checkpoint)]
    pub(super) checkpoint_for: Vec<(ObjectKind, PathBuf)>,
    /// How the policy sees the object: the full camera pipeline (default), the noise model
    /// fitted by `calibrate`, or the oracle.
    #[arg(long, value_enum, default_value_t = PerceptionArg::Full)]
    pub(super) perception: PerceptionArg,
    /// Episodes per row.
    #[arg(long, default_value_t = 100, value_parser = count(1..=1_000_000))]
    pub(super) episodes: usize,
    /// The camera pipeline's settings, shared with `eval` and `record`.
    #[command(flatten)]
    pub(super) pipeline: PipelineArgs,
    /// Time from an action to the motors (ms), in place of the checkpoint's config's.
    #[arg(long, value_parser = number_in(0.0, 500.0, false, " ms"))]
    pub(super) actuation_delay_ms: Option<f64>,
    /// Do not evaluate each row with oracle perception beside.
    #[arg(long)]
    pub(super) no_oracle: bool,
    /// Worker threads (default: available cores); each runs its own env and pipeline.
    #[arg(long, value_parser = count(1..=256))]
    pub(super) threads: Option<usize>,
    /// Output folder for <table>.json, <table>.md and <table>.png (default runs/<table>).
    #[arg(long)]
    pub(super) out: Option<PathBuf>,
    /// Print one JSON line instead of the table.
    #[arg(long)]
    pub(super) json: bool,
}

#[derive(Debug, Args)]
pub struct Table4Args {
    #[command(flatten)]
    pub(super) common: CommonArgs,
    /// Objects (comma-separated).
    #[arg(long, value_delimiter = ',', value_parser = object, default_value = "can,carton")]
    pub(super) objects: Vec<ObjectKind>,
    /// Speed bins: "paper" (the paper's Table 4's eight) or speeds / ranges "A-B" in m/s,
    /// comma-separated.
    #[arg(long, default_value = "paper", value_parser = speed_bins)]
    pub(super) speeds: SpeedBins,
}

/// Which vibration Table 5's vibration rows apply.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(super) enum VibrationArg {
    /// What the camera sees shakes (the paper's "sinusoidal position error").
    Seen,
    /// The belt itself shakes, and the object with it.
    Belt,
    /// Both sets of rows.
    Both,
}

#[derive(Debug, Args)]
pub struct Table5Args {
    #[command(flatten)]
    pub(super) common: CommonArgs,
    /// Which vibration the vibration rows apply: what the camera sees, the belt, or both rows.
    #[arg(long, value_enum, default_value_t = VibrationArg::Both)]
    pub(super) vibration: VibrationArg,
    /// Only these rows (comma-separated names as the table prints them, e.g. "base,apple").
    #[arg(long, value_delimiter = ',')]
    pub(super) rows: Vec<String>,
}

impl ReproduceCommand {
    fn common(&self) -> Option<&CommonArgs> {
        match self {
            ReproduceCommand::Table4(a) => Some(&a.common),
            ReproduceCommand::Table5(a) => Some(&a.common),
            ReproduceCommand::Fig14(_) | ReproduceCommand::Fig15(_) | ReproduceCommand::Fig16(_) | ReproduceCommand::Physics(_) => None,
        }
    }

    /// Through the camera pipeline (the detector), a table needs libtorch; training does.
    pub fn needs_torch(&self) -> bool {
        self.common().is_none_or(|c| c.perception == PerceptionArg::Full)
    }

    /// A learning experiment (fig14, fig15, fig16, physics), not a table.
    pub fn is_experiment(&self) -> bool {
        self.common().is_none()
    }
}

pub fn run(cx: &Context, command: ReproduceCommand) -> anyhow::Result<()> {
    let (table, rows): (&'static str, Vec<Row>) = match &command {
        ReproduceCommand::Fig14(_) | ReproduceCommand::Fig15(_) | ReproduceCommand::Fig16(_) | ReproduceCommand::Physics(_) => {
            unreachable!("cli/mod.rs hands the learning experiments to torch.rs")
        }
        ReproduceCommand::Table4(a) => ("table4", table4_rows(&a.objects, &a.speeds.0)),
        ReproduceCommand::Table5(a) => {
            let reading = match a.vibration {
                VibrationArg::Seen => VibrationReading::Observation,
                VibrationArg::Belt => VibrationReading::Body,
                VibrationArg::Both => VibrationReading::Both,
            };
            let all = table5_rows(reading);
            let rows = if a.rows.is_empty() {
                all
            } else {
                let mut picked = Vec::new();
                for name in &a.rows {
                    let Some(r) = all.iter().find(|r| r.name == name.trim()) else {
                        let names: Vec<&str> = all.iter().map(|r| r.name.as_str()).collect();
                        anyhow::bail!("--rows: unknown row {name:?}; the rows are: {}", names.join(", "));
                    };
                    picked.push(r.clone());
                }
                picked
            };
            ("table5", rows)
        }
    };
    let a = command.common().expect("a table's flags");
    let threads = a.threads.unwrap_or_else(beltgrasp::app::available_threads);
    let perception: PerceptionMode = a.perception.into();
    if perception == PerceptionMode::Full && threads > 1 {
        // One llvmpipe thread per worker (and one torch thread, which the
        // app sets): the workers share the cores.
        if std::env::var_os("LP_NUM_THREADS").is_none() {
            set_lp_threads(Some(1));
        }
    }
    let camera = a.pipeline.camera();
    let default_policy = if table == "table4" { TABLE4_POLICY } else { TABLE5_POLICY };
    let checkpoint_for = if a.checkpoint.is_none() && a.checkpoint_for.is_empty() && table == "table5" {
        TABLE5_POLICY_FOR.iter().map(|&(k, c)| (k, PathBuf::from(c))).collect()
    } else {
        a.checkpoint_for.clone()
    };
    let opts = ReproduceOptions {
        checkpoint: a.checkpoint.clone().unwrap_or_else(|| PathBuf::from(default_policy)),
        checkpoint_for,
        perception,
        episodes: a.episodes,
        seed: cx.seed,
        threads,
        calibration: a.pipeline.calibration.clone(),
        detector: a.pipeline.detector.clone(),
        track: camera.track,
        latency_s: camera.latency_s,
        detect_every: if camera.track { camera.detect_every } else { 1 },
        actuation_delay_s: a.actuation_delay_ms.map(|ms| ms / 1e3),
        oracle_beside: !a.no_oracle,
        out: a.out.clone().unwrap_or_else(|| PathBuf::from("runs").join(table)),
        replay_line: super::eval::command_line,
    };
    // The app gives the episodes in all before the first one runs.
    let bar = cx.progress(0, "{bar:40} {pos}/{len} episodes  {elapsed} (eta {eta})", a.json);
    let report = run_rows(&cx.config, table, rows, &opts, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish();
    if a.json {
        return print_json(&report, true);
    }
    print!("{}", markdown(&report));
    cx.info(format_args!("Written: {}", report.out.display()));
    Ok(())
}

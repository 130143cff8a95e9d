//! Stands in for torch.rs in a build without the `torch` feature: the
//! commands that need libtorch are handed to the torch build beside this
//! binary (`hand_off`) before any handler runs, so their handlers here are
//! never reached.
use std::path::PathBuf;

use super::bench::BenchCommand;
use super::camera::{CalibrateArgs, DetectArgs, TrainDetectorArgs};
use super::reproduce::ReproduceCommand;
use super::train::TrainArgs;
use super::Context;

/// The torch build of this binary: `$BELTGRASP_TORCH`, else `beltgrasp-torch`
/// in this binary's folder.
fn torch_build() -> anyhow::Result<PathBuf> {
    match std::env::var_os("BELTGRASP_TORCH") {
        Some(p) => Ok(PathBuf::from(p)),
        None => Ok(std::env::current_exe()?.with_file_name("beltgrasp-torch")),
    }
}

/// Runs this command line in the torch build, in place of this process
/// (returns only with the error that kept it from starting).
pub fn hand_off() -> anyhow::Result<()> {
    use std::os::unix::process::CommandExt;
    let exe = torch_build()?;
    if !exe.is_file() {
        anyhow::bail!(
            "this command needs libtorch, which this build of beltgrasp leaves out, and its torch build {} is not there \
             (tools/install.sh installs both; BELTGRASP_TORCH names another; `cargo run --release -- ...` runs the torch build)",
            exe.display()
        );
    }
    let error = std::process::Command::new(&exe).args(std::env::args_os().skip(1)).exec();
    Err(anyhow::anyhow!("cannot run the torch build {}: {error}", exe.display()))
}

const HANDED_OFF: &str = "a torch command runs in the torch build (hand_off)";

pub fn train(_: &Context, _: &TrainArgs) -> anyhow::Result<()> {
    unreachable!("{HANDED_OFF}")
}

pub fn detect(_: &DetectArgs) -> anyhow::Result<()> {
    unreachable!("{HANDED_OFF}")
}

pub fn train_detector(_: &Context, _: &TrainDetectorArgs) -> anyhow::Result<()> {
    unreachable!("{HANDED_OFF}")
}

pub fn calibrate(_: &Context, _: &CalibrateArgs) -> anyhow::Result<()> {
    unreachable!("{HANDED_OFF}")
}

pub fn bench(_: &Context, _: BenchCommand) -> anyhow::Result<()> {
    unreachable!("{HANDED_OFF}")
}

pub fn experiment(_: &Context, _: &ReproduceCommand) -> anyhow::Result<()> {
    unreachable!("{HANDED_OFF}")
}

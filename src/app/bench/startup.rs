//! `bench startup`: the wall-clock time and peak resident memory of whole
//! commands (`beltgrasp config` by default) from spawn to exit, for one or
//! several binaries measured in turn, run by run, so that drift hits them
//! alike. Each run goes through a probe process (this binary's hidden
//! `bench startup --probe`) that spawns the command once and reads its peak
//! RSS from the probe's children's resource usage, which then holds that
//! command alone.
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};

use crate::util::median;

/// One run of one command.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct StartupRun {
    pub wall_ms: f64,
    pub max_rss_kib: u64,
}

/// One binary's runs.
#[derive(Debug, Serialize)]
pub struct BinaryStartup {
    pub binary: PathBuf,
    pub median_wall_ms: f64,
    pub max_wall_ms: f64,
    pub median_max_rss_kib: u64,
    pub runs: Vec<StartupRun>,
}

#[derive(Debug, Serialize)]
pub struct StartupReport {
    pub bench: &'static str,
    /// The command line after the binary.
    pub args: Vec<String>,
    pub runs: usize,
    pub binaries: Vec<BinaryStartup>,
}

/// Runs `binary args` once, its output discarded; fails when it fails.
pub fn probe(binary: &Path, args: &[String]) -> anyhow::Result<StartupRun> {
    let t0 = Instant::now();
    let status = Command::new(binary)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .with_context(|| format!("cannot run {}", binary.display()))?;
    let wall_ms = t0.elapsed().as_secs_f64() * 1e3;
    if !status.success() {
        bail!("{} {} failed ({status})", binary.display(), args.join(" "));
    }
    let usage = nix::sys::resource::getrusage(nix::sys::resource::UsageWho::RUSAGE_CHILDREN).context("getrusage")?;
    // Linux gives ru_maxrss in KiB.
    Ok(StartupRun { wall_ms, max_rss_kib: usage.max_rss().max(0) as u64 })
}

/// `runs` runs of each binary, interleaved, each through a probe process.
pub fn startup(binaries: &[PathBuf], args: &[String], runs: usize) -> anyhow::Result<StartupReport> {
    let me = std::env::current_exe().context("this binary's path")?;
    let mut all: Vec<Vec<StartupRun>> = vec![Vec::new(); binaries.len()];
    for _ in 0..runs {
        for (b, runs) in binaries.iter().zip(&mut all) {
            let out = Command::new(&me)
                .args(["bench", "startup", "--probe"])
                .arg(b)
                .arg("--")
                .args(args)
                .stderr(Stdio::inherit())
                .output()
                .with_context(|| format!("cannot run the probe {}", me.display()))?;
            if !out.status.success() {
                bail!("the probe of {} failed ({})", b.display(), out.status);
            }
            runs.push(serde_json::from_slice(&out.stdout).context("the probe's report")?);
        }
    }
    let binaries = binaries
        .iter()
        .zip(all)
        .map(|(binary, runs)| BinaryStartup {
            binary: binary.clone(),
            median_wall_ms: median(&mut runs.iter().map(|r| r.wall_ms).collect::<Vec<_>>()),
            max_wall_ms: runs.iter().map(|r| r.wall_ms).fold(0.0, f64::max),
            median_max_rss_kib: median(&mut runs.iter().map(|r| r.max_rss_kib as f64).collect::<Vec<_>>()) as u64,
            runs,
        })
        .collect();
    Ok(StartupReport { bench: "startup", args: args.to_vec(), runs, binaries })
}

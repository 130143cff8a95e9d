//! `beltgrasp demo`: one scripted pick-and-place cycle, phase by phase.
use clap::Args;

use beltgrasp::scene::{ObjectKind, Range};
use beltgrasp::task::Phase;

use super::values::{object, speed};
use super::Context;

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Object kind: can, carton, apple, prism or cylinder (default: the config's).
    #[arg(long, value_parser = object)]
    object: Option<ObjectKind>,
    /// Belt speed in m/s, one value or a range "A-B" to sample from (default: the config's).
    #[arg(long, value_name = "A-B", allow_negative_numbers = true, value_parser = speed)]
    speed: Option<Range>,
    /// Print the report as one JSON document on stdout; the phases go to stderr.
    #[arg(long)]
    json: bool,
}

pub fn run(cx: &Context, a: &DemoArgs) -> anyhow::Result<()> {
    let seed = cx.seed;
    // The phases are the output, or with --json info lines beside the report.
    let line = |text: String| {
        if !a.json {
            println!("{text}");
        } else {
            cx.info(format_args!("{text}"));
        }
    };
    let wall = std::time::Instant::now();
    let mut last: Option<(Phase, f64)> = None;
    let on_episode = |e: &beltgrasp::scene::EpisodeSpec| {
        line(format!(
            "episode: {} at {:.3} m/s, spawned {:.3} m along / {:.3} m across the belt, yaw {:.1} deg (seed {seed})",
            e.object.kind,
            e.speed_mps,
            e.along_m,
            e.lateral_m,
            e.yaw_rad.to_degrees()
        ));
    };
    let report = beltgrasp::app::demo::demo(&cx.config, seed, a.object, a.speed, on_episode, |ev| {
        if let Some((phase, start)) = last {
            line(format!("  {:<8} {:6.3} s -> {:6.3} s  ({:.3} s)", phase.name(), start, ev.time_s, ev.time_s - start));
        }
        last = Some((ev.phase, ev.time_s));
    })?;
    if let Some((phase, start)) = last {
        let end = report.phases[0].time_s + report.duration_s;
        line(format!("  {:<8} {:6.3} s -> {:6.3} s  ({:.3} s)", phase.name(), start, end, end - start));
    }
    line(format!(
        "simulated {:.2} s in {:.2} s of wall time; reached the zone: {}",
        report.duration_s,
        wall.elapsed().as_secs_f64(),
        report.reached_s.map(|t| format!("at {t:.3} s")).unwrap_or_else(|| "no".into())
    ));
    if let Some(reason) = &report.miss_reason {
        line(format!("reason: {}", serde_json::to_string(reason)?));
    }
    line(report.outcome.name().to_string());
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    }
    Ok(())
}

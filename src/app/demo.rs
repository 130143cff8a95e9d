//! `demo`: one scripted pick-and-place cycle on the moving belt, the episode
//! sampled from the config's `[scene]` with the seed.
use rand::SeedableRng;

use crate::config::Config;
use crate::scene::{Cell, EpisodeSpec, ObjectKind, Range};
use crate::task::{run_scripted_cycle, CycleReport, PhaseEvent};
use crate::util::Validate;

/// Runs the cycle; `on_phase` sees each phase as it starts.
pub fn demo(
    config: &Config,
    seed: u64,
    object: Option<ObjectKind>,
    speed_mps: Option<Range>,
    on_episode: impl FnOnce(&EpisodeSpec),
    on_phase: impl FnMut(PhaseEvent),
) -> anyhow::Result<CycleReport> {
    let mut scene = config.scene.clone();
    if let Some(kind) = object {
        scene.objects = vec![kind];
    }
    if let Some(speed) = speed_mps {
        scene = scene.at_speed(speed);
    }
    scene.validate().map_err(|e| anyhow::anyhow!("the demo's speed and object: {e}"))?;
    let panda = super::load_panda(config)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let episode = scene.sample(&mut rng);
    let mut cell = Cell::new(&panda, &config.physics)?;
    cell.reset(&episode)?;
    on_episode(&episode);
    Ok(run_scripted_cycle(&panda, &mut cell, &config.pick_place, on_phase)?)
}

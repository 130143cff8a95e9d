//! The simulator without libtorch: `cargo run --release --no-default-features
//! --example simulate [EPISODES]` runs conveyor-grasp episodes of the
//! embedded default config with random actions and prints one JSON line.
//! Built this way it links no libtorch (CI checks with ldd).
use std::sync::Arc;
use std::time::Instant;

use beltgrasp::config::Config;
use beltgrasp::env::{GraspEnv, ACT_DIM};
use beltgrasp::robot::Panda;
use rand::{Rng, SeedableRng};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let started = Instant::now();
    let episodes: u64 = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(3);
    let config = Config::embedded();
    let panda = Arc::new(Panda::load(config.assets.panda_urdf_path())?);
    let mut env = GraspEnv::new(panda, &config.env_spec())?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let (mut steps, mut successes, mut collisions) = (0u64, 0u64, 0u64);
    for episode in 0..episodes {
        env.reset(episode)?;
        loop {
            let action: [f32; ACT_DIM] = std::array::from_fn(|_| rng.random_range(-1.0..=1.0));
            let s = env.step(&action)?;
            steps += 1;
            if s.terminated || s.truncated {
                successes += s.info.success as u64;
                collisions += s.info.collision.is_some() as u64;
                break;
            }
        }
    }
    println!(
        "{{\"episodes\": {episodes}, \"env_steps\": {steps}, \"successes\": {successes}, \"collisions\": {collisions}, \"wall_s\": {:.3}}}",
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

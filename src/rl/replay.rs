//! The off-policy learners' replay buffer: preallocated flat f32 rows (SB3's
//! ReplayBuffer layout, one row per env step), a ring that overwrites its
//! oldest rows once full, sampling drawn from the caller's seeded RNG, and a
//! safetensors file so that `--resume` continues with the same buffer.
//!
//! `done` is 1 only when the episode terminated (success, collision): an
//! episode cut by the time limit is not an end of the MDP, and its target
//! still bootstraps from the next observation (SB3's
//! handle_timeout_termination). The next observation of a row whose episode
//! ended is the episode's final one, not the reset's.
use std::collections::HashMap;
use std::path::Path;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::{Dtype, TensorView};

use super::checkpoint::{self, CheckpointError};

/// The metadata key holding the ring's capacity, position and length.
const RING: &str = "ring";

/// One minibatch, row-major (`batch` rows of each field).
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    pub obs: Vec<f32>,
    pub actions: Vec<f32>,
    pub rewards: Vec<f32>,
    pub next_obs: Vec<f32>,
    pub dones: Vec<f32>,
}

/// A ring of transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    dones: Vec<f32>,
    /// The row the next transition goes to, and the rows filled.
    pos: usize,
    len: usize,
}

impl ReplayBuffer {
    /// A buffer of `capacity` rows, all of its memory taken now.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> ReplayBuffer {
        assert!(capacity > 0, "a replay buffer holds at least one row");
        ReplayBuffer {
            capacity,
            obs_dim,
            act_dim,
            obs: vec![0.0; capacity * obs_dim],
            actions: vec![0.0; capacity * act_dim],
            rewards: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_dim],
            dones: vec![0.0; capacity],
            pos: 0,
            len: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Adds one vector step: `rewards.len()` transitions, row `i` of each
    /// field being env `i`'s.
    pub fn add(&mut self, obs: &[f32], actions: &[f32], rewards: &[f32], next_obs: &[f32], terminated: &[bool]) {
        let n = rewards.len();
        assert!(obs.len() == n * self.obs_dim && next_obs.len() == n * self.obs_dim, "observations of {n} envs");
        assert!(actions.len() == n * self.act_dim && terminated.len() == n, "actions and ends of {n} envs");
        let (o, a) = (self.obs_dim, self.act_dim);
        for i in 0..n {
            let r = self.pos;
            self.obs[r * o..(r + 1) * o].copy_from_slice(&obs[i * o..(i + 1) * o]);
            self.next_obs[r * o..(r + 1) * o].copy_from_slice(&next_obs[i * o..(i + 1) * o]);
            self.actions[r * a..(r + 1) * a].copy_from_slice(&actions[i * a..(i + 1) * a]);
            self.rewards[r] = rewards[i];
            self.dones[r] = terminated[i] as u8 as f32;
            self.pos = (self.pos + 1) % self.capacity;
            self.len = (self.len + 1).min(self.capacity);
        }
    }

    /// `batch` rows drawn uniformly with replacement from the filled ones.
    pub fn sample(&self, batch: usize, rng: &mut ChaCha8Rng) -> Batch {
        assert!(!self.is_empty(), "sampling an empty replay buffer");
        let (o, a) = (self.obs_dim, self.act_dim);
        let mut b = Batch {
            obs: Vec::with_capacity(batch * o),
            actions: Vec::with_capacity(batch * a),
            rewards: Vec::with_capacity(batch),
            next_obs: Vec::with_capacity(batch * o),
            dones: Vec::with_capacity(batch),
        };
        for _ in 0..batch {
            let r = rng.random_range(0..self.len);
            b.obs.extend_from_slice(&self.obs[r * o..(r + 1) * o]);
            b.actions.extend_from_slice(&self.actions[r * a..(r + 1) * a]);
            b.rewards.push(self.rewards[r]);
            b.next_obs.extend_from_slice(&self.next_obs[r * o..(r + 1) * o]);
            b.dones.push(self.dones[r]);
        }
        b
    }

    /// The buffer as a safetensors file's bytes: the filled rows of each
    /// field, and `capacity`, `pos` and `len` in the metadata's one key
    /// `ring` ("capacity=C pos=P len=L"): one key, because the header
    /// writes a map's keys in its hash order, and three would make the same
    /// buffer's bytes differ from run to run.
    pub fn to_bytes(&self) -> Vec<u8> {
        let rows = self.len;
        let le =
            |data: &[f32], width: usize| -> (Vec<u8>, Vec<usize>) { (checkpoint::f32_bytes(&data[..rows * width]), vec![rows, width]) };
        let fields = [
            ("obs", le(&self.obs, self.obs_dim)),
            ("actions", le(&self.actions, self.act_dim)),
            ("rewards", le(&self.rewards, 1)),
            ("next_obs", le(&self.next_obs, self.obs_dim)),
            ("dones", le(&self.dones, 1)),
        ];
        let views: Vec<(&str, TensorView)> = fields
            .iter()
            .map(|(name, (bytes, shape))| (*name, TensorView::new(Dtype::F32, shape.clone(), bytes).expect("the shape matches the data")))
            .collect();
        let ring = format!("capacity={} pos={} len={}", self.capacity, self.pos, self.len);
        let meta = HashMap::from([(RING.to_string(), ring)]);
        safetensors::serialize(views, &Some(meta)).expect("f32 tensors of matching shapes serialize")
    }

    /// Reads what `to_bytes` wrote (or the three metadata keys `capacity`,
    /// `pos` and `len` of checkpoints written before `ring`), checking every
    /// size against `obs_dim` and `act_dim`; `path` is named in the error.
    pub fn from_bytes(bytes: &[u8], obs_dim: usize, act_dim: usize, path: &Path) -> Result<ReplayBuffer, CheckpointError> {
        let bad = |reason: String| CheckpointError::Invalid { path: path.to_path_buf(), reason: format!("replay buffer: {reason}") };
        let (_, meta) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| bad(e.to_string()))?;
        let file = safetensors::SafeTensors::deserialize(bytes).map_err(|e| bad(e.to_string()))?;
        let map = meta.metadata().clone().unwrap_or_default();
        // `ring`'s "k=v" words, else the older separate keys.
        let ring: HashMap<&str, &str> = match map.get(RING) {
            Some(text) => text.split_whitespace().filter_map(|w| w.split_once('=')).collect(),
            None => map.iter().map(|(k, v)| (k.as_str(), v.as_str())).collect(),
        };
        let field = |k: &str| -> Result<usize, CheckpointError> {
            let text = ring.get(k).ok_or_else(|| bad(format!("no `{k}` in the metadata")))?;
            text.parse().map_err(|_| bad(format!("`{k}` = {text:?} is not a count")))
        };
        let (capacity, pos, len) = (field("capacity")?, field("pos")?, field("len")?);
        if capacity == 0 || capacity > 100_000_000 || len > capacity || pos >= capacity || (len < capacity && pos != len) {
            return Err(bad(format!("capacity {capacity}, pos {pos}, len {len} do not make a ring")));
        }
        let mut buffer = ReplayBuffer::new(capacity, obs_dim, act_dim);
        let b = &mut buffer;
        let fields = [
            ("obs", obs_dim, &mut b.obs),
            ("actions", act_dim, &mut b.actions),
            ("rewards", 1, &mut b.rewards),
            ("next_obs", obs_dim, &mut b.next_obs),
            ("dones", 1, &mut b.dones),
        ];
        for (name, width, dst) in fields {
            let t = file.tensor(name).map_err(|e| bad(format!("{name}: {e}")))?;
            if t.dtype() != Dtype::F32 || t.shape() != [len, width] {
                return Err(bad(format!("{name} is {:?} {:?}, expected F32 [{len}, {width}]", t.dtype(), t.shape())));
            }
            for (d, v) in dst.iter_mut().zip(checkpoint::f32s(t.data())) {
                *d = v;
            }
        }
        buffer.pos = pos;
        buffer.len = len;
        Ok(buffer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A buffer of `cap` rows of 2 obs floats and 1 action float after `steps`
    /// vector steps of 2 envs, env i at step t writing obs [t, i].
    fn filled(cap: usize, steps: usize) -> ReplayBuffer {
        let mut b = ReplayBuffer::new(cap, 2, 1);
        for t in 0..steps {
            let t = t as f32;
            b.add(&[t, 0.0, t, 1.0], &[-t, -t], &[t, t + 0.5], &[t + 1.0, 0.0, t + 1.0, 1.0], &[false, t == 2.0]);
        }
        b
    }

    #[test]
    fn the_ring_overwrites_its_oldest_rows_once_full() {
        let b = filled(5, 2);
        assert_eq!((b.len(), b.pos), (4, 4));
        assert_eq!(&b.obs[..8], &[0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0]);
        // 3 steps = 6 rows in 5: the sixth (step 2, env 1) overwrote row 0.
        let b = filled(5, 3);
        assert_eq!((b.len(), b.pos), (5, 1));
        assert_eq!(&b.obs[..2], &[2.0, 1.0]);
        assert_eq!((b.rewards[0], b.dones[0], b.next_obs[0]), (2.5, 1.0, 3.0));
        assert_eq!(&b.rewards[1..5], &[0.5, 1.0, 1.5, 2.0]);
        assert_eq!(b.dones.iter().sum::<f32>(), 1.0, "only env 1 at step 2 terminated");
    }

    #[test]
    fn sampling_is_seeded_uniform_and_keeps_rows_whole() {
        let b = filled(8, 4);
        let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(1), ChaCha8Rng::seed_from_u64(1));
        let s = b.sample(64, &mut r1);
        assert_eq!(s, b.sample(64, &mut r2));
        for k in 0..64 {
            // The fields of one draw come from one row: obs [t, i] with reward t + i/2.
            let (t, i) = (s.obs[2 * k], s.obs[2 * k + 1]);
            assert_eq!(s.rewards[k], t + 0.5 * i);
            assert_eq!(s.actions[k], -t);
            assert_eq!(s.next_obs[2 * k], t + 1.0);
        }
        let mut seen = [0usize; 8];
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let big = b.sample(8000, &mut rng);
        for k in 0..8000 {
            seen[(2.0 * big.obs[2 * k] + big.obs[2 * k + 1]) as usize] += 1;
        }
        assert!(seen.iter().all(|&n| (850..1150).contains(&n)), "{seen:?}");
    }

    #[test]
    fn a_saved_buffer_reads_back_whole_and_a_damaged_one_is_named() {
        let path = Path::new("replay.safetensors");
        for b in [filled(5, 3), filled(9, 2)] {
            let back = ReplayBuffer::from_bytes(&b.to_bytes(), 2, 1, path).unwrap();
            assert_eq!(back, b);
        }
        let bytes = filled(5, 3).to_bytes();
        let err = ReplayBuffer::from_bytes(&bytes, 3, 1, path).unwrap_err().to_string();
        assert!(err.contains("replay.safetensors") && err.contains("obs"), "{err}");
        let err = ReplayBuffer::from_bytes(&bytes[..bytes.len() / 2], 2, 1, path).unwrap_err().to_string();
        assert!(err.contains("replay.safetensors"), "{err}");
    }

    #[test]
    fn the_same_buffer_gives_the_same_bytes_and_older_files_still_read() {
        let b = filled(9, 2);
        let bytes = b.to_bytes();
        // Each map draws its own hash keys: with several metadata keys the
        // header's order (and so the bytes) would differ between these.
        assert!((0..20).all(|_| b.to_bytes() == bytes), "the bytes vary");
        // A file written with the three separate keys reads back the same.
        let file = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        let views: Vec<(&str, TensorView)> = ["obs", "actions", "rewards", "next_obs", "dones"]
            .map(|n| (n, file.tensor(n).unwrap()))
            .into_iter()
            .map(|(n, t)| (n, TensorView::new(t.dtype(), t.shape().to_vec(), t.data()).unwrap()))
            .collect();
        let meta = HashMap::from([("capacity", b.capacity), ("pos", b.pos), ("len", b.len)].map(|(k, v)| (k.to_string(), v.to_string())));
        let older = safetensors::serialize(views, &Some(meta)).unwrap();
        assert_eq!(ReplayBuffer::from_bytes(&older, 2, 1, Path::new("old.safetensors")).unwrap(), b);
    }
}

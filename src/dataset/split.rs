//! The train / val / test split, by source image: a source and all its
//! augmented copies share one split, so no copy of a test image is trained
//! on. Pure and deterministic from a seed; owns no files.
use rand::RngCore;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::config::SplitConfig;

/// One of the three splits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Train,
    Val,
    Test,
}

impl Split {
    pub const ALL: [Split; 3] = [Split::Train, Split::Val, Split::Test];

    /// Folder name in the Ultralytics layout.
    pub fn dir_name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }

    /// Position in `Split::ALL`.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// Sources per split for `n_sources`: the largest-remainder rounding of the
/// fractions, so the counts always add up to `n_sources` (remainders tied
/// go to train, then val, then test).
pub fn split_counts(n_sources: usize, cfg: &SplitConfig) -> [usize; 3] {
    let fractions = [cfg.train_fraction, cfg.val_fraction, cfg.test_fraction];
    let exact: Vec<f64> = fractions.iter().map(|f| f * n_sources as f64).collect();
    // round off 1e-9 so that 190 * 0.2 = 38.00000000000001 counts as 38
    let mut counts: Vec<usize> = exact.iter().map(|e| (e + 1e-9).floor() as usize).collect();
    let mut order: Vec<usize> = vec![0, 1, 2];
    order.sort_by(|&a, &b| (exact[b] - counts[b] as f64).total_cmp(&(exact[a] - counts[a] as f64)).then(a.cmp(&b)));
    let mut missing = n_sources.saturating_sub(counts.iter().sum());
    for &k in order.iter().cycle() {
        if missing == 0 {
            break;
        }
        counts[k] += 1;
        missing -= 1;
    }
    [counts[0], counts[1], counts[2]]
}

/// A uniform index in 0..bound from a ChaCha8 stream (widening multiply:
/// depends only on the generator's output, not on a library's sampling code).
fn below(rng: &mut ChaCha8Rng, bound: usize) -> usize {
    ((rng.next_u64() as u128 * bound as u128) >> 64) as usize
}

/// The split of each source index 0..n_sources: a Fisher-Yates shuffle seeded
/// by `seed`, the first `split_counts` train, then val, then test.
pub fn assign_splits(n_sources: usize, cfg: &SplitConfig, seed: u64) -> Vec<Split> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut order: Vec<usize> = (0..n_sources).collect();
    for i in (1..n_sources).rev() {
        order.swap(i, below(&mut rng, i + 1));
    }
    let [n_train, n_val, _] = split_counts(n_sources, cfg);
    let mut splits = vec![Split::Test; n_sources];
    for (rank, &source) in order.iter().enumerate() {
        splits[source] = if rank < n_train {
            Split::Train
        } else if rank < n_train + n_val {
            Split::Val
        } else {
            Split::Test
        };
    }
    splits
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn papers_190_sources_split_95_38_57() {
        let cfg = SplitConfig::default();
        assert_eq!(split_counts(190, &cfg), [95, 38, 57]);
        let splits = assign_splits(190, &cfg, 7);
        let count = |s| splits.iter().filter(|&&x| x == s).count();
        assert_eq!((count(Split::Train), count(Split::Val), count(Split::Test)), (95, 38, 57));
        // 3 images per source (the source and 2 copies): 285 / 114 / 171 = 570
        assert_eq!((3 * 95, 3 * 38, 3 * 57), (285, 114, 171));
    }

    #[test]
    fn counts_always_add_up() {
        let cfg = SplitConfig::default();
        for n in 0..300 {
            let c = split_counts(n, &cfg);
            assert_eq!(c.iter().sum::<usize>(), n, "n = {n}");
            for (k, f) in [0.5, 0.2, 0.3].iter().enumerate() {
                assert!((c[k] as f64 - f * n as f64).abs() < 1.0 + 1e-9, "n = {n}: {c:?}");
            }
        }
        assert_eq!(split_counts(7, &cfg), [4, 1, 2]);
    }

    #[test]
    fn same_seed_same_split_other_seed_other_split() {
        let cfg = SplitConfig::default();
        assert_eq!(assign_splits(50, &cfg, 3), assign_splits(50, &cfg, 3));
        assert_ne!(assign_splits(50, &cfg, 3), assign_splits(50, &cfg, 4));
    }
}

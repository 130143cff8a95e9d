//! The Ultralytics layout on disk: folder names, `data.yaml`, the README and
//! report of counts, the `detect/` tree's hard links, and putting a finished
//! dataset in place atomically (built in `<name>.tmp-<pid>`, renamed at the
//! end; an existing dataset is replaced only when asked). Knows nothing about
//! how images or labels are made.
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::error::DatasetError;
use super::split::Split;
use crate::scene::DETECTOR_LABELS;

/// Counts per split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct SplitCounts {
    pub train: usize,
    pub val: usize,
    pub test: usize,
}

impl SplitCounts {
    /// The count of one split.
    pub fn get(&self, split: Split) -> usize {
        match split {
            Split::Train => self.train,
            Split::Val => self.val,
            Split::Test => self.test,
        }
    }

    /// Adds `n` to one split.
    pub fn add(&mut self, split: Split, n: usize) {
        match split {
            Split::Train => self.train += n,
            Split::Val => self.val += n,
            Split::Test => self.test += n,
        }
    }

    pub fn total(&self) -> usize {
        self.train + self.val + self.test
    }
}

/// Images containing a class and its instances, per split (PAPER.md Table 3's columns).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClassCounts {
    pub label: String,
    pub images: SplitCounts,
    pub instances: SplitCounts,
}

/// The state of the caller's RNG when the build started: with
/// `ChaCha8Rng::from_seed(seed)`, `set_stream`, `set_word_pos` it reproduces the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RngState {
    pub seed_hex: String,
    pub stream: u64,
    /// Word position as a decimal string (a u128).
    pub word_pos: String,
}

impl RngState {
    pub fn of(rng: &rand_chacha::ChaCha8Rng) -> RngState {
        let seed_hex = rng.get_seed().iter().map(|b| format!("{b:02x}")).collect();
        RngState { seed_hex, stream: rng.get_stream(), word_pos: rng.get_word_pos().to_string() }
    }
}

/// What a build produced (also written as `report.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DatasetReport {
    /// The dataset folder (absolute).
    pub dataset_dir: PathBuf,
    pub sources: SplitCounts,
    pub images: SplitCounts,
    pub instances: SplitCounts,
    /// Images without any label (background images; Ultralytics accepts them).
    pub background_images: SplitCounts,
    /// One row per label, in YOLO class order.
    pub classes: Vec<ClassCounts>,
    /// Dropped instances over all images, by reason (`DropReason::name`).
    pub dropped: BTreeMap<String, usize>,
    /// Seed of the source-to-split shuffle (drawn first from the caller's RNG).
    pub split_seed: u64,
    pub rng_state: RngState,
    /// The seed the caller says it made the RNG from, if it said.
    pub seed: Option<u64>,
}

/// Folder of images of a split, relative to a tree's root.
pub fn images_dir(split: Split) -> PathBuf {
    Path::new("images").join(split.dir_name())
}

/// Folder of label files of a split, relative to a tree's root (Ultralytics
/// finds labels by replacing the last /images/ of an image path with /labels/).
pub fn labels_dir(split: Split) -> PathBuf {
    Path::new("labels").join(split.dir_name())
}

/// The `data.yaml` of a tree whose root is `root_abs` (absolute, so that
/// Ultralytics finds it from any working directory; if the folder is moved,
/// edit `path` or delete the line, and Ultralytics then uses the yaml's folder).
pub fn data_yaml(root_abs: &Path, task: &str) -> String {
    let mut text = format!("# Ultralytics {task} dataset written by beltgrasp (src/dataset/)\n");
    let _ = writeln!(text, "path: {}", yaml_quoted(&root_abs.to_string_lossy()));
    for split in Split::ALL {
        let _ = writeln!(text, "{}: {}", split.dir_name(), images_dir(split).to_string_lossy());
    }
    text.push_str("names:\n");
    for (index, label) in DETECTOR_LABELS.iter().enumerate() {
        let _ = writeln!(text, "  {index}: {label}");
    }
    text
}

fn yaml_quoted(s: &str) -> String {
    format!("'{}'", s.replace('\'', "''"))
}

/// The dataset's README.md.
pub fn readme_text(report: &DatasetReport, config_toml: &str, command: Option<&str>, detect_tree: bool) -> String {
    let mut t = String::new();
    let _ = writeln!(t, "# beltgrasp detection dataset\n");
    let _ = writeln!(
        t,
        "Made by beltgrasp's dataset module (src/dataset/) from {} rendered source images: each source, plus {} augmented copies (PAPER.md \"Detection\"), {} images in all. Labels come from the renderer's segmentation: the minimum-area oriented box of each instance's visible pixels (OBB tree) and their axis-aligned box (`detect/` tree).\n",
        report.sources.total(),
        if report.sources.total() > 0 { report.images.total() / report.sources.total() - 1 } else { 0 },
        report.images.total()
    );
    let _ = writeln!(
        t,
        "The split is by source image and leak-free: a source and all its augmented copies are in the same split, so no copy of a val or test image is trained on.\n"
    );
    let _ = writeln!(t, "## Counts\n");
    let _ = writeln!(t, "| | train | val | test | all |\n|---|---|---|---|---|");
    let row = |t: &mut String, name: &str, c: &SplitCounts| {
        let _ = writeln!(t, "| {name} | {} | {} | {} | {} |", c.train, c.val, c.test, c.total());
    };
    row(&mut t, "source images", &report.sources);
    row(&mut t, "images", &report.images);
    row(&mut t, "instances", &report.instances);
    row(&mut t, "background images", &report.background_images);
    let _ = writeln!(t, "\nPer class, images containing it / instances:\n");
    let _ = writeln!(t, "| class | id | train | val | test | all |\n|---|---|---|---|---|---|");
    for (index, class) in report.classes.iter().enumerate() {
        let cell = |s: Split| format!("{} / {}", class.images.get(s), class.instances.get(s));
        let _ = writeln!(
            t,
            "| {} | {index} | {} | {} | {} | {} / {} |",
            class.label,
            cell(Split::Train),
            cell(Split::Val),
            cell(Split::Test),
            class.images.total(),
            class.instances.total()
        );
    }
    let _ = writeln!(
        t,
        "\nDropped instances (no label), by reason: {}\n",
        if report.dropped.is_empty() {
            "none".to_string()
        } else {
            report.dropped.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
        }
    );
    let _ = writeln!(t, "## Layout\n");
    let _ = writeln!(t, "- `data.yaml`, `images/{{train,val,test}}/*.png`, `labels/{{train,val,test}}/*.txt`: OBB task, lines `class x1 y1 x2 y2 x3 y3 x4 y4` normalised to [0, 1], corners clockwise on screen from the top-most.");
    if detect_tree {
        let _ = writeln!(t, "- `detect/data.yaml`, `detect/images/...` (hard links to the same images), `detect/labels/...`: detect task, lines `class xc yc w h`.");
    }
    let _ = writeln!(t, "- `manifest.jsonl`: one line per image: split, source, augmentation parameters, labelled and dropped instances.");
    let _ = writeln!(t, "- `report.json`: these counts; `dataset_config.toml`: the resolved dataset config.");
    let _ = writeln!(t, "- `data.yaml`'s `path` is absolute; if you move the folder, edit it or delete the line.\n");
    let _ = writeln!(t, "## How to make it again\n");
    match report.seed {
        Some(seed) => {
            let _ = writeln!(t, "Seed: {seed}.");
        }
        None => {
            let _ = writeln!(t, "Seed: not given by the caller.");
        }
    }
    let _ = writeln!(
        t,
        "RNG state at the start (ChaCha8): seed {}, stream {}, word position {}. Split seed {}.",
        report.rng_state.seed_hex, report.rng_state.stream, report.rng_state.word_pos, report.split_seed
    );
    if let Some(command) = command {
        let _ = writeln!(t, "\nCommand:\n\n    {command}");
    }
    let _ = writeln!(t, "\nDataset config:\n\n```toml\n{}```", config_toml);
    t
}

/// Creates a folder and its parents.
pub fn create_dir(path: &Path) -> Result<(), DatasetError> {
    std::fs::create_dir_all(path).map_err(DatasetError::io("create folder", path))
}

/// Writes a text file.
pub fn write_text(path: &Path, text: &str) -> Result<(), DatasetError> {
    std::fs::write(path, text).map_err(DatasetError::io("write", path))
}

/// Hard-links `from` to `to`, copying where links are not possible (another
/// file system, no support).
pub fn hard_link_or_copy(from: &Path, to: &Path) -> Result<(), DatasetError> {
    if std::fs::hard_link(from, to).is_ok() {
        return Ok(());
    }
    std::fs::copy(from, to).map(|_| ()).map_err(DatasetError::io("copy image to", to))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn data_yaml_lists_splits_and_the_five_labels_in_yolo_order() {
        let yaml = data_yaml(Path::new("/data/it's"), "obb");
        assert!(yaml.contains("path: '/data/it''s'\n"));
        assert!(yaml.contains("train: images/train\nval: images/val\ntest: images/test\n"));
        assert!(yaml.ends_with("names:\n  0: apple\n  1: cuboid\n  2: cylinder\n  3: soda_can_top\n  4: triangular_prism\n"));
    }

    #[test]
    fn split_counts_add() {
        let mut c = SplitCounts::default();
        c.add(Split::Val, 2);
        c.add(Split::Test, 3);
        assert_eq!((c.get(Split::Val), c.total()), (2, 5));
    }
}

//! `build_dataset`: source images in, a finished Ultralytics dataset folder
//! out. Labels each source, makes its augmented copies, splits by source,
//! writes both trees, the manifest, report, README and config, and renames
//! the folder into place. Sources are pulled on the caller's thread (a
//! renderer may be bound to it) and processed a few at a time on the rayon
//! pool; the result depends on the RNG and the sources only, not on threads.
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use crate::util::Validate;
use crate::util::{Commit, StagedDir};

use super::augment::{augment, AugmentParams};
use super::config::DatasetConfig;
use super::error::DatasetError;
use super::export::{
    create_dir, data_yaml, hard_link_or_copy, images_dir, labels_dir, readme_text, write_text, ClassCounts, DatasetReport, RngState,
    SplitCounts,
};
use super::labels::{detect_label_text, label_image, obb_label_text, DroppedInstance, ImageLabels, InstanceLabel};
use super::preview::draw_labels;
use super::source::SourceImage;
use super::split::{assign_splits, Split};
use crate::scene::DETECTOR_LABELS;

/// Run-level choices that are not part of the dataset's recipe.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BuildOptions {
    /// Replace an existing dataset at the output folder (default false: error).
    pub overwrite: bool,
    /// Write the first N images with their boxes drawn to `preview/` (default 0).
    pub preview_images: usize,
    /// The seed the caller made the RNG from, for the README (None: unknown).
    pub seed: Option<u64>,
    /// The command line that made the dataset, for the README.
    pub command: Option<String>,
    /// Extra text files (path relative to the dataset, contents) written before
    /// the rename, e.g. the resolved scene config of the command.
    pub extra_files: Vec<(PathBuf, String)>,
}

/// Which image of a source.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Variant {
    Original,
    Augmented(usize),
}

impl Variant {
    fn tag(self) -> String {
        match self {
            Variant::Original => "orig".to_string(),
            Variant::Augmented(k) => format!("aug{k}"),
        }
    }
}

/// One written image, before its split is known.
struct ImageRecord {
    source_index: usize,
    variant: Variant,
    file_stem: String,
    labels: ImageLabels,
    params: Option<AugmentParams>,
}

#[derive(Serialize)]
struct ManifestObb {
    center_px: [f64; 2],
    width_px: f64,
    height_px: f64,
    angle_deg: f64,
}

#[derive(Serialize)]
struct ManifestInstance<'a> {
    #[serde(flatten)]
    label: &'a InstanceLabel,
    detector_label: &'static str,
    obb: ManifestObb,
}

#[derive(Serialize)]
struct ManifestLine<'a> {
    image: String,
    split: Split,
    source_index: usize,
    variant: String,
    width_px: u32,
    height_px: u32,
    augment: Option<&'a AugmentParams>,
    instances: Vec<ManifestInstance<'a>>,
    dropped: &'a [DroppedInstance],
}

fn stem(source_index: usize, variant: Variant) -> String {
    format!("src{source_index:05}_{}", variant.tag())
}

fn save_png(image: &image::RgbImage, path: &Path) -> Result<(), DatasetError> {
    image.save_with_format(path, image::ImageFormat::Png).map_err(|error| DatasetError::Image { path: path.to_path_buf(), error })
}

/// Labels and augments one source and writes its images into `staging_dir`
/// (and previews of those among the first `preview_images` images).
fn process_source(
    source_index: usize,
    augment_seed: u64,
    source: SourceImage,
    cfg: &DatasetConfig,
    staging_dir: &Path,
    preview: Option<(&Path, usize)>,
) -> Result<Vec<ImageRecord>, DatasetError> {
    source.validate().map_err(|error| DatasetError::Source { index: source_index, error })?;
    let labels = label_image(&source.seg_ids, source.width_px(), source.height_px(), &source.instances, &cfg.labels);
    let per_source = 1 + cfg.augment.copies_per_source;
    let write = |rgb: &image::RgbImage, labels: &ImageLabels, variant: Variant, ordinal: usize| -> Result<String, DatasetError> {
        let file_stem = stem(source_index, variant);
        save_png(rgb, &staging_dir.join(format!("{file_stem}.png")))?;
        if let Some((dir, n)) = preview {
            if source_index * per_source + ordinal < n {
                save_png(&draw_labels(rgb, labels), &dir.join(format!("{file_stem}.png")))?;
            }
        }
        Ok(file_stem)
    };
    let mut records = Vec::with_capacity(per_source);
    let file_stem = write(&source.rgb, &labels, Variant::Original, 0)?;
    let mut rng = ChaCha8Rng::seed_from_u64(augment_seed);
    for copy in 1..=cfg.augment.copies_per_source {
        let out = augment(&source, &labels, &cfg.labels, &cfg.augment, &mut rng);
        let variant = Variant::Augmented(copy);
        let file_stem = write(&out.rgb, &out.labels, variant, copy)?;
        records.push(ImageRecord { source_index, variant, file_stem, labels: out.labels, params: Some(out.params) });
    }
    records.insert(0, ImageRecord { source_index, variant: Variant::Original, file_stem, labels, params: None });
    Ok(records)
}

/// Builds the dataset from `sources` into `out_dir` (see the module header
/// and docs/design/dataset.md). Draws the split seed, then one augmentation seed per
/// source, from `rng`, in that order. On error the temporary folder is
/// removed and nothing is left under `out_dir`'s name.
pub fn build_dataset<I>(
    sources: I,
    cfg: &DatasetConfig,
    opts: &BuildOptions,
    rng: &mut ChaCha8Rng,
    out_dir: &Path,
) -> Result<DatasetReport, DatasetError>
where
    I: IntoIterator<Item = SourceImage>,
{
    cfg.validate().map_err(super::DatasetConfigError::from)?;
    if out_dir.exists() && !opts.overwrite {
        return Err(DatasetError::AlreadyExists { path: out_dir.to_path_buf() });
    }
    // Dropped on an error, the staged folder is removed.
    let staged = StagedDir::new(out_dir)?;
    let report = build_into(sources, cfg, opts, rng, &staged)?;
    staged.commit(Commit::Replace)?;
    Ok(report)
}

/// Labels, augments, splits and exports `sources` into the staged folder,
/// then writes the metadata beside them; the report of what was written.
fn build_into<I>(
    sources: I,
    cfg: &DatasetConfig,
    opts: &BuildOptions,
    rng: &mut ChaCha8Rng,
    staged: &StagedDir,
) -> Result<DatasetReport, DatasetError>
where
    I: IntoIterator<Item = SourceImage>,
{
    let root = &staged.path().to_path_buf();
    let rng_state = RngState::of(rng);
    let split_seed = rng.next_u64();
    let staging = root.join("staging");
    create_dir(&staging)?;
    let preview_dir = root.join("preview");
    if opts.preview_images > 0 {
        create_dir(&preview_dir)?;
    }
    let preview = (opts.preview_images > 0).then_some((preview_dir.as_path(), opts.preview_images));
    let (records, n_sources) = label_and_augment(sources, cfg, rng, &staging, preview)?;
    if n_sources == 0 {
        return Err(DatasetError::NoSources);
    }

    // SPLIT
    let splits = assign_splits(n_sources, &cfg.split, split_seed);
    let mut trees: Vec<PathBuf> = vec![root.clone()];
    if cfg.export.detect_tree {
        trees.push(root.join("detect"));
    }
    for tree in &trees {
        for split in Split::ALL {
            create_dir(&tree.join(images_dir(split)))?;
            create_dir(&tree.join(labels_dir(split)))?;
        }
    }

    let exported = export_images(root, &staging, &records, &splits, cfg)?;
    std::fs::remove_dir(&staging).map_err(DatasetError::io("remove", &staging))?;

    // METADATA
    let final_dir = staged.final_path();
    write_text(&root.join("data.yaml"), &data_yaml(final_dir, "obb"))?;
    if cfg.export.detect_tree {
        write_text(&root.join("detect").join("data.yaml"), &data_yaml(&final_dir.join("detect"), "detect"))?;
    }
    let (report, manifest) = exported.into_report(final_dir, split_seed, rng_state, opts.seed);
    write_metadata(root, cfg, opts, &report, &manifest)?;
    Ok(report)
}

/// LABEL + AUGMENT: a batch of sources at a time on the pool while this
/// thread renders the next batch, one augmentation seed per source drawn
/// from `rng` in source order. The records in source order, and how many
/// sources there were.
fn label_and_augment<I>(
    sources: I,
    cfg: &DatasetConfig,
    rng: &mut ChaCha8Rng,
    staging: &Path,
    preview: Option<(&Path, usize)>,
) -> Result<(Vec<ImageRecord>, usize), DatasetError>
where
    I: IntoIterator<Item = SourceImage>,
{
    let batch_size = 2 * rayon::current_num_threads().max(1);
    let mut records: Vec<ImageRecord> = Vec::new();
    let mut sources = sources.into_iter();
    let mut n_sources = 0usize;
    let mut next_batch = || -> Vec<(usize, u64, SourceImage)> {
        sources
            .by_ref()
            .take(batch_size)
            .map(|source| {
                n_sources += 1;
                (n_sources - 1, rng.next_u64(), source)
            })
            .collect()
    };
    let mut batch = next_batch();
    while !batch.is_empty() {
        let mut done: Vec<Result<Vec<ImageRecord>, DatasetError>> = Vec::new();
        let following = rayon::in_place_scope(|scope| {
            let done = &mut done;
            scope.spawn(move |_| {
                *done =
                    batch.into_par_iter().map(|(index, seed, source)| process_source(index, seed, source, cfg, staging, preview)).collect();
            });
            next_batch() // on this thread, where the renderer may be bound
        });
        for result in done {
            records.extend(result?);
        }
        batch = following;
    }
    Ok((records, n_sources))
}

/// What the export counted, per split and class, and the manifest it
/// wrote a line of per image.
struct Exported {
    sources: SplitCounts,
    images: SplitCounts,
    instances: SplitCounts,
    background: SplitCounts,
    class_images: Vec<SplitCounts>,
    class_instances: Vec<SplitCounts>,
    dropped: BTreeMap<String, usize>,
    manifest: String,
}

impl Exported {
    /// The dataset's report from these counts, and the manifest text.
    fn into_report(self, final_dir: &Path, split_seed: u64, rng_state: RngState, seed: Option<u64>) -> (DatasetReport, String) {
        let report = DatasetReport {
            dataset_dir: final_dir.to_path_buf(),
            sources: self.sources,
            images: self.images,
            instances: self.instances,
            background_images: self.background,
            classes: DETECTOR_LABELS
                .iter()
                .enumerate()
                .map(|(k, label)| ClassCounts {
                    label: label.to_string(),
                    images: self.class_images[k],
                    instances: self.class_instances[k],
                })
                .collect(),
            dropped: self.dropped,
            split_seed,
            rng_state,
            seed,
        };
        (report, self.manifest)
    }
}

/// EXPORT: moves each staged image into its split's tree, writes its OBB
/// label (and the detect tree's copy and box label), and counts it.
fn export_images(
    root: &Path,
    staging: &Path,
    records: &[ImageRecord],
    splits: &[Split],
    cfg: &DatasetConfig,
) -> Result<Exported, DatasetError> {
    let decimals = cfg.export.label_decimals;
    let mut out = Exported {
        sources: SplitCounts::default(),
        images: SplitCounts::default(),
        instances: SplitCounts::default(),
        background: SplitCounts::default(),
        class_images: vec![SplitCounts::default(); DETECTOR_LABELS.len()],
        class_instances: vec![SplitCounts::default(); DETECTOR_LABELS.len()],
        dropped: BTreeMap::new(),
        manifest: String::new(),
    };
    for split in splits {
        out.sources.add(*split, 1);
    }
    for record in records {
        let split = splits[record.source_index];
        let image_rel = images_dir(split).join(format!("{}.png", record.file_stem));
        let label_rel = labels_dir(split).join(format!("{}.txt", record.file_stem));
        let staged = staging.join(format!("{}.png", record.file_stem));
        std::fs::rename(&staged, root.join(&image_rel)).map_err(DatasetError::io("move image to", root.join(&image_rel)))?;
        write_text(&root.join(&label_rel), &obb_label_text(&record.labels, decimals))?;
        if cfg.export.detect_tree {
            let detect = root.join("detect");
            hard_link_or_copy(&root.join(&image_rel), &detect.join(&image_rel))?;
            write_text(&detect.join(&label_rel), &detect_label_text(&record.labels, decimals))?;
        }
        out.images.add(split, 1);
        out.instances.add(split, record.labels.kept.len());
        if record.labels.kept.is_empty() {
            out.background.add(split, 1);
        }
        let mut seen = [false; DETECTOR_LABELS.len()];
        for label in &record.labels.kept {
            out.class_instances[label.class_index].add(split, 1);
            seen[label.class_index] = true;
        }
        for (class, _) in seen.iter().enumerate().filter(|(_, s)| **s) {
            out.class_images[class].add(split, 1);
        }
        for d in &record.labels.dropped {
            *out.dropped.entry(d.reason.name().to_string()).or_default() += 1;
        }
        let line = manifest_line(record, split, &image_rel);
        out.manifest.push_str(
            &serde_json::to_string(&line).map_err(|e| DatasetError::Serialize { what: "manifest line", message: e.to_string() })?,
        );
        out.manifest.push('\n');
    }
    Ok(out)
}

/// The manifest's line for one image: where it went, what made it, its
/// kept instances (with the OBB in degrees) and its dropped ones.
fn manifest_line<'a>(record: &'a ImageRecord, split: Split, image_rel: &Path) -> ManifestLine<'a> {
    ManifestLine {
        image: image_rel.to_string_lossy().into_owned(),
        split,
        source_index: record.source_index,
        variant: record.variant.tag(),
        width_px: record.labels.width_px,
        height_px: record.labels.height_px,
        augment: record.params.as_ref(),
        instances: record
            .labels
            .kept
            .iter()
            .map(|label| ManifestInstance {
                label,
                detector_label: DETECTOR_LABELS[label.class_index],
                obb: ManifestObb {
                    center_px: [label.obb.center_px.x, label.obb.center_px.y],
                    width_px: label.obb.width_px,
                    height_px: label.obb.height_px,
                    angle_deg: label.obb.angle_rad.to_degrees(),
                },
            })
            .collect(),
        dropped: &record.labels.dropped,
    }
}

/// Writes the recipe, manifest, report, README and the caller's extra
/// files into the staged root (after the data.yaml files).
fn write_metadata(
    root: &Path,
    cfg: &DatasetConfig,
    opts: &BuildOptions,
    report: &DatasetReport,
    manifest: &str,
) -> Result<(), DatasetError> {
    let config_toml = toml::to_string(cfg).map_err(|e| DatasetError::Serialize { what: "dataset config", message: e.to_string() })?;
    write_text(&root.join("dataset_config.toml"), &config_toml)?;
    write_text(&root.join("manifest.jsonl"), manifest)?;
    let report_json =
        serde_json::to_string_pretty(report).map_err(|e| DatasetError::Serialize { what: "report", message: e.to_string() })?;
    write_text(&root.join("report.json"), &(report_json + "\n"))?;
    write_text(&root.join("README.md"), &readme_text(report, &config_toml, opts.command.as_deref(), cfg.export.detect_tree))?;
    for (rel, text) in &opts.extra_files {
        if rel.is_absolute() || rel.components().any(|c| !matches!(c, std::path::Component::Normal(_))) {
            return Err(DatasetError::BadPath { path: rel.clone() });
        }
        let path = root.join(rel);
        if let Some(parent) = path.parent() {
            create_dir(parent)?;
        }
        write_text(&path, text)?;
    }
    Ok(())
}

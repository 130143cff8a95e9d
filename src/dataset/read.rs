//! Reading a dataset back: the trees `gen-dataset` writes (or a user edits)
//! checked the way Ultralytics will read them, before a detector is trained
//! on them. Ultralytics skips a corrupt label file with a warning, drops
//! duplicate lines, and treats a missing label file as a background image,
//! so a damaged dataset trains on less without failing; here each of those
//! is one error naming the file, the line and the field.
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::export::{images_dir, labels_dir, SplitCounts};
use super::split::Split;

/// What a label line holds after its class index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LabelFormat {
    /// The four corners of an oriented box: x1 y1 x2 y2 x3 y3 x4 y4.
    Obb,
    /// An axis-aligned box: cx cy w h.
    Detect,
}

impl LabelFormat {
    fn values(self) -> usize {
        match self {
            LabelFormat::Obb => 8,
            LabelFormat::Detect => 4,
        }
    }
}

/// One parsed label line: a class index and its normalized coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelLine {
    pub class: usize,
    pub values: Vec<f64>,
}

/// What is wrong with one line of a label file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LineProblem {
    #[error("the file is not UTF-8 text")]
    NotText,
    #[error("{found} fields, expected {expected} (a class index and {} coordinates)", expected - 1)]
    Fields { found: usize, expected: usize },
    #[error("the class index `{text}` is not a whole number")]
    Class { text: String },
    #[error("class {class} is not one of the dataset's {classes} classes")]
    ClassRange { class: usize, classes: usize },
    #[error("field {field} `{text}` is not a number")]
    Number { field: usize, text: String },
    #[error("field {field} is {value}, outside [0, 1] (coordinates are normalized by the image size)")]
    Range { field: usize, value: f64 },
    #[error("the box has no area")]
    Empty,
    #[error("a duplicate of line {of} (Ultralytics drops it)")]
    Duplicate { of: usize },
}

/// Parses one label file's text: one line per instance, blank lines skipped.
/// An error carries the 1-based line it is on.
pub fn parse_labels(bytes: &[u8], format: LabelFormat, classes: usize) -> Result<Vec<LabelLine>, (usize, LineProblem)> {
    let text = std::str::from_utf8(bytes).map_err(|_| (1, LineProblem::NotText))?;
    let mut lines: Vec<(usize, LabelLine)> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let number = i + 1;
        let fields: Vec<&str> = raw.split_whitespace().collect();
        if fields.is_empty() {
            continue;
        }
        let line = parse_line(&fields, format, classes).map_err(|p| (number, p))?;
        if let Some((of, _)) = lines.iter().find(|(_, l)| *l == line) {
            return Err((number, LineProblem::Duplicate { of: *of }));
        }
        lines.push((number, line));
    }
    Ok(lines.into_iter().map(|(_, l)| l).collect())
}

fn parse_line(fields: &[&str], format: LabelFormat, classes: usize) -> Result<LabelLine, LineProblem> {
    let expected = 1 + format.values();
    if fields.len() != expected {
        return Err(LineProblem::Fields { found: fields.len(), expected });
    }
    let class: usize = fields[0].parse().map_err(|_| LineProblem::Class { text: fields[0].chars().take(32).collect() })?;
    if class >= classes {
        return Err(LineProblem::ClassRange { class, classes });
    }
    let mut values = Vec::with_capacity(format.values());
    for (k, text) in fields[1..].iter().enumerate() {
        let field = k + 2;
        let value: f64 = text.parse().map_err(|_| LineProblem::Number { field, text: text.chars().take(32).collect() })?;
        if !(0.0..=1.0).contains(&value) {
            return Err(LineProblem::Range { field, value });
        }
        values.push(value);
    }
    let area = match format {
        LabelFormat::Obb => {
            // The shoelace formula over the four corners.
            (0..4).map(|i| values[2 * i] * values[(2 * i + 3) % 8] - values[(2 * i + 2) % 8] * values[2 * i + 1]).sum::<f64>().abs() / 2.0
        }
        LabelFormat::Detect => values[2] * values[3],
    };
    if area <= 0.0 {
        return Err(LineProblem::Empty);
    }
    Ok(LabelLine { class, values })
}

/// A dataset tree that did not read back.
#[derive(Debug, thiserror::Error)]
pub enum DatasetReadError {
    #[error("{path}: line {line}: {problem}")]
    Label { path: PathBuf, line: usize, problem: LineProblem },
    #[error("{image}: no label file {label} (an image without instances has an empty one)")]
    MissingLabel { image: PathBuf, label: PathBuf },
    #[error("{label}: a label file without its image in {images}")]
    OrphanLabel { label: PathBuf, images: PathBuf },
    #[error("{path}: cannot read the image: {message}")]
    Image { path: PathBuf, message: String },
    #[error("{path}: {field}: {message}")]
    Yaml { path: PathBuf, field: &'static str, message: String },
    #[error("cannot read {path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> DatasetReadError + '_ {
    move |error| DatasetReadError::Io { path: path.to_path_buf(), error }
}

/// What a tree holds, as read back.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct TreeCounts {
    pub images: SplitCounts,
    pub instances: SplitCounts,
    /// Images whose label file is empty.
    pub background_images: SplitCounts,
    /// Instances per class index, over all splits.
    pub per_class: Vec<usize>,
}

/// The image suffixes Ultralytics reads (ultralytics.data.utils.IMG_FORMATS).
const IMAGE_SUFFIXES: &[&str] = &["bmp", "dng", "jpeg", "jpg", "mpo", "png", "tif", "tiff", "webp", "pfm", "heic"];

/// Reads the tree whose `data.yaml` is `yaml`: its `path` (when absolute) must
/// be the yaml's folder, each split's images folder (`train`, `val`, `test`;
/// gen-dataset's `images/<split>` when absent) must hold only images with a
/// label file each, and every label file must parse (`parse_labels`).
pub fn read_tree(yaml: &Path, format: LabelFormat, classes: usize) -> Result<TreeCounts, DatasetReadError> {
    let root = yaml.parent().unwrap_or(Path::new("."));
    let text = std::fs::read(yaml).map_err(io(yaml))?;
    let text =
        String::from_utf8(text).map_err(|_| DatasetReadError::Yaml { path: yaml.into(), field: "text", message: "not UTF-8".into() })?;
    let yaml_field = |key: &'static str| top_level_value(&text, key);
    if let Some(path) = yaml_field("path").filter(|p| Path::new(p).is_absolute()) {
        let same = std::fs::canonicalize(&path).ok().zip(std::fs::canonicalize(root).ok()).is_some_and(|(a, b)| a == b);
        if !same {
            return Err(DatasetReadError::Yaml {
                path: yaml.into(),
                field: "path",
                message: format!(
                    "{path} is not this dataset's folder {}: Ultralytics would read it; set it to this folder or delete the line",
                    root.display()
                ),
            });
        }
    }
    let mut counts = TreeCounts { per_class: vec![0; classes], ..TreeCounts::default() };
    for split in Split::ALL {
        let key = split.dir_name();
        let rel = match yaml_field(key) {
            Some(v) if !v.is_empty() && Path::new(&v).is_relative() && !v.split('/').any(|c| c == "..") => PathBuf::from(v),
            Some(v) if !v.is_empty() => {
                return Err(DatasetReadError::Yaml {
                    path: yaml.into(),
                    field: key,
                    message: format!("`{v}` is not a folder inside the dataset"),
                })
            }
            _ => images_dir(split),
        };
        let images = root.join(&rel);
        let labels = root.join(label_folder(&rel).unwrap_or_else(|| labels_dir(split)));
        let (n_images, n_instances, n_background) = read_split(&images, &labels, format, &mut counts.per_class)?;
        counts.images.add(split, n_images);
        counts.instances.add(split, n_instances);
        counts.background_images.add(split, n_background);
    }
    Ok(counts)
}

/// Ultralytics' label folder of an images folder: its last `images`
/// component replaced by `labels`.
fn label_folder(images: &Path) -> Option<PathBuf> {
    let parts: Vec<_> = images.components().collect();
    let at = parts.iter().rposition(|c| c.as_os_str() == "images")?;
    Some(parts.iter().enumerate().map(|(i, c)| if i == at { "labels".as_ref() } else { c.as_os_str() }).collect())
}

/// The value of a top-level `key: value` line of a yaml file, unquoted.
fn top_level_value(text: &str, key: &str) -> Option<String> {
    let line = text.lines().find(|l| l.strip_prefix(key).is_some_and(|rest| rest.starts_with(':')))?;
    let value = line[key.len() + 1..].split(" #").next().unwrap_or("").trim();
    Some(match value.as_bytes() {
        [b'\'', .., b'\''] if value.len() >= 2 => value[1..value.len() - 1].replace("''", "'"),
        [b'"', .., b'"'] if value.len() >= 2 => value[1..value.len() - 1].to_string(),
        _ => value.to_string(),
    })
}

fn sorted_files(dir: &Path) -> Result<Vec<PathBuf>, DatasetReadError> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io(dir))? {
        let path = entry.map_err(io(dir))?.path();
        if path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

fn has_suffix(path: &Path, suffixes: &[&str]) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| suffixes.contains(&e.to_ascii_lowercase().as_str()))
}

/// Images, instances and background images of one split.
fn read_split(
    images: &Path,
    labels: &Path,
    format: LabelFormat,
    per_class: &mut [usize],
) -> Result<(usize, usize, usize), DatasetReadError> {
    let (mut n_images, mut n_instances, mut n_background) = (0, 0, 0);
    let mut stems = BTreeSet::new();
    for image in sorted_files(images)?.into_iter().filter(|p| has_suffix(p, IMAGE_SUFFIXES)) {
        check_image(&image)?;
        let stem = image.file_stem().unwrap_or_default().to_os_string();
        let label = labels.join(&stem).with_extension("txt");
        if !label.is_file() {
            return Err(DatasetReadError::MissingLabel { image, label });
        }
        let bytes = std::fs::read(&label).map_err(io(&label))?;
        let lines = parse_labels(&bytes, format, per_class.len()).map_err(|(line, problem)| DatasetReadError::Label {
            path: label.clone(),
            line,
            problem,
        })?;
        for l in &lines {
            per_class[l.class] += 1;
        }
        n_images += 1;
        n_instances += lines.len();
        n_background += lines.is_empty() as usize;
        stems.insert(stem);
    }
    if labels.is_dir() {
        for label in sorted_files(labels)?.into_iter().filter(|p| has_suffix(p, &["txt"])) {
            if !stems.contains(label.file_stem().unwrap_or_default()) {
                return Err(DatasetReadError::OrphanLabel { label, images: images.to_path_buf() });
            }
        }
    }
    Ok((n_images, n_instances, n_background))
}

/// The image's header decodes to a non-empty size (formats this build cannot
/// decode are left to Ultralytics).
fn check_image(path: &Path) -> Result<(), DatasetReadError> {
    let bad = |message: String| DatasetReadError::Image { path: path.to_path_buf(), message };
    let reader = image::ImageReader::open(path).map_err(io(path))?.with_guessed_format().map_err(io(path))?;
    match reader.into_dimensions() {
        Ok((w, h)) if w > 0 && h > 0 => Ok(()),
        Ok(_) => Err(bad("the image has no pixels".into())),
        Err(image::ImageError::Unsupported(_)) => Ok(()),
        Err(e) => Err(bad(e.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obb_and_detect_lines_parse_and_each_problem_names_its_line_and_field() {
        let obb = b"0 0.1 0.1 0.3 0.1 0.3 0.2 0.1 0.2\n\n3 0.5 0.5 0.6 0.5 0.6 0.7 0.5 0.7\n";
        let lines = parse_labels(obb, LabelFormat::Obb, 5).unwrap();
        assert_eq!(lines.len(), 2);
        assert_eq!(lines[1].class, 3);
        assert_eq!(parse_labels(b"1 0.5 0.5 0.2 0.1", LabelFormat::Detect, 5).unwrap()[0].values, vec![0.5, 0.5, 0.2, 0.1]);
        let err = |text: &[u8], format| parse_labels(text, format, 5).unwrap_err();
        assert_eq!(err(b"0 0.5 0.5 0.2", LabelFormat::Detect), (1, LineProblem::Fields { found: 4, expected: 5 }));
        assert_eq!(err(b"\n1.5 0.5 0.5 0.2 0.1", LabelFormat::Detect), (2, LineProblem::Class { text: "1.5".into() }));
        assert_eq!(err(b"5 0.5 0.5 0.2 0.1", LabelFormat::Detect), (1, LineProblem::ClassRange { class: 5, classes: 5 }));
        assert_eq!(err(b"0 0.5 x 0.2 0.1", LabelFormat::Detect), (1, LineProblem::Number { field: 3, text: "x".into() }));
        assert_eq!(err(b"0 0.5 0.5 1.2 0.1", LabelFormat::Detect).1, LineProblem::Range { field: 4, value: 1.2 });
        assert!(matches!(err(b"0 0.5 0.5 NaN 0.1", LabelFormat::Detect).1, LineProblem::Range { field: 4, .. }));
        assert_eq!(err(b"0 0.5 0.5 0 0.1", LabelFormat::Detect).1, LineProblem::Empty);
        // Four corners on one line: no area.
        assert_eq!(err(b"0 0.1 0.1 0.2 0.2 0.3 0.3 0.4 0.4", LabelFormat::Obb).1, LineProblem::Empty);
        assert_eq!(err(b"0 0.5 0.5 0.2 0.1\n0 0.5 0.5 0.2 0.1\n", LabelFormat::Detect), (2, LineProblem::Duplicate { of: 1 }));
        assert_eq!(err(b"0 0.5\xff", LabelFormat::Detect).1, LineProblem::NotText);
    }

    #[test]
    fn yaml_values_and_label_folders_follow_ultralytics() {
        let yaml = "# c\npath: '/a/b''s'\ntrain: images/train\nval: \"x/images/val\" # c\nnames:\n  0: can\n";
        assert_eq!(top_level_value(yaml, "path").unwrap(), "/a/b's");
        assert_eq!(top_level_value(yaml, "val").unwrap(), "x/images/val");
        assert_eq!(top_level_value(yaml, "test"), None);
        assert_eq!(top_level_value(yaml, "name"), None);
        assert_eq!(label_folder(Path::new("x/images/val")).unwrap(), Path::new("x/labels/val"));
        assert_eq!(label_folder(Path::new("images/a/images/b")).unwrap(), Path::new("images/a/labels/b"));
        assert_eq!(label_folder(Path::new("pictures/val")), None);
    }
}

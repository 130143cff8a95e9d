//! Run metrics: a CSV file, TensorBoard event files, and a PNG learning
//! curve. The event writer is ours (TFRecord framing with masked CRC-32C
//! around hand-encoded `Event` protobufs: wall_time, step, one scalar
//! `Summary.Value`), a few dozen lines instead of a stale dependency tree.
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::Path;

use serde::Serialize;

use crate::util::{write_file, WriteError};

/// Encodes a protobuf varint.
fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c::crc32c(data);
    (c.rotate_right(15)).wrapping_add(0xa282_ead8)
}

/// One TFRecord: length, masked CRC of the length, data, masked CRC of the data.
fn record(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = Vec::with_capacity(data.len() + 16);
    out.extend_from_slice(&len);
    out.extend_from_slice(&masked_crc(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc(data).to_le_bytes());
    out
}

/// `Event { wall_time: 1, step: 2, file_version: 3 | summary: 5 }`.
fn event(wall_time: f64, step: i64, payload: EventPayload) -> Vec<u8> {
    let mut e = Vec::new();
    e.push(0x09);
    e.extend_from_slice(&wall_time.to_le_bytes());
    e.push(0x10);
    varint(step as u64, &mut e);
    match payload {
        EventPayload::FileVersion(v) => {
            e.push(0x1a);
            varint(v.len() as u64, &mut e);
            e.extend_from_slice(v.as_bytes());
        }
        EventPayload::Scalar(tag, value) => {
            // Summary.Value { tag: 1, simple_value: 2 }
            let mut val = vec![0x0a];
            varint(tag.len() as u64, &mut val);
            val.extend_from_slice(tag.as_bytes());
            val.push(0x15);
            val.extend_from_slice(&value.to_le_bytes());
            // Summary { value: 1 }
            let mut summary = vec![0x0a];
            varint(val.len() as u64, &mut summary);
            summary.extend_from_slice(&val);
            e.push(0x2a);
            varint(summary.len() as u64, &mut e);
            e.extend_from_slice(&summary);
        }
    }
    e
}

enum EventPayload<'a> {
    FileVersion(&'a str),
    Scalar(&'a str, f32),
}

/// Writes TensorBoard scalars to `dir/events.out.tfevents.<time>.beltgrasp`.
pub struct EventWriter {
    out: BufWriter<File>,
}

impl EventWriter {
    pub fn create(dir: &Path, wall_time: f64) -> std::io::Result<EventWriter> {
        std::fs::create_dir_all(dir)?;
        let path = dir.join(format!("events.out.tfevents.{}.beltgrasp", wall_time as u64));
        let mut out = BufWriter::new(OpenOptions::new().create(true).append(true).open(path)?);
        out.write_all(&record(&event(wall_time, 0, EventPayload::FileVersion("brain.Event:2"))))?;
        Ok(EventWriter { out })
    }

    pub fn scalar(&mut self, tag: &str, step: i64, value: f64, wall_time: f64) -> std::io::Result<()> {
        self.out.write_all(&record(&event(wall_time, step, EventPayload::Scalar(tag, value as f32))))
    }

    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// What one update did.
#[derive(Debug, Clone, Serialize)]
pub struct UpdateStats {
    pub update: u64,
    pub num_updates: u64,
    pub global_step: u64,
    pub sps: f64,
    /// Over the episodes that ended in this update's rollout (NaN if none).
    pub success_rate: f64,
    pub collision_rate: f64,
    pub episodic_return: f64,
    pub episodic_length: f64,
    pub episodes: usize,
    /// Episodes truncated because the physics blew up.
    pub physics_blowups: usize,
    pub value_loss: f64,
    pub policy_loss: f64,
    pub entropy: f64,
    pub approx_kl: f64,
    pub clipfrac: f64,
    pub explained_variance: f64,
    /// Seconds spent in the rollout (of which `physics_s` inside the
    /// vectorized env's step) and in the update.
    pub env_s: f64,
    pub physics_s: f64,
    /// Seconds of the rollout's policy forward passes (actions, values, bootstrap values).
    pub forward_s: f64,
    pub update_s: f64,
    /// The off-policy learners' mean Q1 of the sampled batches, SAC's
    /// temperature and its loss (NaN for PPO).
    pub qf1_value: f64,
    pub alpha: f64,
    pub alpha_loss: f64,
    /// Seconds of training up to this update, over every session of the run.
    pub wall_s: f64,
}

/// Metrics of one update, in cleanrl's key names.
/// A column's key and the figure of an update it holds.
pub type Column = (&'static str, fn(&UpdateStats) -> f64);

/// The CSV's columns and the TensorBoard tags (cleanrl's keys), in order,
/// each with the figure of an update it holds.
pub const COLUMNS: [Column; 19] = [
    ("global_step", |s| s.global_step as f64),
    ("update", |s| s.update as f64),
    ("charts/success_rate", |s| s.success_rate),
    ("charts/collision_rate", |s| s.collision_rate),
    ("charts/episodic_return", |s| s.episodic_return),
    ("charts/episodic_length", |s| s.episodic_length),
    ("charts/episodes", |s| s.episodes as f64),
    ("charts/SPS", |s| s.sps),
    ("losses/value_loss", |s| s.value_loss),
    ("losses/policy_loss", |s| s.policy_loss),
    ("losses/entropy", |s| s.entropy),
    ("losses/approx_kl", |s| s.approx_kl),
    ("losses/clipfrac", |s| s.clipfrac),
    ("losses/explained_variance", |s| s.explained_variance),
    ("charts/physics_blowups", |s| s.physics_blowups as f64),
    ("losses/qf1_values", |s| s.qf1_value),
    ("losses/alpha", |s| s.alpha),
    ("losses/alpha_loss", |s| s.alpha_loss),
    ("time/wall_s", |s| s.wall_s),
];

/// CSV + TensorBoard for one run directory.
pub struct RunLogger {
    csv: BufWriter<File>,
    events: EventWriter,
}

impl RunLogger {
    /// Opens (appending, for resumed runs) `dir/metrics.csv` and `dir/tb/`.
    pub fn open(dir: &Path, wall_time: f64) -> std::io::Result<RunLogger> {
        let csv_path = dir.join("metrics.csv");
        let header = COLUMNS.iter().map(|(key, _)| *key).collect::<Vec<_>>().join(",");
        // No header yet (a new run, or one killed before its header reached
        // the disk): the file is replaced by the header alone, atomically.
        let existing = std::fs::read_to_string(&csv_path).unwrap_or_default();
        if existing.lines().next().is_none_or(|l| l.trim().is_empty()) {
            write_file(&csv_path, format!("{header}\n")).map_err(|e| std::io::Error::other(e.to_string()))?;
        } else {
            widen_csv(&csv_path, &header)?;
        }
        let csv = BufWriter::new(OpenOptions::new().append(true).open(&csv_path)?);
        Ok(RunLogger { csv, events: EventWriter::create(&dir.join("tb"), wall_time)? })
    }

    /// One update's row; its finite figures also go to TensorBoard at its
    /// global step (all but the first two columns).
    pub fn log(&mut self, stats: &UpdateStats, wall_time: f64) -> std::io::Result<()> {
        let row: Vec<String> = COLUMNS.iter().map(|(_, value)| format!("{}", value(stats))).collect();
        writeln!(self.csv, "{}", row.join(","))?;
        let step = stats.global_step as i64;
        for (key, value) in COLUMNS.iter().skip(2) {
            let v = value(stats);
            if v.is_finite() {
                self.events.scalar(key, step, v, wall_time)?;
            }
        }
        self.csv.flush()?;
        self.events.flush()
    }
}

/// A run's CSV from a version with fewer columns (ours a superset, the old
/// ones first): its header becomes ours and its rows get NaN for the new
/// columns, so a resumed run's rows line up.
fn widen_csv(csv: &Path, header: &str) -> std::io::Result<()> {
    let text = std::fs::read_to_string(csv)?;
    let old = text.lines().next().unwrap_or("");
    if old == header || !header.starts_with(&format!("{old},")) {
        return Ok(());
    }
    let added = header.split(',').count() - old.split(',').count();
    let pad = ",NaN".repeat(added);
    let rows = text.lines().skip(1).map(|l| format!("{l}{pad}\n"));
    let widened: String = std::iter::once(format!("{header}\n")).chain(rows).collect();
    write_file(csv, widened).map_err(|e| std::io::Error::other(e.to_string()))
}

/// Reads a protobuf varint at `*at`, advancing it.
fn read_varint(data: &[u8], at: &mut usize) -> Option<u64> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let b = *data.get(*at)?;
        *at += 1;
        v |= u64::from(b & 0x7f) << shift;
        if b < 0x80 {
            return Some(v);
        }
    }
    None
}

/// The fields of one protobuf message: (field number, varint value or the
/// bytes of a length-delimited / fixed field). None if malformed.
fn fields(data: &[u8]) -> Option<Vec<(u64, u64, &[u8])>> {
    let mut out = Vec::new();
    let mut at = 0;
    while at < data.len() {
        let key = read_varint(data, &mut at)?;
        let (field, wire) = (key >> 3, key & 7);
        match wire {
            0 => out.push((field, read_varint(data, &mut at)?, &data[at..at])),
            1 | 5 => {
                let n = if wire == 1 { 8 } else { 4 };
                out.push((field, 0, data.get(at..at + n)?));
                at += n;
            }
            2 => {
                let n = read_varint(data, &mut at)? as usize;
                out.push((field, 0, data.get(at..at + n)?));
                at += n;
            }
            _ => return None,
        }
    }
    Some(out)
}

/// The whole records of an event file, in order (a record cut short by a
/// killed writer ends the list), each with its event's step.
fn records(bytes: &[u8]) -> Vec<(&[u8], i64)> {
    let mut out = Vec::new();
    let mut at = 0;
    while at + 12 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes")) as usize;
        let end = at + 12 + len + 4;
        if end > bytes.len() {
            break;
        }
        let data = &bytes[at + 12..at + 12 + len];
        let step = fields(data).and_then(|f| f.iter().find(|(n, _, _)| *n == 2).map(|(_, v, _)| *v as i64)).unwrap_or(0);
        out.push((&bytes[at..end], step));
        at = end;
    }
    out
}

/// The scalars of a run's TensorBoard folder as (tag, step, value), file by
/// file in name order (what TensorBoard would read).
pub fn read_scalars(tb_dir: &Path) -> std::io::Result<Vec<(String, i64, f32)>> {
    let mut files: Vec<_> = std::fs::read_dir(tb_dir)?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    files.sort();
    let mut out = Vec::new();
    for file in files {
        let bytes = std::fs::read(&file)?;
        for (record, step) in records(&bytes) {
            let Some(event) = fields(&record[12..record.len() - 4]) else { continue };
            for (_, _, summary) in event.iter().filter(|(n, _, _)| *n == 5) {
                for (_, _, value) in fields(summary).unwrap_or_default().iter().filter(|(n, _, _)| *n == 1) {
                    let f = fields(value).unwrap_or_default();
                    let tag = f.iter().find(|(n, _, _)| *n == 1).map(|(_, _, b)| String::from_utf8_lossy(b).into_owned());
                    let v = f.iter().find(|(n, _, _)| *n == 2).and_then(|(_, _, b)| <[u8; 4]>::try_from(*b).ok()).map(f32::from_le_bytes);
                    if let (Some(tag), Some(v)) = (tag, v) {
                        out.push((tag, step, v));
                    }
                }
            }
        }
    }
    Ok(out)
}

/// Cuts a resumed run's logs back to its checkpoint. A run killed after its
/// last checkpoint has logged updates that the resumed run logs again:
/// metrics.csv keeps its header and the rows up to `update` (a row cut
/// short by the kill goes too), and every TensorBoard event file keeps its
/// events up to `global_step`. Files are rewritten atomically, and only when
/// something goes.
pub fn truncate_to(dir: &Path, update: u64, global_step: u64) -> Result<(), WriteError> {
    let csv = dir.join("metrics.csv");
    if let Ok(text) = std::fs::read_to_string(&csv) {
        let mut lines = text.lines();
        let header = lines.next().unwrap_or("");
        let width = header.split(',').count();
        let kept: Vec<&str> = lines
            .filter(|l| {
                let cells: Vec<&str> = l.split(',').collect();
                cells.len() == width && cells.get(1).and_then(|u| u.parse::<f64>().ok()).is_some_and(|u| u <= update as f64)
            })
            .collect();
        let rewritten: String = std::iter::once(header).chain(kept).map(|l| format!("{l}\n")).collect();
        if rewritten != text {
            write_file(&csv, rewritten)?;
        }
    }
    let tb = dir.join("tb");
    for file in std::fs::read_dir(&tb).into_iter().flatten().filter_map(|e| e.ok().map(|e| e.path())) {
        let Ok(bytes) = std::fs::read(&file) else { continue };
        let kept: Vec<u8> =
            records(&bytes).into_iter().filter(|(_, step)| *step <= global_step as i64).flat_map(|(r, _)| r.to_vec()).collect();
        if kept != bytes {
            write_file(&file, kept)?;
        }
    }
    Ok(())
}

/// Reads `global_step` and one column back from a metrics CSV.
pub fn read_curve(csv: &Path, column: &str) -> std::io::Result<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(csv)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = header.iter().position(|h| *h == column).unwrap_or(usize::MAX);
    Ok(lines
        .filter_map(|l| {
            let f: Vec<f64> = l.split(',').filter_map(|v| v.parse().ok()).collect();
            (col < f.len()).then(|| (f[0], f[col]))
        })
        .filter(|(_, v)| v.is_finite())
        .collect())
}

/// Draws the success-rate learning curve to a PNG (encoded in memory, then
/// written atomically).
pub fn plot_curve(points: &[(f64, f64)], title: &str, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    crate::util::ensure_font()?;
    let (w, h) = (900u32, 560u32);
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let max_x = points.iter().map(|p| p.0).fold(1.0, f64::max);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..max_x, 0.0..1.0)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("environment steps")
            .y_desc("success rate")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| e.to_string())?;
        chart.draw_series(LineSeries::new(points.iter().copied(), BLUE.stroke_width(2))).map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    let mut png = Vec::new();
    image::ImageEncoder::write_image(image::codecs::png::PngEncoder::new(&mut png), &rgb, w, h, image::ExtendedColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    write_file(path, png).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csv_left_without_its_header_by_a_kill_gets_it_back() {
        let dir = std::env::temp_dir().join(format!("beltgrasp-logger-headerless-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let header = COLUMNS.iter().map(|(key, _)| *key).collect::<Vec<_>>().join(",");
        for left in ["", "\n"] {
            std::fs::write(dir.join("metrics.csv"), left).unwrap();
            drop(RunLogger::open(&dir, 1.0).unwrap());
            assert_eq!(std::fs::read_to_string(dir.join("metrics.csv")).unwrap(), format!("{header}\n"), "{left:?}");
        }
        // A whole header is kept as it is.
        drop(RunLogger::open(&dir, 1.0).unwrap());
        assert_eq!(std::fs::read_to_string(dir.join("metrics.csv")).unwrap(), format!("{header}\n"));
    }

    #[test]
    fn a_csv_of_an_older_version_is_widened_to_the_current_columns() {
        let dir = std::env::temp_dir().join(format!("beltgrasp-logger-widen-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let keys: Vec<&str> = COLUMNS.iter().map(|(k, _)| *k).collect();
        let old = keys[..14].join(",");
        std::fs::write(dir.join("metrics.csv"), format!("{old}\n{}\n", ["1"; 14].join(","))).unwrap();
        drop(RunLogger::open(&dir, 1.0).unwrap());
        let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
        let pad = ",NaN".repeat(keys.len() - 14);
        assert_eq!(text, format!("{}\n{}{pad}\n", keys.join(","), ["1"; 14].join(",")));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn truncation_keeps_the_logs_up_to_the_checkpoint_and_drops_a_torn_tail() {
        let dir = std::env::temp_dir().join(format!("beltgrasp-logger-truncate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let csv = "global_step,update,x\n128,1,0.5\n256,2,0.25\n384,3,0.1\n512,4";
        std::fs::write(dir.join("metrics.csv"), csv).unwrap();
        let mut w = EventWriter::create(&dir.join("tb"), 1.0).unwrap();
        for step in [128, 256, 384] {
            w.scalar("charts/episodes", step, step as f64, 2.0).unwrap();
        }
        w.flush().unwrap();
        drop(w);
        // A record torn by a kill at the end of the file.
        let file = std::fs::read_dir(dir.join("tb")).unwrap().next().unwrap().unwrap().path();
        let mut bytes = std::fs::read(&file).unwrap();
        bytes.extend_from_slice(&record(&event(3.0, 512, EventPayload::Scalar("charts/episodes", 1.0)))[..20]);
        std::fs::write(&file, bytes).unwrap();
        truncate_to(&dir, 2, 256).unwrap();
        assert_eq!(std::fs::read_to_string(dir.join("metrics.csv")).unwrap(), "global_step,update,x\n128,1,0.5\n256,2,0.25\n");
        let steps: Vec<i64> = read_scalars(&dir.join("tb")).unwrap().iter().map(|(_, s, _)| *s).collect();
        assert_eq!(steps, [128, 256]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn crc32c_mask_of_the_empty_string() {
        // crc32c("") = 0; masked: rotr(0, 15) + 0xa282ead8.
        assert_eq!(masked_crc(b""), 0xa282_ead8);
        // Known value: crc32c("123456789") = 0xE3069283.
        assert_eq!(crc32c::crc32c(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn scalar_event_encodes_its_fields() {
        let e = event(1.5, 300, EventPayload::Scalar("a/b", 0.25));
        assert_eq!(e[0], 0x09);
        assert_eq!(&e[1..9], &1.5f64.to_le_bytes());
        assert_eq!(e[9], 0x10);
        assert_eq!(&e[10..12], &[0xac, 0x02]); // 300 as a varint
        assert_eq!(e[12], 0x2a);
        assert!(e.windows(4).any(|w| w == 0.25f32.to_le_bytes()));
    }
}

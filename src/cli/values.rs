//! Typed flag values: each parser turns the text of a flag into a checked
//! value or one message, so clap refuses a bad flag before any work starts.
use std::ops::RangeInclusive;

use clap::builder::RangedU64ValueParser;

use beltgrasp::app::arms::{Fig15Arm, Fig16Arm, PhysicsSetting};
use beltgrasp::app::record::{frame_rate_ok, video_format, MAX_FPS};
use beltgrasp::scene::MAX_SPEED_MPS;
use beltgrasp::scene::{Axis, ObjectKind, Range, Vibration, VibrationMode};
use beltgrasp::task::PAPER_SPEED_BINS;

/// A count flag within `range` (`--envs`, `--frames`, ...).
pub fn count(range: RangeInclusive<u64>) -> RangedU64ValueParser<usize> {
    RangedU64ValueParser::<usize>::new().range(range)
}

/// An `f64` flag in `[lo, hi]` (`hi_open`: in `[lo, hi)`), with its unit in the message.
pub fn number_in(
    lo: f64,
    hi: f64,
    hi_open: bool,
    unit: &'static str,
) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |s: &str| {
        let v: f64 = s.trim().parse().map_err(|_| format!("{s:?} is not a number"))?;
        let inside = v >= lo && if hi_open { v < hi } else { v <= hi };
        if inside {
            Ok(v)
        } else {
            Err(format!("{v}{unit} is outside [{lo}, {hi}{}", if hi_open { ")" } else { "]" }))
        }
    }
}

/// An object kind by name: can, carton, apple, prism or cylinder.
pub fn object(s: &str) -> Result<ObjectKind, String> {
    ObjectKind::from_name(s.trim()).ok_or_else(|| {
        let names: Vec<&str> = ObjectKind::ALL.iter().map(|k| k.name()).collect();
        format!("unknown object {s:?}: expected one of {}", names.join(", "))
    })
}

/// `OBJECT=PATH`: a policy for one object's rows.
pub fn object_checkpoint(s: &str) -> Result<(ObjectKind, std::path::PathBuf), String> {
    let (k, path) = s.split_once('=').ok_or_else(|| format!("{s:?} is not OBJECT=CHECKPOINT (for example prism=models/stage2-prism)"))?;
    if path.trim().is_empty() {
        return Err(format!("{s:?} names no checkpoint after '='"));
    }
    Ok((object(k)?, std::path::PathBuf::from(path.trim())))
}

/// A belt speed in m/s, one value ("0.05") or a range ("0.03-0.05"), within
/// [0, MAX_SPEED_MPS] and low end first.
pub fn speed(s: &str) -> Result<Range, String> {
    // A '-' after the first character separates the ends; a leading one is a sign.
    let t = s.trim();
    let parts: Vec<&str> = match t.get(1..).and_then(|rest| rest.find('-')) {
        Some(i) => vec![t[..=i].trim(), t[i + 2..].trim()],
        None => vec![t],
    };
    let nums: Result<Vec<f64>, _> = parts.iter().map(|p| p.parse::<f64>()).collect();
    let range = match (parts.len(), nums) {
        (1, Ok(v)) => Range::fixed(v[0]),
        (2, Ok(v)) => Range::new(v[0], v[1]),
        _ => return Err(format!("{s:?}: expected a speed like 0.05 or a range like 0.03-0.05 (m/s)")),
    };
    if !(range.min >= 0.0 && range.max <= MAX_SPEED_MPS) {
        return Err(format!("{s} m/s is outside [0, {MAX_SPEED_MPS}] m/s"));
    }
    if range.min > range.max {
        return Err(format!("{s:?}: the low end {} exceeds the high end {}", range.min, range.max));
    }
    Ok(range)
}

/// Speed bins (min, max) in m/s.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedBins(pub Vec<(f64, f64)>);

/// Speed bins: "paper" (PAPER.md Table 4's eight) or a comma-separated list
/// of speeds / ranges as [`speed`] ("0.03-0.05,0.18-0.22").
pub fn speed_bins(s: &str) -> Result<SpeedBins, String> {
    if s.trim() == "paper" {
        return Ok(SpeedBins(PAPER_SPEED_BINS.to_vec()));
    }
    s.split(',')
        .map(|p| speed(p).map(|r| (r.min, r.max)))
        .collect::<Result<Vec<_>, _>>()
        .map(SpeedBins)
        .map_err(|e| format!("expected \"paper\" or speeds like 0.03-0.05,0.18-0.22: {e}"))
}

/// A vibration "AXIS,AMPLITUDE_M[,observation|body]" at 2 Hz, amplitude in (0, 0.1] m.
pub fn vibration(s: &str) -> Result<Vibration, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let expected = || format!("{s:?}: expected AXIS,AMPLITUDE_M[,observation|body] like z,0.01,body");
    let (axis, amp, mode) = match parts.as_slice() {
        [a, m] => (*a, *m, "observation"),
        [a, m, mode] => (*a, *m, *mode),
        _ => return Err(expected()),
    };
    let axis = match axis {
        "x" => Axis::X,
        "y" => Axis::Y,
        "z" => Axis::Z,
        _ => return Err(format!("{s:?}: the axis is x, y or z")),
    };
    let amplitude_m: f64 = amp.parse().map_err(|_| expected())?;
    if !(amplitude_m > 0.0 && amplitude_m <= 0.1) {
        return Err(format!("{s:?}: the amplitude {amplitude_m} m is outside (0, 0.1]"));
    }
    let mode = match mode {
        "observation" => VibrationMode::Observation,
        "body" => VibrationMode::Body,
        _ => return Err(format!("{s:?}: the mode is observation or body")),
    };
    Ok(Vibration { axis, amplitude_m, frequency_hz: 2.0, mode })
}

/// A window of time "a-b" in seconds, 0 <= a < b <= 3600.
pub fn seconds_window(s: &str) -> Result<Range, String> {
    let (a, b) = s.split_once('-').ok_or_else(|| format!("{s:?}: expected a window like 1.0-1.5 (s)"))?;
    let (a, b) = (a.trim().parse::<f64>(), b.trim().parse::<f64>());
    match (a, b) {
        (Ok(a), Ok(b)) if a >= 0.0 && a < b && b <= 3600.0 => Ok(Range::new(a, b)),
        _ => Err(format!("{s:?}: expected a window a-b in seconds with 0 <= a < b <= 3600")),
    }
}

/// An angle range in degrees, "min,max" with min <= max.
pub fn degree_range(s: &str) -> Result<Range, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("{s:?}: expected \"min,max\" in degrees"))?;
    match v.as_slice() {
        [lo, hi] if lo.is_finite() && hi.is_finite() && lo <= hi => Ok(Range::new(*lo, *hi)),
        _ => Err(format!("{s:?}: expected \"min,max\" in degrees with min <= max")),
    }
}

/// The detector's input size: a positive multiple of its stride, 32.
pub fn image_size(s: &str) -> Result<u32, String> {
    match s.trim().parse::<u32>() {
        Ok(v) if v > 0 && v % 32 == 0 && v <= 4096 => Ok(v),
        _ => Err(format!("{s:?}: expected a multiple of 32 (the model's stride) in 32..=4096")),
    }
}

/// A video file to write: a .gif or an .mp4.
pub fn video_path(s: &str) -> Result<std::path::PathBuf, String> {
    let path = std::path::PathBuf::from(s);
    match video_format(&path) {
        Some(_) => Ok(path),
        None => Err(format!("{s}: the video must be a .gif or an .mp4")),
    }
}

/// A video's frame rate: in (0, `MAX_FPS`] frames per second.
pub fn frame_rate(s: &str) -> Result<f64, String> {
    let v = number_in(0.0, MAX_FPS, false, " fps")(s)?;
    if frame_rate_ok(v) {
        Ok(v)
    } else {
        Err(format!("{v} fps is outside (0, {MAX_FPS}]"))
    }
}

/// A Fig. 15 arm by its name.
pub fn fig15_arm(s: &str) -> Result<Fig15Arm, String> {
    Fig15Arm::from_name(s).ok_or_else(|| format!("unknown arm {s:?}; the arms are: {}", Fig15Arm::ALL.map(Fig15Arm::name).join(", ")))
}

/// A Fig. 16 arm by its name.
pub fn fig16_arm(s: &str) -> Result<Fig16Arm, String> {
    Fig16Arm::from_name(s).ok_or_else(|| format!("unknown arm {s:?}; the arms are: {}", Fig16Arm::ALL.map(Fig16Arm::name).join(", ")))
}

/// A physics experiment setting ("parity", "it10", "dt120-it10-kp", ...).
pub fn physics_setting(s: &str) -> Result<PhysicsSetting, String> {
    s.parse().map_err(|e: beltgrasp::app::arms::PhysicsSettingError| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speeds_parse_as_one_value_or_a_range_and_refuse_nonsense() {
        assert_eq!(speed("0.05").unwrap(), Range::fixed(0.05));
        assert_eq!(speed("0.03-0.05").unwrap(), Range::new(0.03, 0.05));
        assert!(speed("0.05-0.03").unwrap_err().contains("exceeds"));
        assert!(speed("-0.1").unwrap_err().contains("outside"));
        assert!(speed("0.1--0.2").is_err());
        assert!(speed("2").unwrap_err().contains("[0, 1]"));
        assert!(speed("fast").is_err());
        assert_eq!(speed_bins("paper").unwrap().0.len(), 8);
        assert_eq!(speed_bins("0.1").unwrap(), SpeedBins(vec![(0.1, 0.1)]));
        assert_eq!(speed_bins("0.03-0.05, 0.18-0.22").unwrap(), SpeedBins(vec![(0.03, 0.05), (0.18, 0.22)]));
        assert!(speed_bins("0.03-0.05,1.5").unwrap_err().contains("outside"));
    }

    #[test]
    fn objects_angles_and_numbers_are_checked() {
        assert_eq!(object("carton").unwrap(), ObjectKind::Carton);
        assert!(object("banana").unwrap_err().contains("banana"));
        assert_eq!(degree_range("0,20").unwrap(), Range::new(0.0, 20.0));
        assert_eq!(seconds_window("1-1.5").unwrap(), Range::new(1.0, 1.5));
        assert!(seconds_window("1.5-1").is_err() && seconds_window("2").is_err());
        let v = vibration("z,0.01,body").unwrap();
        assert_eq!((v.axis, v.amplitude_m, v.mode), (Axis::Z, 0.01, VibrationMode::Body));
        assert_eq!(vibration("x, 0.02").unwrap().mode, VibrationMode::Observation);
        assert!(vibration("w,0.01").unwrap_err().contains("axis"));
        assert!(vibration("z,0.5").unwrap_err().contains("outside"));
        assert!(degree_range("20,0").is_err() && degree_range("5").is_err());
        assert_eq!(number_in(0.0, 0.95, true, "")("0.5").unwrap(), 0.5);
        assert!(number_in(0.0, 0.95, true, "")("0.95").is_err());
        assert!(number_in(0.0, 600.0, false, " s")("601").unwrap_err().contains("601 s"));
        assert_eq!(image_size("416").unwrap(), 416);
        assert!(image_size("400").is_err() && image_size("0").is_err());
    }
}

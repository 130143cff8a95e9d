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

/// The ends of a range "A-B", every range flag's one syntax (a '-' at the
/// start of an end is its sign, as in "-20--10"; one after an exponent's 'e'
/// belongs to the number). `single`: one value "A" is the range A-A.
/// `comma`: "A,B" too (the form --carton-yaw took before).
fn range_ends(s: &str, single: bool, comma: bool) -> Option<(f64, f64)> {
    let t = s.trim();
    let b = t.as_bytes();
    let dash = (1..b.len()).find(|&i| b[i] == b'-' && !matches!(b[i - 1], b'e' | b'E' | b'-' | b','));
    let (lo, hi) = match (dash, comma.then(|| t.split_once(',')).flatten()) {
        (Some(i), None) => (&t[..i], Some(&t[i + 1..])),
        (None, Some((a, b))) => (a, Some(b)),
        (None, None) => (t, None),
        (Some(_), Some(_)) => return None,
    };
    let num = |p: &str| p.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    match hi {
        Some(hi) => Some((num(lo)?, num(hi)?)),
        None if single => num(lo).map(|v| (v, v)),
        None => None,
    }
}

/// A belt speed in m/s, one value ("0.05") or a range ("0.03-0.05"), within
/// [0, MAX_SPEED_MPS] and low end first.
pub fn speed(s: &str) -> Result<Range, String> {
    let Some((lo, hi)) = range_ends(s, true, false) else {
        return Err(format!("{s:?}: expected a speed like 0.05 or a range like 0.03-0.05 (m/s)"));
    };
    if !(lo >= 0.0 && hi >= 0.0 && lo <= MAX_SPEED_MPS && hi <= MAX_SPEED_MPS) {
        return Err(format!("{s} m/s is outside [0, {MAX_SPEED_MPS}] m/s"));
    }
    if lo > hi {
        return Err(format!("{s:?}: the low end {lo} exceeds the high end {hi}"));
    }
    Ok(Range::new(lo, hi))
}

/// Speed bins (min, max) in m/s.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedBins(pub Vec<(f64, f64)>);

/// Speed bins: "paper" (the paper's Table 4's eight) or a comma-separated list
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

/// A window of time "A-B" in seconds, 0 <= A < B <= 3600.
pub fn seconds_window(s: &str) -> Result<Range, String> {
    match range_ends(s, false, false) {
        Some((a, b)) if a >= 0.0 && a < b && b <= 3600.0 => Ok(Range::new(a, b)),
        _ => Err(format!("{s:?}: expected a window A-B in seconds with 0 <= A < B <= 3600, like 1.0-1.5")),
    }
}

/// An angle range in degrees, "A-B" with A <= B ("A,B", the old form, too).
pub fn degree_range(s: &str) -> Result<Range, String> {
    match range_ends(s, false, true) {
        Some((lo, hi)) if lo <= hi => Ok(Range::new(lo, hi)),
        _ => Err(format!("{s:?}: expected a range A-B in degrees with A <= B, like 0-20")),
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
        assert_eq!(speed("1e-2-2e-2").unwrap(), Range::new(0.01, 0.02));
        assert!(speed("0.03-").is_err() && speed("0.03-0.05-0.07").is_err());
        assert_eq!(speed_bins("paper").unwrap().0.len(), 8);
        assert_eq!(speed_bins("0.1").unwrap(), SpeedBins(vec![(0.1, 0.1)]));
        assert_eq!(speed_bins("0.03-0.05, 0.18-0.22").unwrap(), SpeedBins(vec![(0.03, 0.05), (0.18, 0.22)]));
        assert!(speed_bins("0.03-0.05,1.5").unwrap_err().contains("outside"));
    }

    #[test]
    fn objects_angles_and_numbers_are_checked() {
        assert_eq!(object("carton").unwrap(), ObjectKind::Carton);
        assert!(object("banana").unwrap_err().contains("banana"));
        assert_eq!(degree_range("0-20").unwrap(), Range::new(0.0, 20.0));
        assert_eq!(degree_range("0,20").unwrap(), Range::new(0.0, 20.0), "the old form");
        assert_eq!(degree_range("-20--10").unwrap(), Range::new(-20.0, -10.0));
        assert_eq!(degree_range("-5-5").unwrap(), Range::new(-5.0, 5.0));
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

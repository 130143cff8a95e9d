//! `beltgrasp record`: the video it writes is read back (frame count, size).
use std::path::{Path, PathBuf};
use std::process::Command;

fn beltgrasp(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_beltgrasp")).args(args).envs(env.iter().copied()).output().expect("run beltgrasp");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn out_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("beltgrasp-record-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `record` of models/stage1, episode 0, into `out` at 160 x 120 and 10 fps: its JSON report.
fn record(out: &Path, extra: &[&str]) -> serde_json::Value {
    let out = out.to_str().unwrap();
    let mut args =
        vec!["record", "--checkpoint", "models/stage1", "--out", out, "--width", "160", "--height", "120", "--fps", "10", "--json"];
    args.extend_from_slice(extra);
    let (code, stdout, err) = beltgrasp(&args, &[]);
    assert_eq!(code, 0, "{err}");
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

#[test]
fn record_writes_a_gif_whose_frames_read_back() {
    use image::AnimationDecoder;
    let dir = out_dir("gif");
    let gif = dir.join("episode.gif");
    let r = record(&gif, &[]);
    assert_eq!(r["format"], "gif");
    let frames = r["frames"].as_u64().unwrap() as usize;
    // A Stage 1 approach is about 1.5 s; then the scripted grasp, lift and place.
    assert!(frames > 20, "{r}");
    let decoder = image::codecs::gif::GifDecoder::new(std::io::BufReader::new(std::fs::File::open(&gif).unwrap())).unwrap();
    let read: Vec<image::Frame> = decoder.into_frames().collect::<Result<_, _>>().unwrap();
    assert_eq!(read.len(), frames);
    for f in &read {
        assert_eq!(f.buffer().dimensions(), (160, 120));
        assert_eq!(f.delay().numer_denom_ms(), (100, 1));
    }
    // Frames differ: the arm moves.
    assert_ne!(read[0].buffer().as_raw(), read[frames / 2].buffer().as_raw());
    // The same episode again: the same video.
    let again = dir.join("again.gif");
    record(&again, &[]);
    assert_eq!(std::fs::read(&gif).unwrap(), std::fs::read(&again).unwrap());
    // With the side view: the views side by side, the same frames.
    let side = dir.join("side.gif");
    let s = record(&side, &["--side"]);
    assert_eq!((s["width_px"].as_u64(), s["height_px"].as_u64(), s["frames"].as_u64()), (Some(320), Some(120), Some(frames as u64)));
    let entries: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(entries.len(), 3, "only the three videos, no temporary files: {entries:?}");
}

#[test]
fn record_writes_an_mp4_through_ffmpeg_or_says_it_is_missing() {
    let dir = out_dir("mp4");
    let mp4 = dir.join("episode.mp4");
    // Named but missing: one clear error, nothing written.
    let (code, _, err) = beltgrasp(
        &["record", "--checkpoint", "models/stage1", "--out", mp4.to_str().unwrap()],
        &[("BELTGRASP_FFMPEG", "/nonexistent/ffmpeg")],
    );
    assert_ne!(code, 0);
    assert!(err.contains("ffmpeg") && err.contains("/nonexistent/ffmpeg"), "{err}");
    assert!(!mp4.exists());
    if Command::new("ffprobe").arg("-version").output().is_err() {
        eprintln!("ffprobe is not installed (tools/setup.sh installs ffmpeg): the MP4 itself is not checked");
        return;
    }
    let r = record(&mp4, &[]);
    assert_eq!(r["format"], "mp4");
    let probe = Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args(["-show_entries", "stream=nb_read_frames,width,height,codec_name", "-of", "json"])
        .arg(&mp4)
        .output()
        .unwrap();
    assert!(probe.status.success(), "{}", String::from_utf8_lossy(&probe.stderr));
    let v: serde_json::Value = serde_json::from_slice(&probe.stdout).unwrap();
    let s = &v["streams"][0];
    assert_eq!(s["codec_name"], "h264");
    assert_eq!((s["width"].as_u64(), s["height"].as_u64()), (Some(160), Some(120)));
    assert_eq!(s["nb_read_frames"].as_str().and_then(|n| n.parse::<u64>().ok()), r["frames"].as_u64(), "{v}");
}

#[test]
fn record_rejects_an_unknown_video_format_and_a_bad_fps() {
    let dir = out_dir("bad");
    let avi = dir.join("episode.avi");
    let (code, _, err) = beltgrasp(&["record", "--checkpoint", "models/stage1", "--out", avi.to_str().unwrap()], &[]);
    assert_ne!(code, 0);
    assert!(err.contains("--out") && err.contains("episode.avi"), "{err}");
    let gif = dir.join("episode.gif");
    let (code, _, err) = beltgrasp(&["record", "--checkpoint", "models/stage1", "--out", gif.to_str().unwrap(), "--fps", "0"], &[]);
    assert_ne!(code, 0);
    assert!(err.contains("--fps"), "{err}");
    let (code, _, err) = beltgrasp(&["record", "--checkpoint", "models/missing", "--out", gif.to_str().unwrap()], &[]);
    assert_ne!(code, 0);
    assert!(err.contains("models/missing"), "{err}");
    assert!(std::fs::read_dir(&dir).unwrap().next().is_none(), "nothing written");
}

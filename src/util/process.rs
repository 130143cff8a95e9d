//! Child processes the project starts (Ultralytics, ffmpeg).
use std::process::Command;

/// Makes `cmd`'s process get SIGKILL when this one ends, however it ends: a
/// `kill -9` of the command must not leave its child writing on into the
/// output folder beside the next run.
pub fn die_with_this_process(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    let parent = std::process::id();
    // SAFETY: the closure runs in the forked child before exec and calls only
    // prctl and getppid, both async-signal-safe.
    unsafe {
        cmd.pre_exec(move || {
            nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGKILL)?;
            if nix::unistd::getppid().as_raw() as u32 != parent {
                return Err(std::io::Error::other("the parent ended before the child started"));
            }
            Ok(())
        });
    }
}

//! One run per output directory: `run`, `resume` and `study` hold an exclusive lock on
//! `DIR/.colony.lock` from before they write anything until they exit.
//!
//! The lock is the operating system's (`flock` on Linux, through [`std::fs::File::try_lock`]),
//! so it is released when the process ends however it ends, SIGKILL included: a dead run
//! never leaves its directory locked. The file holds the holder's pid, for the message a
//! second process gets; it is left in place when the run ends (removing it would let a third
//! process lock a new file while a second still waits on the old one).

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::Path;

use crate::CliError;

/// The lock file's name, in the directory it locks.
pub const LOCK_FILE: &str = ".colony.lock";

/// An output directory held for this process; the lock goes with it.
#[derive(Debug)]
pub struct DirLock {
    _file: File,
}

/// Creates `dir` if needed and takes its lock.
///
/// # Errors
/// [`CliError::Input`] if another process holds it (naming the directory and that process's
/// pid); [`CliError::Io`] if the directory or its lock file cannot be made.
pub fn lock_dir(dir: &Path) -> Result<DirLock, CliError> {
    let path = dir.join(LOCK_FILE);
    let io = |e: std::io::Error| CliError::Io(format!("{}: {e}", path.display()));
    std::fs::create_dir_all(dir).map_err(|e| CliError::Io(format!("{}: {e}", dir.display())))?;
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(io)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = match holder.trim() {
                "" => "another colony process".to_string(),
                pid => format!("another colony process (pid {pid})"),
            };
            return Err(CliError::Input(format!(
                "{}: {holder} is writing its outputs here; wait for it to end, or choose \
                 another --out",
                dir.display()
            )));
        }
        Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
    }
    file.set_len(0).map_err(io)?;
    file.rewind().map_err(io)?;
    writeln!(file, "{}", std::process::id()).map_err(io)?;
    Ok(DirLock { _file: file })
}

#[cfg(test)]
mod tests {
    use super::lock_dir;

    #[test]
    fn a_held_directory_is_refused_and_freed_when_its_holder_goes() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        let held = lock_dir(&dir).unwrap();
        // A second handle on the file is a second lock, refused as another process's would be.
        let err = lock_dir(&dir).unwrap_err().to_string();
        assert!(
            err.contains(&format!("(pid {})", std::process::id())) && err.contains("/out: "),
            "{err}"
        );
        drop(held);
        assert!(lock_dir(&dir).is_ok());
    }
}

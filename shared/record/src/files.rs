//! Output files: the one atomic write that every writer of a run's files shares.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// A file that could not be written. The message names the file.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {}: {cause}", path.display())]
pub struct WriteError {
    /// The file that was to be written (not its temporary name).
    pub path: PathBuf,
    pub cause: std::io::Error,
}

/// Writes `path` atomically: `write` fills a temporary file in the same folder
/// (`.NAME.PID.tmp`), which is flushed to disk and then renamed over `path`. So a reader never
/// sees half a file, and an earlier version survives a crash. On error the temporary file is
/// removed and `path` keeps what it held; the error names `path`.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), WriteError> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut w = BufWriter::new(File::create(&tmp)?);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|cause| {
        let _ = std::fs::remove_file(&tmp);
        WriteError { path: path.to_path_buf(), cause }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    /// A fresh folder under the system's temporary folder, removed on drop.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new(name: &str) -> TempDir {
            let dir = std::env::temp_dir().join(format!("vantage-files-{name}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(&dir).expect("temp dir");
            TempDir(dir)
        }

        fn names(&self) -> Vec<String> {
            let mut names: Vec<String> = std::fs::read_dir(&self.0)
                .expect("list")
                .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
                .collect();
            names.sort();
            names
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    #[test]
    fn write_atomic_writes_the_content_and_leaves_no_temporary_file() {
        let dir = TempDir::new("ok");
        let path = dir.0.join("report.json");
        write_atomic(&path, |w| w.write_all(b"first")).expect("written");
        write_atomic(&path, |w| w.write_all(b"second")).expect("replaced");
        assert_eq!(std::fs::read(&path).expect("read"), b"second");
        assert_eq!(dir.names(), ["report.json"]);
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_removes_the_temporary_and_names_the_file() {
        let dir = TempDir::new("fail");
        let path = dir.0.join("map.pgm");
        write_atomic(&path, |w| w.write_all(b"old")).expect("written");
        let e = write_atomic(&path, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("the encoder gave up"))
        })
        .expect_err("the writer failed");
        assert_eq!(e.path, path);
        assert_eq!(e.to_string(), format!("cannot write {}: the encoder gave up", path.display()));
        assert_eq!(std::fs::read(&path).expect("read"), b"old");
        assert_eq!(dir.names(), ["map.pgm"]);
    }

    #[test]
    fn a_missing_folder_is_an_error_naming_the_file() {
        let dir = TempDir::new("nofolder");
        let path = dir.0.join("no-such-dir").join("mission.png");
        let e = write_atomic(&path, |w| w.write_all(b"x")).expect_err("no folder");
        assert_eq!(e.path, path);
        assert_eq!(e.cause.kind(), std::io::ErrorKind::NotFound);
        assert!(e.to_string().starts_with(&format!("cannot write {}: ", path.display())), "{e}");
    }
}

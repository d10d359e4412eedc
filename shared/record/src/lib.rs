//! Files written whole: [`write_atomic`], the one atomic write every writer of a run's files
//! (report, maps, PLY, PNG) shares, and recorded streams, the values of one Rust type in order in
//! one file, for replaying a stage's inputs through its library in tests.
//!
//! The format (only Rust reads it, so it is bincode 2 with its standard configuration, inside
//! gzip): the magic bytes `VTGSTRM1`, the stream's name and its format version (a `String` and a
//! `u32`), then for each record the byte 1 and the record, and at the end the byte 0. A file
//! without the end byte was cut short and is an error. The writer writes to a temporary name
//! beside the file and renames it on [`StreamWriter::finish`], so a reader never sees half a
//! stream. Bump a stream's version whenever its type changes; old files are then refused with a
//! message saying how they were recorded. A record decodes to at most [`MAX_RECORD_BYTES`]: a
//! corrupt length cannot make the reader allocate what it claims before the data runs out.
//!
//! Architecture invariant: knows nothing of the types it stores or of any other vantage crate;
//! the libraries may use it (it is plain file I/O, no transport).

use serde::Serialize;
use serde::de::DeserializeOwned;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

mod files;

pub use files::{WriteError, write_atomic};

/// The most bytes one record (or the header) may decode to. Lengths inside a record are
/// checked against it before anything is allocated for them.
pub const MAX_RECORD_BYTES: usize = 64 << 20;

const MAGIC: &[u8; 8] = b"VTGSTRM1";
const RECORD: u8 = 1;
const END: u8 = 0;

/// What can go wrong; every error names the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{}: not a vantage stream (no VTGSTRM1 header)", path.display())]
    NotAStream { path: PathBuf },
    #[error("{}: a `{found}` stream, expected `{expected}`", path.display())]
    WrongStream { path: PathBuf, expected: String, found: String },
    #[error("{}: `{name}` stream of format version {found}, this build reads version {expected} (record it again)", path.display())]
    Version { path: PathBuf, name: String, expected: u32, found: u32 },
    #[error("{}: record {index}: {source}", path.display())]
    Decode { path: PathBuf, index: usize, source: bincode::error::DecodeError },
    #[error("{}: record {index}: {source}", path.display())]
    Encode { path: PathBuf, index: usize, source: bincode::error::EncodeError },
    #[error("{}: cut short after {n_records} records (no end marker)", path.display())]
    Truncated { path: PathBuf, n_records: usize },
}

/// Writes one stream.
#[derive(Debug)]
pub struct StreamWriter {
    path: PathBuf,
    tmp: PathBuf,
    out: flate2::write::GzEncoder<BufWriter<File>>,
    n_records: usize,
}

impl StreamWriter {
    /// Starts the stream `name` of format `version` at `path` (written under a temporary name
    /// until [`StreamWriter::finish`]).
    pub fn create(path: &Path, name: &str, version: u32) -> Result<StreamWriter, RecordError> {
        let file_name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let tmp = path.with_file_name(format!(".{file_name}.tmp"));
        let io = |source| RecordError::Io { path: path.to_path_buf(), source };
        let file = File::create(&tmp).map_err(io)?;
        let out = flate2::write::GzEncoder::new(BufWriter::new(file), flate2::Compression::default());
        let mut writer = StreamWriter { path: path.to_path_buf(), tmp, out, n_records: 0 };
        writer.out.write_all(MAGIC).map_err(io)?;
        writer.encode(&(name, version))?;
        Ok(writer)
    }

    /// Appends one record.
    pub fn write<T: Serialize>(&mut self, record: &T) -> Result<(), RecordError> {
        self.out.write_all(&[RECORD]).map_err(|source| RecordError::Io { path: self.path.clone(), source })?;
        self.encode(record)?;
        self.n_records += 1;
        Ok(())
    }

    /// The records written so far.
    pub fn n_records(&self) -> usize {
        self.n_records
    }

    /// Ends the stream and moves it to its name.
    pub fn finish(mut self) -> Result<PathBuf, RecordError> {
        let io = |source| RecordError::Io { path: self.path.clone(), source };
        self.out.write_all(&[END]).map_err(io)?;
        let file = self.out.finish().map_err(io)?.into_inner().map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        std::fs::rename(&self.tmp, &self.path).map_err(io)?;
        Ok(self.path)
    }

    fn encode<T: Serialize>(&mut self, value: &T) -> Result<(), RecordError> {
        bincode::serde::encode_into_std_write(value, &mut self.out, bincode::config::standard())
            .map(|_| ())
            .map_err(|source| RecordError::Encode { path: self.path.clone(), index: self.n_records, source })
    }
}

/// Reads every record of the stream `name` of format `version` at `path`.
pub fn read_stream<T: DeserializeOwned>(path: &Path, name: &str, version: u32) -> Result<Vec<T>, RecordError> {
    let io = |source| RecordError::Io { path: path.to_path_buf(), source };
    let mut input = flate2::read::GzDecoder::new(BufReader::new(File::open(path).map_err(io)?));
    let mut magic = [0u8; 8];
    if input.read_exact(&mut magic).is_err() || &magic != MAGIC {
        return Err(RecordError::NotAStream { path: path.to_path_buf() });
    }
    let decode_err = |index, source| RecordError::Decode { path: path.to_path_buf(), index, source };
    let config = bincode::config::standard().with_limit::<MAX_RECORD_BYTES>();
    let (found_name, found_version): (String, u32) =
        bincode::serde::decode_from_std_read(&mut input, config).map_err(|e| decode_err(0, e))?;
    if found_name != name {
        return Err(RecordError::WrongStream { path: path.to_path_buf(), expected: name.into(), found: found_name });
    }
    if found_version != version {
        return Err(RecordError::Version {
            path: path.to_path_buf(),
            name: found_name,
            expected: version,
            found: found_version,
        });
    }
    let mut records = Vec::new();
    loop {
        let mut tag = [0u8; 1];
        if input.read_exact(&mut tag).is_err() {
            return Err(RecordError::Truncated { path: path.to_path_buf(), n_records: records.len() });
        }
        match tag[0] {
            END => return Ok(records),
            RECORD => records.push(
                bincode::serde::decode_from_std_read(&mut input, config).map_err(|e| decode_err(records.len(), e))?,
            ),
            _ => return Err(RecordError::Truncated { path: path.to_path_buf(), n_records: records.len() }),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn dir(test: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("vantage-record-{}-{test}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn records_come_back_in_order_and_no_temporary_file_is_left() {
        let d = dir("roundtrip");
        let path = d.join("s.stream");
        let mut w = StreamWriter::create(&path, "pairs", 3).unwrap();
        let records: Vec<(u32, Vec<f64>)> = (0..50).map(|k| (k, vec![f64::from(k) * 0.5; k as usize])).collect();
        for r in &records {
            w.write(r).unwrap();
        }
        assert!(!path.exists(), "the stream appears only when finished");
        assert_eq!(w.finish().unwrap(), path);
        assert_eq!(read_stream::<(u32, Vec<f64>)>(&path, "pairs", 3).unwrap(), records);
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }

    /// Found by review while writing the fuzz tests (`tests/tests/fuzz.rs`): bincode allocates a
    /// string's claimed length before reading it, so a corrupt length (here 2^40) asked for a
    /// terabyte.
    #[test]
    fn a_length_beyond_the_record_limit_is_an_error_before_any_allocation() {
        let d = dir("limit");
        let path = d.join("s.stream");
        let mut w = StreamWriter::create(&path, "strings", 1).unwrap();
        w.write(&"short".to_string()).unwrap();
        w.finish().unwrap();
        let mut raw = Vec::new();
        flate2::read::GzDecoder::new(File::open(&path).unwrap()).read_to_end(&mut raw).unwrap();
        // The record's string length is one byte (5) after its tag (1) after the header.
        let at = raw.len() - 1 - 5 - 1;
        assert_eq!(raw[at], 5);
        raw.splice(at..=at, [0xFD, 0, 0, 0, 0, 0, 1, 0, 0]);
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        gz.write_all(&raw).unwrap();
        std::fs::write(&path, gz.finish().unwrap()).unwrap();
        let e = read_stream::<String>(&path, "strings", 1).unwrap_err();
        assert!(
            matches!(e, RecordError::Decode { index: 0, source: bincode::error::DecodeError::LimitExceeded, .. }),
            "{e}"
        );
        assert!(e.to_string().starts_with(&format!("{}: record 0: ", path.display())), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn another_stream_another_version_a_cut_file_and_garbage_are_refused_by_name() {
        let d = dir("refused");
        let path = d.join("s.stream");
        let mut w = StreamWriter::create(&path, "pairs", 3).unwrap();
        w.write(&(1u32, 2u32)).unwrap();
        w.finish().unwrap();
        let e = read_stream::<(u32, u32)>(&path, "other", 3).unwrap_err();
        assert!(matches!(e, RecordError::WrongStream { .. }) && e.to_string().contains("s.stream"), "{e}");
        let e = read_stream::<(u32, u32)>(&path, "pairs", 4).unwrap_err();
        assert!(e.to_string().contains("format version 3, this build reads version 4"), "{e}");

        // The same stream without its end marker: decompress, cut the last byte, compress again.
        let mut raw = Vec::new();
        flate2::read::GzDecoder::new(File::open(&path).unwrap()).read_to_end(&mut raw).unwrap();
        raw.pop();
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        gz.write_all(&raw).unwrap();
        std::fs::write(&path, gz.finish().unwrap()).unwrap();
        let e = read_stream::<(u32, u32)>(&path, "pairs", 3).unwrap_err();
        assert!(matches!(e, RecordError::Truncated { n_records: 1, .. }), "{e}");

        std::fs::write(&path, b"not gzip at all").unwrap();
        assert!(matches!(read_stream::<(u32, u32)>(&path, "pairs", 3), Err(RecordError::NotAStream { .. })));
        std::fs::remove_dir_all(&d).unwrap();
    }
}

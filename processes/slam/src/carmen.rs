//! A reader for CARMEN laser logs (plain text or gzip).
//!
//! Two message types are read; every other line (`PARAM`, `SYNC`, `NEFF`, `RLASER`, `TRUEPOS`,
//! `#` comments, blank lines) is skipped:
//!
//! - `FLASER n r1 ... rn x y theta odom_x odom_y odom_theta ipc_timestamp host logger_timestamp`:
//!   a front laser scan with the laser's pose (`x y theta`, in corrected logs the corrected pose)
//!   and the raw odometry pose.
//! - `ODOM x y theta tv rv accel ipc_timestamp host logger_timestamp`.
//!
//! Conventions of the old `FLASER` message, which carries no angles: the `n` beams span 180
//! degrees counter-clockwise from -90 degrees (the robot's right) in steps of `180 / n`
//! degrees, so 180 beams are 1 degree apart from -90 to +89 degrees; ranges are metres, and a
//! range of [`NO_RETURN_AT_M`] or more (the SICK's 81.83 m) means no return. Poses are metres
//! and radians, the heading counter-clockwise from +x.
//!
//! A line of a known type that cannot be read (too few fields, a value that is not a finite
//! number, a negative beam count) is an error naming the file and the line number
//! (`FILE:LINE: message`).

use std::io::{BufRead, BufReader, Read};
use std::path::Path;

use vantage_geometry::Pose2;

/// Ranges at or above this are "no return".
pub const NO_RETURN_AT_M: f32 = 80.0;

/// One `FLASER` line.
#[derive(Debug, Clone, PartialEq)]
pub struct LaserRecord {
    /// The line number in the log (1-based).
    pub line: usize,
    pub angle_min_rad: f64,
    pub angle_increment_rad: f64,
    /// Ranges in metres; no return is `f32::INFINITY`.
    pub ranges_m: Vec<f32>,
    /// The laser's pose as logged (the corrected pose in a corrected log).
    pub laser_pose: Pose2,
    /// The odometry pose as logged.
    pub odom_pose: Pose2,
    pub ipc_timestamp_s: f64,
    pub logger_timestamp_s: f64,
}

/// One `ODOM` line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdomRecord {
    pub line: usize,
    pub pose: Pose2,
    pub tv_mps: f64,
    pub rv_radps: f64,
    pub ipc_timestamp_s: f64,
}

/// The readable content of a log, in file order per type.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CarmenLog {
    pub scans: Vec<LaserRecord>,
    pub odometry: Vec<OdomRecord>,
}

/// A log that cannot be read: the file, the line (1-based; 0 when the file itself cannot be
/// read) and what is wrong. Displayed as `FILE:LINE: message`, or `FILE: message` for line 0.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{file}{}: {message}", if *line == 0 { String::new() } else { format!(":{line}") })]
pub struct CarmenError {
    pub file: String,
    pub line: usize,
    pub message: String,
}

/// Where in the log a line is read: builds its errors.
struct At<'a> {
    file: &'a str,
    line: usize,
}

impl At<'_> {
    fn err(&self, message: impl Into<String>) -> CarmenError {
        CarmenError { file: self.file.to_string(), line: self.line, message: message.into() }
    }
}

fn number(fields: &[&str], i: usize, what: &str, at: &At<'_>) -> Result<f64, CarmenError> {
    let raw = fields.get(i).ok_or_else(|| at.err(format!("missing {what}")))?;
    raw.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| at.err(format!("{what} {raw:?} is not a finite number")))
}

fn parse_flaser(fields: &[&str], at: &At<'_>) -> Result<LaserRecord, CarmenError> {
    let line = at.line;
    let n_raw = fields.get(1).ok_or_else(|| at.err("FLASER without a beam count"))?;
    let n: usize =
        n_raw.parse().map_err(|_| at.err(format!("FLASER beam count {n_raw:?} is not a non-negative integer")))?;
    // FLASER, n, the ranges, six pose values, the IPC timestamp; host and logger timestamp may
    // be missing in old logs. The count is checked against the fields before anything is sized
    // by it (a count near `usize::MAX` must not wrap around).
    if n.checked_add(2 + 6 + 1).is_none_or(|needed| needed > fields.len()) {
        let needed = n.saturating_add(2 + 6 + 1);
        return Err(at.err(format!("FLASER with {n} beams needs at least {needed} fields, found {}", fields.len())));
    }
    let mut ranges_m = Vec::with_capacity(n);
    for i in 0..n {
        let r = number(fields, 2 + i, &format!("range {}", i + 1), at)?;
        if r < 0.0 {
            return Err(at.err(format!("range {} is negative ({r})", i + 1)));
        }
        let r = r as f32;
        ranges_m.push(if r >= NO_RETURN_AT_M { f32::INFINITY } else { r });
    }
    let p = |k: usize, what: &str| number(fields, 2 + n + k, what, at);
    let laser_pose = Pose2::new(p(0, "x")?, p(1, "y")?, p(2, "theta")?);
    let odom_pose = Pose2::new(p(3, "odom_x")?, p(4, "odom_y")?, p(5, "odom_theta")?);
    let ipc = p(6, "ipc_timestamp")?;
    let logger = if fields.len() > 2 + n + 8 { p(8, "logger_timestamp")? } else { ipc };
    let increment = if n == 0 { 0.0 } else { std::f64::consts::PI / n as f64 };
    Ok(LaserRecord {
        line,
        angle_min_rad: -std::f64::consts::FRAC_PI_2,
        angle_increment_rad: increment,
        ranges_m,
        laser_pose,
        odom_pose,
        ipc_timestamp_s: ipc,
        logger_timestamp_s: logger,
    })
}

fn parse_odom(fields: &[&str], at: &At<'_>) -> Result<OdomRecord, CarmenError> {
    if fields.len() < 8 {
        return Err(at.err(format!("ODOM needs at least 8 fields, found {}", fields.len())));
    }
    let p = |k: usize, what: &str| number(fields, 1 + k, what, at);
    Ok(OdomRecord {
        line: at.line,
        pose: Pose2::new(p(0, "x")?, p(1, "y")?, p(2, "theta")?),
        tv_mps: p(3, "tv")?,
        rv_radps: p(4, "rv")?,
        ipc_timestamp_s: p(6, "ipc_timestamp")?,
    })
}

/// Parses a log from a reader of its text; `file` names it in errors.
pub fn parse_carmen(reader: impl BufRead, file: &str) -> Result<CarmenLog, CarmenError> {
    let mut log = CarmenLog::default();
    for (i, text) in reader.lines().enumerate() {
        let at = At { file, line: i + 1 };
        let text = text.map_err(|e| at.err(format!("cannot read: {e}")))?;
        let fields: Vec<&str> = text.split_whitespace().collect();
        match fields.first() {
            Some(&"FLASER") => log.scans.push(parse_flaser(&fields, &at)?),
            Some(&"ODOM") => log.odometry.push(parse_odom(&fields, &at)?),
            _ => {}
        }
    }
    Ok(log)
}

/// Reads a log file, gzip-compressed or not (told by its first two bytes).
pub fn read_carmen_file(path: &Path) -> Result<CarmenLog, CarmenError> {
    let file = path.display().to_string();
    let file_err = |e: std::io::Error| CarmenError { file: file.clone(), line: 0, message: e.to_string() };
    let mut reader = BufReader::new(std::fs::File::open(path).map_err(file_err)?);
    let gzip = reader.fill_buf().map_err(file_err)?.starts_with(&[0x1f, 0x8b]);
    let reader: Box<dyn Read> =
        if gzip { Box::new(flate2::bufread::MultiGzDecoder::new(reader)) } else { Box::new(reader) };
    parse_carmen(BufReader::new(reader), &file)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn any_line_parses_or_is_an_error_naming_line_two(
            kind in prop::sample::select(vec!["FLASER", "ODOM", "PARAM", "RLASER"]),
            fields in prop::collection::vec(prop_oneof!["-?[0-9]{1,3}(\\.[0-9]{1,3})?", "[a-z]{1,4}", Just("nan".to_string()), Just("1e999".to_string())], 0..12),
        ) {
            let text = format!("ODOM 0 0 0 0 0 0 1 h 1\n{kind} {}\n", fields.join(" "));
            match parse_carmen(text.as_bytes(), "x.log") {
                Ok(log) => prop_assert!(!log.odometry.is_empty()),
                Err(e) => prop_assert_eq!(e.line, 2),
            }
        }
    }

    fn flaser(ranges: &str, n: usize) -> String {
        format!("FLASER {n} {ranges} 1.5 -2 0.25 1.4 -2.1 0.2 12.5 pippo 12.75")
    }

    #[test]
    fn good_lines_are_read_and_others_skipped() {
        let text = format!(
            "# comment\nPARAM robot_frontlaser_offset 0.0 nohost 0\nODOM 1 2 0.5 0.3 0.1 0 3.25 pippo 3.25\n{}\nNEFF 15\n\n",
            flaser("1.0 2.5 81.83", 3)
        );
        let log = parse_carmen(text.as_bytes(), "x.log").expect("parses");
        assert_eq!(log.odometry.len(), 1);
        assert_eq!(log.odometry[0].pose, Pose2::new(1.0, 2.0, 0.5));
        assert_eq!(log.odometry[0].line, 3);
        assert_eq!(log.scans.len(), 1);
        let s = &log.scans[0];
        assert_eq!(s.line, 4);
        assert_eq!(s.ranges_m, vec![1.0, 2.5, f32::INFINITY]);
        assert_eq!(s.laser_pose, Pose2::new(1.5, -2.0, 0.25));
        assert_eq!(s.odom_pose, Pose2::new(1.4, -2.1, 0.2));
        assert!((s.angle_min_rad + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((s.angle_increment_rad - std::f64::consts::PI / 3.0).abs() < 1e-15);
        assert_eq!((s.ipc_timestamp_s, s.logger_timestamp_s), (12.5, 12.75));
    }

    #[test]
    fn broken_lines_are_errors_naming_the_line() {
        let cases = [
            (format!("ODOM 0 0 0 0 0 0 1 h 1\n{}", flaser("1.0 x 2.0", 3)), 2, "range 2"),
            (format!("{}\nFLASER 3 1 2\n", flaser("1 2 3", 3)), 2, "needs at least"),
            ("\n\nFLASER many 1 2\n".to_string(), 3, "beam count"),
            ("ODOM 1 2\n".to_string(), 1, "ODOM needs"),
            ("ODOM 1 2 nan 0 0 0 1 h 1\n".to_string(), 1, "theta"),
            (flaser("1 -2 3", 3), 1, "negative"),
        ];
        for (text, line, what) in cases {
            let e = parse_carmen(text.as_bytes(), "x.log").expect_err(&text);
            assert_eq!(e.line, line, "{text}: {e}");
            assert!(e.to_string().starts_with(&format!("x.log:{line}: ")) && e.message.contains(what), "{e}");
        }
    }

    /// Found by review while writing the fuzz tests (`tests/tests/fuzz.rs`): a beam count of
    /// `usize::MAX` wrapped the count of fields needed around to 8, and the ranges were then
    /// reserved for `usize::MAX` beams (a capacity-overflow panic).
    #[test]
    fn a_beam_count_near_the_largest_integer_is_an_error_not_an_overflow() {
        for n in [usize::MAX, usize::MAX - 8, usize::MAX / 2, 1_000_000_000] {
            let text = format!("FLASER {n} 1 2 3 4 5 6 7 8 9 10 11 12\n");
            let e = parse_carmen(text.as_bytes(), "x.log").expect_err("too few fields");
            assert!(e.to_string().starts_with("x.log:1: FLASER with") && e.message.contains("needs at least"), "{e}");
        }
    }

    #[test]
    fn gzip_logs_are_read_like_plain_ones() {
        use std::io::Write;
        let text = format!("{}\n", flaser("1 2 3", 3));
        let dir = std::env::temp_dir().join(format!("vantage_slam_carmen_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let plain = dir.join("a.log");
        let gz = dir.join("a.log.gz");
        std::fs::write(&plain, &text).expect("write");
        let mut enc =
            flate2::write::GzEncoder::new(std::fs::File::create(&gz).expect("create"), flate2::Compression::fast());
        enc.write_all(text.as_bytes()).expect("compress");
        enc.finish().expect("finish");
        assert_eq!(read_carmen_file(&plain).expect("plain"), read_carmen_file(&gz).expect("gzip"));
        let e = read_carmen_file(&dir.join("missing.log")).expect_err("missing");
        assert!(e.to_string().starts_with(&format!("{}: ", dir.join("missing.log").display())), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}

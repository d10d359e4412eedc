//! Mutation fuzzing of the readers of outside input (environment files, launch files, `--set`
//! values, configuration files, CARMEN logs, map files, TSPLIB files, route files, recorded
//! streams): real files mutated in many small ways, each fed to a reader, which must return a
//! value or an error, never panic, never hang, never allocate in proportion to a number it read
//! rather than to the input's size, and whose every error names the file and a line or a field.
//!
//! The pieces:
//! - [`Seed`]: a real file (from `shared/world/envs`, `launch/`, `../shared/data`, ...).
//! - [`Mutation`] and [`mutated`]: a proptest strategy from seeds to [`Input`]s. A case is a seed
//!   with one to four mutations: bit flips, inserted, deleted or truncated bytes, deleted,
//!   duplicated, swapped or copied lines, numbers replaced by extreme values (huge, negative,
//!   NaN, infinite, zero, hundreds of digits) or inflated, words replaced by other words of the
//!   same file, and Unicode junk (a BOM, NUL, a lone surrogate's bytes, combining marks).
//! - [`Fuzz`]: runs a reader over a number of cases, each in its own thread under a watchdog
//!   (a case that runs longer than 20 s fails as a hang, naming its input), measuring the
//!   memory the case allocates (through [`CountingAllocator`]), and checking each error with a
//!   [`Locator`]. A failure is shrunk by proptest to a small input, whose bytes are saved to a
//!   file the message names.
//!
//! Fuzzing a new reader (an importer, say) is one test in `tests/tests/fuzz.rs`:
//!
//! ```text
//! #[test]
//! fn houseexpo_plans() {
//!     let Some(path) = vantage_tests::reference_data("houseexpo/house_expo_room_0000.json") else { return };
//!     Fuzz::new("HouseExpo plan").seed_file(&path).fields(["verts", "bbox"]).run(|input| {
//!         input.judge("plan.json", import_houseexpo(&input.text(), "plan.json"))
//!     });
//! }
//! ```
//!
//! The closure reads the input (`input.text()` for text readers, `input.bytes()`, or
//! `input.write_file("NAME")` for a reader of paths) and hands the result to [`Input::judge`]
//! with the name the reader was given; an error must then start with that name followed by
//! `:LINE:` (or `:LINE:COLUMN:`) with a line of the input, or by `: ` and a message naming one of
//! the [`Fuzz::fields`]. The test binary must install the allocator once:
//! `#[global_allocator] static ALLOC: CountingAllocator = CountingAllocator;`.
//!
//! The suite runs [`Fuzz::cases`] cases per reader (about 1000); `VANTAGE_FUZZ_CASES=N` (or
//! proptest's `PROPTEST_CASES`) sets another count for every reader, and `VANTAGE_FUZZ_SEED=K`
//! another random stream (the default is fixed, so that a run is repeatable).

use std::alloc::{GlobalAlloc, Layout, System};
use std::borrow::Cow;
use std::cell::Cell;
use std::fmt;
use std::io::Write;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestError, TestRng, TestRunner};

/// A real input to mutate: a name for messages and its bytes.
#[derive(Clone, PartialEq, Eq)]
pub struct Seed {
    pub name: String,
    pub bytes: Vec<u8>,
}

impl fmt::Debug for Seed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Seed({}, {} bytes)", self.name, self.bytes.len())
    }
}

impl Seed {
    pub fn new(name: impl Into<String>, bytes: impl Into<Vec<u8>>) -> Seed {
        Seed { name: name.into(), bytes: bytes.into() }
    }

    /// The file at `path`, named by its file name. A seed that cannot be read is a broken
    /// test, so this panics, naming the file.
    pub fn file(path: &Path) -> Seed {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("fuzz seed {}: {e}", path.display()));
        let name = path.file_name().map_or_else(|| path.display().to_string(), |n| n.to_string_lossy().into_owned());
        Seed { name, bytes }
    }

    /// Every file in `dir` whose name ends with `suffix`, in name order.
    pub fn files_in(dir: &Path, suffix: &str) -> Vec<Seed> {
        let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("fuzz seeds {}: {e}", dir.display()));
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file() && p.to_string_lossy().ends_with(suffix))
            .collect();
        paths.sort();
        assert!(!paths.is_empty(), "fuzz seeds: no file ending with {suffix:?} in {}", dir.display());
        paths.iter().map(|p| Seed::file(p)).collect()
    }
}

/// Numbers that break readers: zero and signs, the edges of the integer types, powers of ten
/// far beyond any real value, what is not finite, and digit strings hundreds long.
const EXTREME_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1",
    "-0.000001",
    "65536",
    "2147483648",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551615",
    "18446744073709551616",
    "1000000000",
    "1000000000000",
    "1e12",
    "1e300",
    "1e308",
    "1e309",
    "-1e309",
    "1e-320",
    "NaN",
    "nan",
    "inf",
    "-inf",
    "+inf",
    "0x1F",
    "1_000",
    "1.",
    ".5",
    "--1",
    "1e",
    "",
    "99999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999\
     99999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999\
     999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999",
    "0.00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000\
     0000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000001",
];

/// Text that breaks readers: a byte-order mark, NUL, carriage returns, tabs, accents,
/// right-to-left and combining marks, an emoji, bytes that are not UTF-8 (a lone continuation,
/// a cut sequence, an encoded surrogate), and the punctuation of the formats.
const JUNK: &[&[u8]] = &[
    "\u{FEFF}".as_bytes(),
    b"\0",
    b"\r",
    b"\r\n",
    b"\t",
    "é".as_bytes(),
    "\u{202E}".as_bytes(),
    "\u{0301}".as_bytes(),
    "😀".as_bytes(),
    "\u{FFFD}".as_bytes(),
    b"\xff",
    b"\x80",
    b"\xc3",
    b"\xed\xa0\x80",
    b"[",
    b"]",
    b"[[",
    b"{",
    b"}",
    b"\"",
    b"'",
    b"=",
    b":",
    b",",
    b"#",
    b"\\",
    b"\n",
    b" ",
    b"-",
    b".",
];

/// A choice among however many there are when it is made: `Pick(k)` of `n` is
/// `floor(k n / 2^64)`, so that it shrinks towards the first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Pick(pub u64);

impl Pick {
    /// The chosen index in `0..n` (`n` must not be 0).
    pub fn index(self, n: usize) -> usize {
        ((u128::from(self.0) * n as u128) >> 64) as usize
    }
}

/// One change to an input. Positions are [`Pick`]s, resolved against the input as it is when
/// the change is applied, so that a shrunk list of changes still applies.
#[derive(Clone, Debug)]
pub enum Mutation {
    FlipBit { at: Pick, bit: u8 },
    InsertBytes { at: Pick, bytes: Vec<u8> },
    DeleteBytes { at: Pick, len: u16 },
    Truncate { at: Pick },
    DeleteLines { line: Pick, n: u8 },
    DuplicateLine { line: Pick, times: u8 },
    SwapLines { a: Pick, b: Pick },
    CopyLine { from: Pick, to: Pick },
    ReplaceNumber { which: Pick, with: Pick },
    InflateNumber { which: Pick, zeros: u8 },
    NegateNumber { which: Pick },
    ReplaceWord { which: Pick, with: Pick },
    InsertJunk { at: Pick, junk: Pick },
}

/// The strategy of single mutations; numbers and words (which keep a file's syntax) weigh the
/// most, so that many cases reach the checks behind the parser.
pub fn mutation() -> impl Strategy<Value = Mutation> {
    let i = || any::<u64>().prop_map(Pick);
    prop_oneof![
        2 => (i(), 0u8..8).prop_map(|(at, bit)| Mutation::FlipBit { at, bit }),
        1 => (i(), prop::collection::vec(any::<u8>(), 1..8)).prop_map(|(at, bytes)| Mutation::InsertBytes { at, bytes }),
        1 => (i(), 1u16..64).prop_map(|(at, len)| Mutation::DeleteBytes { at, len }),
        1 => i().prop_map(|at| Mutation::Truncate { at }),
        2 => (i(), 1u8..4).prop_map(|(line, n)| Mutation::DeleteLines { line, n }),
        2 => (i(), 1u8..16).prop_map(|(line, times)| Mutation::DuplicateLine { line, times }),
        1 => (i(), i()).prop_map(|(a, b)| Mutation::SwapLines { a, b }),
        1 => (i(), i()).prop_map(|(from, to)| Mutation::CopyLine { from, to }),
        5 => (i(), i()).prop_map(|(which, with)| Mutation::ReplaceNumber { which, with }),
        2 => (i(), 1u8..24).prop_map(|(which, zeros)| Mutation::InflateNumber { which, zeros }),
        1 => i().prop_map(|which| Mutation::NegateNumber { which }),
        3 => (i(), i()).prop_map(|(which, with)| Mutation::ReplaceWord { which, with }),
        2 => (i(), i()).prop_map(|(at, junk)| Mutation::InsertJunk { at, junk }),
    ]
}

/// A mutated input: its seed, what was done to it, and the bytes.
#[derive(Clone)]
pub struct Input {
    seed: String,
    steps: Vec<String>,
    bytes: Vec<u8>,
    scratch: Arc<PathBuf>,
}

impl fmt::Debug for Input {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ({} bytes) after: ", self.seed, self.bytes.len())?;
        if self.steps.is_empty() {
            write!(f, "nothing (the seed itself)")
        } else {
            write!(f, "{}", self.steps.join("; "))
        }
    }
}

impl Input {
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// The input as text, invalid UTF-8 replaced (for readers that take a `&str`).
    pub fn text(&self) -> Cow<'_, str> {
        String::from_utf8_lossy(&self.bytes)
    }

    /// The seed's name.
    pub fn seed(&self) -> &str {
        &self.seed
    }

    /// The number of lines, a last line without a newline included.
    pub fn n_lines(&self) -> usize {
        count_lines(&self.bytes)
    }

    /// Writes `bytes` as the file `name` in the run's own scratch folder and returns its path,
    /// for readers that take a path (cases of one run follow one another, so a name is reused).
    pub fn write_file_with(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let path = self.scratch.join(name);
        std::fs::write(&path, bytes).unwrap_or_else(|e| panic!("fuzz scratch file {}: {e}", path.display()));
        path
    }

    /// The run's own scratch folder (for files a case needs beside its input, written once).
    pub fn scratch_dir(&self) -> &Path {
        &self.scratch
    }

    /// Writes the input as the file `name` in the scratch folder: see [`Input::write_file_with`].
    pub fn write_file(&self, name: &str) -> PathBuf {
        self.write_file_with(name, &self.bytes)
    }

    /// The outcome of reading this input: accepted, or rejected with the error (its alternate
    /// form, `{:#}`, so that an `anyhow` chain shows whole), which must start with `origin`,
    /// the name the reader was given.
    pub fn judge<T, E: fmt::Display>(&self, origin: impl Into<String>, result: Result<T, E>) -> Outcome {
        match result {
            Ok(_) => Outcome::Accepted,
            Err(e) => Outcome::Rejected(Rejection {
                origin: origin.into(),
                message: format!("{e:#}"),
                n_lines: self.n_lines(),
            }),
        }
    }
}

fn count_lines(bytes: &[u8]) -> usize {
    let newlines = bytes.iter().filter(|b| **b == b'\n').count();
    newlines + usize::from(!bytes.is_empty() && bytes.last() != Some(&b'\n'))
}

/// What a reader made of an input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    Accepted,
    Rejected(Rejection),
}

impl Outcome {
    /// The same outcome with errors checked against `n_lines` lines (for a reader whose lines
    /// are not the input's bytes', e.g. of a compressed file).
    pub fn with_lines(self, n_lines: usize) -> Outcome {
        match self {
            Outcome::Rejected(r) => Outcome::Rejected(Rejection { n_lines, ..r }),
            accepted => accepted,
        }
    }

    /// The outcome of two readings of one input (say, from text and from a file): rejected if
    /// either was, the first rejection first.
    pub fn and(self, other: Outcome) -> Outcome {
        match self {
            Outcome::Accepted => other,
            rejected => rejected,
        }
    }
}

/// An error a reader returned, with what it must name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rejection {
    /// The name the reader was given for its input (a file name, a path, `--set ...`).
    pub origin: String,
    /// The error as the user sees it.
    pub message: String,
    /// The input's number of lines: a line the error names must lie in `1..=n_lines + 1` (the
    /// line after the last is the end of the file).
    pub n_lines: usize,
}

/// Checks that an error says where the problem is; `Err` says how it does not.
pub type Locator = fn(&Rejection, &[String]) -> Result<(), String>;

/// The usual check: the message is `ORIGIN:LINE: ...` or `ORIGIN:LINE:COLUMN: ...` with a line
/// of the input, or `ORIGIN: ...` naming one of `fields` as a whole word.
pub fn file_and_line_or_field(r: &Rejection, fields: &[String]) -> Result<(), String> {
    let Some(rest) = r.message.strip_prefix(r.origin.as_str()) else {
        return Err(format!("the error does not start with the input's name {:?}", r.origin));
    };
    if let Some(line) = leading_line(rest) {
        return if line >= 1 && line <= r.n_lines + 1 {
            Ok(())
        } else {
            Err(format!("the error names line {line}, but the input has {} lines", r.n_lines))
        };
    }
    let Some(body) = rest.strip_prefix(": ") else {
        return Err(format!("after {:?} the error has neither `:LINE:` nor `: `", r.origin));
    };
    if fields.iter().any(|f| contains_word(body, f)) {
        Ok(())
    } else {
        Err(format!("the error names no line and none of the fields {fields:?}"))
    }
}

/// The line of `:LINE:` or `:LINE:COLUMN:` at the start of `rest`.
fn leading_line(rest: &str) -> Option<usize> {
    let after = rest.strip_prefix(':')?;
    let digits = after.bytes().take_while(u8::is_ascii_digit).count();
    if digits == 0 {
        return None;
    }
    let tail = &after[digits..];
    let column = tail.strip_prefix(':').map(|t| t.bytes().take_while(u8::is_ascii_digit).count());
    let ends_well = match column {
        Some(0) => true,
        Some(n) => tail[1 + n..].starts_with(':'),
        None => false,
    };
    if ends_well { after[..digits].parse().ok().or(Some(usize::MAX)) } else { None }
}

/// Whether `word` occurs in `text` with no letter, digit or `_` right before or after it.
pub fn contains_word(text: &str, word: &str) -> bool {
    let is_word = |c: char| c.is_alphanumeric() || c == '_';
    text.match_indices(word).any(|(i, _)| {
        let before = text[..i].chars().next_back();
        let after = text[i + word.len()..].chars().next();
        !before.is_some_and(is_word) && !after.is_some_and(is_word)
    })
}

/// The strategy of inputs: one of `seeds`, changed by one to four mutations.
pub fn mutated(seeds: Arc<Vec<Seed>>, scratch: Arc<PathBuf>) -> impl Strategy<Value = Input> {
    let n = seeds.len();
    (0..n, prop::collection::vec(mutation(), 1..=4)).prop_map(move |(k, mutations)| {
        let seed = &seeds[k];
        let mut bytes = seed.bytes.clone();
        // A case may grow to twice its seed (plus a little): duplicated lines are capped.
        let budget = 2 * seed.bytes.len() + 4096;
        let steps = mutations.iter().map(|m| apply(&mut bytes, m, budget)).collect();
        Input { seed: seed.name.clone(), steps, bytes, scratch: scratch.clone() }
    })
}

/// Applies one mutation and describes what it did, with positions as line numbers or byte
/// offsets of the input before it.
pub fn apply(bytes: &mut Vec<u8>, m: &Mutation, budget: usize) -> String {
    match m {
        Mutation::FlipBit { at, bit } => {
            if bytes.is_empty() {
                return "flip a bit: nothing to flip".into();
            }
            let i = at.index(bytes.len());
            bytes[i] ^= 1 << bit;
            format!("flip bit {bit} of byte {i}")
        }
        Mutation::InsertBytes { at, bytes: new } => {
            let i = at.index(bytes.len() + 1);
            bytes.splice(i..i, new.iter().copied());
            format!("insert {} at byte {i}", new.escape_ascii())
        }
        Mutation::DeleteBytes { at, len } => {
            if bytes.is_empty() {
                return "delete bytes: nothing to delete".into();
            }
            let i = at.index(bytes.len());
            let end = (i + usize::from(*len)).min(bytes.len());
            bytes.drain(i..end);
            format!("delete bytes {i}..{end}")
        }
        Mutation::Truncate { at } => {
            let i = at.index(bytes.len() + 1);
            bytes.truncate(i);
            format!("truncate to {i} bytes")
        }
        Mutation::DeleteLines { line, n } => {
            let mut lines = split_lines(bytes);
            if lines.is_empty() {
                return "delete lines: no lines".into();
            }
            let i = line.index(lines.len());
            let end = (i + usize::from(*n)).min(lines.len());
            lines.drain(i..end);
            *bytes = lines.concat();
            format!("delete lines {}..={}", i + 1, end)
        }
        Mutation::DuplicateLine { line, times } => {
            let mut lines = split_lines(bytes);
            if lines.is_empty() {
                return "duplicate a line: no lines".into();
            }
            let i = line.index(lines.len());
            let room = budget.saturating_sub(bytes.len()) / lines[i].len().max(1);
            let times = usize::from(*times).min(room);
            let copy = lines[i].clone();
            lines.splice(i..i, std::iter::repeat_n(copy, times));
            *bytes = lines.concat();
            format!("repeat line {} {times} more times", i + 1)
        }
        Mutation::SwapLines { a, b } => {
            let mut lines = split_lines(bytes);
            if lines.is_empty() {
                return "swap lines: no lines".into();
            }
            let (i, j) = (a.index(lines.len()), b.index(lines.len()));
            lines.swap(i, j);
            *bytes = lines.concat();
            format!("swap lines {} and {}", i + 1, j + 1)
        }
        Mutation::CopyLine { from, to } => {
            let mut lines = split_lines(bytes);
            if lines.is_empty() || bytes.len() >= budget {
                return "copy a line: no lines or no room".into();
            }
            let (i, j) = (from.index(lines.len()), to.index(lines.len() + 1));
            let copy = lines[i].clone();
            lines.insert(j, copy);
            *bytes = lines.concat();
            format!("copy line {} before line {}", i + 1, j + 1)
        }
        Mutation::ReplaceNumber { which, with } => {
            let new = EXTREME_NUMBERS[with.index(EXTREME_NUMBERS.len())];
            replace_span(bytes, &number_spans(bytes), which, new.as_bytes(), "number")
        }
        Mutation::InflateNumber { which, zeros } => {
            let spans = number_spans(bytes);
            if spans.is_empty() {
                return "inflate a number: no numbers".into();
            }
            let (start, end) = spans[which.index(spans.len())];
            // The zeros go after the integer digits, so that 52 becomes 52000 and 0.5 5000.5.
            let digits_end = bytes[start..end]
                .iter()
                .position(|b| !(b.is_ascii_digit() || *b == b'-' || *b == b'+'))
                .map_or(end, |p| start + p);
            let zeros = vec![b'0'; usize::from(*zeros)];
            let old = bytes[start..end].escape_ascii().to_string();
            bytes.splice(digits_end..digits_end, zeros.iter().copied());
            format!("inflate the number {old} at byte {start} by {} zeros", zeros.len())
        }
        Mutation::NegateNumber { which } => {
            let spans = number_spans(bytes);
            if spans.is_empty() {
                return "negate a number: no numbers".into();
            }
            let (start, end) = spans[which.index(spans.len())];
            let old = bytes[start..end].escape_ascii().to_string();
            bytes.insert(start, b'-');
            format!("negate the number {old} at byte {start}")
        }
        Mutation::ReplaceWord { which, with } => {
            let spans = word_spans(bytes);
            if spans.is_empty() {
                return "replace a word: no words".into();
            }
            let (s, e) = spans[with.index(spans.len())];
            let new = bytes[s..e].to_vec();
            replace_span(bytes, &spans, which, &new, "word")
        }
        Mutation::InsertJunk { at, junk } => {
            let new = JUNK[junk.index(JUNK.len())];
            let i = at.index(bytes.len() + 1);
            bytes.splice(i..i, new.iter().copied());
            format!("insert {} at byte {i}", new.escape_ascii())
        }
    }
}

fn replace_span(bytes: &mut Vec<u8>, spans: &[(usize, usize)], which: &Pick, new: &[u8], what: &str) -> String {
    if spans.is_empty() {
        return format!("replace a {what}: no {what}s");
    }
    let (start, end) = spans[which.index(spans.len())];
    let old = bytes[start..end].escape_ascii().to_string();
    bytes.splice(start..end, new.iter().copied());
    let shown = if new.len() > 24 {
        format!("{}... ({} chars)", new[..12].escape_ascii(), new.len())
    } else {
        new.escape_ascii().to_string()
    };
    format!("replace the {what} {old} at byte {start} with {shown}")
}

/// The lines of `bytes`, each with its newline.
fn split_lines(bytes: &[u8]) -> Vec<Vec<u8>> {
    bytes.split_inclusive(|b| *b == b'\n').map(<[u8]>::to_vec).collect()
}

/// The byte ranges of numbers: an optional sign, digits with `.`, `_` and an exponent.
fn number_spans(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let starts_digits = bytes[i].is_ascii_digit()
            || (matches!(bytes[i], b'-' | b'+' | b'.') && bytes.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (bytes[i - 1].is_ascii_alphanumeric() || bytes[i - 1] == b'_');
        if !starts_digits || after_word {
            i += 1;
            continue;
        }
        let start = i;
        i += 1;
        while i < bytes.len() {
            let b = bytes[i];
            let exponent_sign = matches!(b, b'-' | b'+') && matches!(bytes[i - 1], b'e' | b'E');
            if b.is_ascii_digit() || matches!(b, b'.' | b'_' | b'e' | b'E') || exponent_sign {
                i += 1;
            } else {
                break;
            }
        }
        spans.push((start, i));
    }
    spans
}

/// The byte ranges of words: runs of letters, digits, `_`, `.` and `-`.
fn word_spans(bytes: &[u8]) -> Vec<(usize, usize)> {
    let is_word = |b: u8| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'.' | b'-');
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if !is_word(bytes[i]) {
            i += 1;
            continue;
        }
        let start = i;
        while i < bytes.len() && is_word(bytes[i]) {
            i += 1;
        }
        spans.push((start, i));
    }
    spans
}

/// Runs one reader over mutated seeds; see the module's documentation.
#[derive(Debug)]
pub struct Fuzz {
    reader: String,
    seeds: Vec<Seed>,
    fields: Vec<String>,
    cases: u32,
    watchdog: Duration,
    extra_allowance: usize,
    locator: Locator,
    seeds_must_pass: bool,
}

/// Memory a case may allocate at its peak on top of [`ALLOWANCE_PER_BYTE`] per input byte.
pub const BASE_ALLOWANCE: usize = 4 << 20;

/// Memory a case may allocate at its peak per byte of input.
pub const ALLOWANCE_PER_BYTE: usize = 64;

/// No single allocation in a case may be larger than this: it is refused (the process stops
/// with a message naming the case) rather than attempted.
pub const HARD_LIMIT: usize = 256 << 20;

impl Fuzz {
    /// A run for the reader `reader` (a name for messages), with no seeds yet, 1000 cases, a
    /// 20 s watchdog and the usual [`file_and_line_or_field`] check.
    pub fn new(reader: impl Into<String>) -> Fuzz {
        Fuzz {
            reader: reader.into(),
            seeds: Vec::new(),
            fields: Vec::new(),
            cases: 1000,
            watchdog: Duration::from_secs(20),
            extra_allowance: 0,
            locator: file_and_line_or_field,
            seeds_must_pass: true,
        }
    }

    pub fn seed(mut self, seed: Seed) -> Fuzz {
        self.seeds.push(seed);
        self
    }

    pub fn seeds(mut self, seeds: impl IntoIterator<Item = Seed>) -> Fuzz {
        self.seeds.extend(seeds);
        self
    }

    pub fn seed_file(self, path: &Path) -> Fuzz {
        self.seed(Seed::file(path))
    }

    /// The fields an error without a line may name instead (`DIMENSION`, `width`, ...).
    pub fn fields<S: ToString>(mut self, fields: impl IntoIterator<Item = S>) -> Fuzz {
        self.fields.extend(fields.into_iter().map(|f| f.to_string()));
        self
    }

    /// The number of cases when neither `VANTAGE_FUZZ_CASES` nor `PROPTEST_CASES` is set.
    pub fn cases(mut self, cases: u32) -> Fuzz {
        self.cases = cases;
        self
    }

    /// How long one case may take before it counts as a hang.
    pub fn watchdog(mut self, watchdog: Duration) -> Fuzz {
        self.watchdog = watchdog;
        self
    }

    /// Memory a case may allocate beyond the usual allowance: a reader's documented limit.
    pub fn extra_allowance(mut self, bytes: usize) -> Fuzz {
        self.extra_allowance = bytes;
        self
    }

    /// Another check of errors than [`file_and_line_or_field`].
    pub fn locator(mut self, locator: Locator) -> Fuzz {
        self.locator = locator;
        self
    }

    /// Lets an unmutated seed be rejected (by default every seed must be accepted, which shows
    /// that the test reads its inputs as intended).
    pub fn seeds_may_fail(mut self) -> Fuzz {
        self.seeds_must_pass = false;
        self
    }

    /// The number of cases this run will try.
    pub fn n_cases(&self) -> u32 {
        let from_env = |name: &str| std::env::var(name).ok().and_then(|v| v.trim().parse::<u32>().ok());
        from_env("VANTAGE_FUZZ_CASES").or_else(|| from_env("PROPTEST_CASES")).unwrap_or(self.cases)
    }

    /// Runs the cases; panics with the smallest failing input found, if any, saved to a file.
    pub fn run<F>(self, check: F)
    where
        F: Fn(&Input) -> Outcome + Send + Sync + 'static,
    {
        assert!(!self.seeds.is_empty(), "fuzz {}: no seeds", self.reader);
        assert!(
            allocator_installed(),
            "fuzz {}: the test binary must install the counting allocator: \
             #[global_allocator] static ALLOC: vantage_tests::fuzz::CountingAllocator = \
             vantage_tests::fuzz::CountingAllocator;",
            self.reader
        );
        let started = Instant::now();
        let slug: String = self.reader.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '-' }).collect();
        let scratch = std::env::temp_dir().join(format!("vantage-fuzz-{}-{slug}", std::process::id()));
        std::fs::create_dir_all(&scratch).unwrap_or_else(|e| panic!("fuzz scratch {}: {e}", scratch.display()));
        let scratch = Arc::new(scratch);
        let check = Arc::new(check);
        let judge = Judge {
            fields: self.fields.clone(),
            watchdog: self.watchdog,
            extra_allowance: self.extra_allowance,
            locator: self.locator,
        };
        let stats = std::cell::RefCell::new(Stats::default());

        for seed in &self.seeds {
            let input = Input {
                seed: seed.name.clone(),
                steps: Vec::new(),
                bytes: seed.bytes.clone(),
                scratch: scratch.clone(),
            };
            let (outcome, verdict) = judge.case(&check, input);
            if let Err(e) = verdict {
                panic!("fuzz {}: the unmutated seed {} fails: {e}", self.reader, seed.name);
            }
            if self.seeds_must_pass && outcome != Some(Outcome::Accepted) {
                panic!("fuzz {}: the unmutated seed {} is rejected: {outcome:?}", self.reader, seed.name);
            }
        }

        let n_cases = self.n_cases();
        let config = Config {
            cases: n_cases,
            failure_persistence: None,
            max_shrink_iters: 2000,
            max_shrink_time: 120_000,
            ..Config::default()
        };
        let mut runner =
            TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &rng_seed(&self.reader)));
        let strategy = mutated(Arc::new(self.seeds.clone()), scratch.clone());
        let result = runner.run(&strategy, |input| {
            let (len, allowance) = (input.bytes.len(), judge.allowance(&input));
            let t = Instant::now();
            let (outcome, verdict) = judge.case(&check, input);
            let peak = verdict.as_ref().ok().copied();
            stats.borrow_mut().add(len, allowance, outcome.as_ref(), t.elapsed(), peak);
            verdict.map(|_| ()).map_err(TestCaseError::fail)
        });
        let stats = stats.into_inner();
        let summary = stats.summary(&self.reader, n_cases, started.elapsed());
        let _ = writeln!(std::io::stderr().lock(), "{summary}");
        match result {
            Ok(()) => {
                let _ = std::fs::remove_dir_all(scratch.as_path());
            }
            Err(TestError::Fail(reason, input)) => {
                let saved = scratch.join("failing-input");
                let _ = std::fs::write(&saved, &input.bytes);
                panic!(
                    "fuzz {}: {reason}\nthe smallest failing input: {input:?}\nits bytes: {}",
                    self.reader,
                    saved.display()
                );
            }
            Err(TestError::Abort(reason)) => panic!("fuzz {}: aborted: {reason}", self.reader),
        }
    }
}

/// The random stream of a reader: its name and `VANTAGE_FUZZ_SEED` (default 0).
fn rng_seed(reader: &str) -> [u8; 32] {
    let k: u64 = std::env::var("VANTAGE_FUZZ_SEED").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(0);
    let mut h = 0xCBF2_9CE4_8422_2325u64 ^ k;
    let mut seed = [0u8; 32];
    for (i, chunk) in seed.chunks_mut(8).enumerate() {
        for b in reader.bytes().chain([i as u8]) {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01B3);
        }
        chunk.copy_from_slice(&h.to_le_bytes());
    }
    seed
}

/// Runs single cases and decides whether they pass.
struct Judge {
    fields: Vec<String>,
    watchdog: Duration,
    extra_allowance: usize,
    locator: Locator,
}

/// What one case did: its peak allocation in bytes.
type Verdict = Result<usize, String>;

impl Judge {
    /// The most a case may allocate at its peak.
    fn allowance(&self, input: &Input) -> usize {
        BASE_ALLOWANCE + ALLOWANCE_PER_BYTE * input.bytes.len() + self.extra_allowance
    }

    /// Runs `check` on `input` in a thread of its own; returns the outcome (none when the
    /// reader panicked or hung) and whether the case passes.
    fn case<F>(&self, check: &Arc<F>, input: Input) -> (Option<Outcome>, Verdict)
    where
        F: Fn(&Input) -> Outcome + Send + Sync + 'static,
    {
        let allowance = self.allowance(&input);
        let description = format!("{input:?}");
        let (tx, rx) = mpsc::channel();
        let check = check.clone();
        let spawned = std::thread::Builder::new().name("fuzz case".into()).spawn(move || {
            let guard = CaseGuard::enter(&description);
            let result = catch_unwind(AssertUnwindSafe(|| check(&input)));
            let peak = guard.peak();
            drop(guard);
            drop(input);
            let _ = tx.send((result.map_err(|p| panic_message(p.as_ref())), peak));
        });
        let Ok(handle) = spawned else {
            return (None, Err("cannot start a thread for the case".into()));
        };
        match rx.recv_timeout(self.watchdog) {
            Ok((Ok(outcome), peak)) => {
                let _ = handle.join();
                let verdict = if peak > allowance {
                    Err(format!(
                        "the case allocated {peak} bytes at its peak, more than the {allowance} allowed for its size"
                    ))
                } else if let Outcome::Rejected(r) = &outcome {
                    (self.locator)(r, &self.fields).map(|()| peak).map_err(|why| format!("{why}: {:?}", r.message))
                } else {
                    Ok(peak)
                };
                (Some(outcome), verdict)
            }
            Ok((Err(panic), _)) => {
                let _ = handle.join();
                (None, Err(format!("the reader panicked: {panic}")))
            }
            // The thread is left running: it cannot be stopped, and the test fails anyway.
            Err(mpsc::RecvTimeoutError::Timeout) => {
                (None, Err(format!("the reader did not return within {:?}: a hang", self.watchdog)))
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                let _ = handle.join();
                (None, Err("the case's thread ended without a result".into()))
            }
        }
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// Counts for the summary line.
#[derive(Debug, Default)]
struct Stats {
    n: usize,
    accepted: usize,
    rejected: usize,
    largest_input: usize,
    peak: usize,
    /// The largest peak as a share of its case's allowance.
    peak_share: f64,
    slowest: Duration,
}

impl Stats {
    fn add(&mut self, len: usize, allowance: usize, outcome: Option<&Outcome>, elapsed: Duration, peak: Option<usize>) {
        self.n += 1;
        match outcome {
            Some(Outcome::Accepted) => self.accepted += 1,
            Some(Outcome::Rejected(_)) => self.rejected += 1,
            None => {}
        }
        self.largest_input = self.largest_input.max(len);
        if let Some(peak) = peak {
            self.peak = self.peak.max(peak);
            self.peak_share = self.peak_share.max(peak as f64 / allowance as f64);
        }
        self.slowest = self.slowest.max(elapsed);
    }

    fn summary(&self, reader: &str, n_cases: u32, wall: Duration) -> String {
        format!(
            "fuzz {reader}: {n_cases} cases ({} inputs run: {} accepted, {} rejected), largest input {} bytes, \
             peak allocation {} bytes (at most {:.1} % of a case's allowance), slowest case {:.1} ms, {:.1} s",
            self.n,
            self.accepted,
            self.rejected,
            self.largest_input,
            self.peak,
            100.0 * self.peak_share,
            self.slowest.as_secs_f64() * 1e3,
            wall.as_secs_f64()
        )
    }
}

thread_local! {
    /// Bytes allocated and not yet freed by this thread (frees of other threads' memory make
    /// it go down, hence signed).
    static LIVE: Cell<isize> = const { Cell::new(0) };
    /// The most `LIVE` has been since the case began.
    static PEAK: Cell<isize> = const { Cell::new(0) };
    /// Whether a case runs on this thread, and its description (for a refused allocation).
    static CASE: Cell<(*const u8, usize)> = const { Cell::new((std::ptr::null(), 0)) };
    /// Set on every allocation; tells whether the allocator is installed.
    static SEEN: Cell<bool> = const { Cell::new(false) };
}

/// A global allocator that counts, per thread, the bytes allocated, so that a case's peak can
/// be measured; inside a case it refuses any single allocation above [`HARD_LIMIT`], printing
/// the case first. Install it in a test binary that fuzzes:
/// `#[global_allocator] static ALLOC: CountingAllocator = CountingAllocator;`.
#[derive(Debug)]
pub struct CountingAllocator;

fn note(delta: isize) {
    let _ = LIVE.try_with(|live| {
        let now = live.get().wrapping_add(delta);
        live.set(now);
        let _ = PEAK.try_with(|peak| peak.set(peak.get().max(now)));
    });
    let _ = SEEN.try_with(|s| s.set(true));
}

/// Whether an allocation of `size` bytes is refused; if so, says so on the standard error.
fn refuse(size: usize) -> bool {
    if size <= HARD_LIMIT {
        return false;
    }
    let (ptr, len) = CASE.try_with(Cell::get).unwrap_or((std::ptr::null(), 0));
    if ptr.is_null() {
        return false;
    }
    // The description lives as long as the case (see `CaseGuard`), which is running now.
    #[allow(unsafe_code)]
    let description = unsafe { std::slice::from_raw_parts(ptr, len) };
    let mut err = std::io::stderr();
    let _ = err.write_all(b"\nfuzz: a reader asked for ");
    let _ = write!(err, "{size} bytes in one allocation (more than the {HARD_LIMIT} allowed), reading: ");
    let _ = err.write_all(description);
    let _ = err.write_all(b"\n");
    true
}

// A global allocator can only be written as an `unsafe impl`; this one forwards every call to
// the system allocator unchanged and only counts sizes in thread-local cells (which need no
// allocation), or refuses a request by returning null, as the trait allows.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if refuse(layout.size()) {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            note(layout.size() as isize);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if refuse(layout.size()) {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            note(layout.size() as isize);
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        note(-(layout.size() as isize));
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if refuse(new_size) {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            note(new_size as isize - layout.size() as isize);
        }
        p
    }
}

/// Whether the counting allocator is the global one: an allocation must be seen.
fn allocator_installed() -> bool {
    let _ = SEEN.try_with(|s| s.set(false));
    let probe = std::hint::black_box(vec![0u8; 64]);
    drop(probe);
    SEEN.try_with(Cell::get).unwrap_or(false)
}

/// Marks a case as running on this thread, from its creation to its drop, and measures the
/// peak of the bytes it allocates.
struct CaseGuard<'a> {
    baseline: isize,
    _description: &'a str,
}

impl<'a> CaseGuard<'a> {
    fn enter(description: &'a str) -> CaseGuard<'a> {
        let baseline = LIVE.try_with(Cell::get).unwrap_or(0);
        let _ = PEAK.try_with(|p| p.set(baseline));
        let _ = CASE.try_with(|c| c.set((description.as_ptr(), description.len())));
        CaseGuard { baseline, _description: description }
    }

    /// The most bytes the case has had allocated at once.
    fn peak(&self) -> usize {
        let peak = PEAK.try_with(Cell::get).unwrap_or(self.baseline);
        usize::try_from(peak - self.baseline).unwrap_or(0)
    }
}

impl Drop for CaseGuard<'_> {
    fn drop(&mut self) {
        let _ = CASE.try_with(|c| c.set((std::ptr::null(), 0)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::strategy::ValueTree;

    #[global_allocator]
    static ALLOC: CountingAllocator = CountingAllocator;

    fn tiny() -> Fuzz {
        Fuzz::new("harness self-test").seed(Seed::new("n.txt", "n = 52\nm = 7\n")).cases(50)
    }

    #[test]
    fn a_well_behaved_reader_passes() {
        tiny().run(|input| {
            let text = input.text();
            let bad = text.lines().position(|l| l.split('=').nth(1).is_none_or(|v| v.trim().parse::<u32>().is_err()));
            match bad {
                Some(i) => input.judge("n.txt", Err::<(), _>(format!("n.txt:{}: not `key = count`", i + 1))),
                None => Outcome::Accepted,
            }
        });
    }

    #[test]
    #[should_panic(expected = "the reader panicked: boom")]
    fn a_panic_fails() {
        tiny().run(|input| if input.steps.is_empty() { Outcome::Accepted } else { panic!("boom") });
    }

    #[test]
    #[should_panic(expected = "a hang")]
    fn a_hang_fails_naming_the_input() {
        tiny().watchdog(Duration::from_millis(50)).run(|_| {
            std::thread::sleep(Duration::from_millis(400));
            Outcome::Accepted
        });
    }

    #[test]
    #[should_panic(expected = "more than the")]
    fn an_allocation_out_of_proportion_fails() {
        tiny().run(|input| {
            if input.steps.is_empty() {
                return Outcome::Accepted;
            }
            // As a reader that believes a count in the file: 8 MiB for a 14-byte input.
            let v = std::hint::black_box(vec![1u8; 8 << 20]);
            drop(v);
            Outcome::Accepted
        });
    }

    #[test]
    #[should_panic(expected = "the error names no line")]
    fn an_error_without_a_place_fails() {
        tiny().run(|input| {
            if input.steps.is_empty() { Outcome::Accepted } else { input.judge("n.txt", Err::<(), _>("n.txt: bad")) }
        });
    }

    #[test]
    #[should_panic(expected = "the unmutated seed n.txt is rejected")]
    fn a_rejected_seed_fails() {
        tiny().run(|input| input.judge("n.txt", Err::<(), _>("n.txt:1: bad")));
    }

    fn rejection(message: &str, n_lines: usize) -> Rejection {
        Rejection { origin: "a.toml".into(), message: message.into(), n_lines }
    }

    #[test]
    fn an_error_must_name_the_file_and_a_line_of_it_or_a_field() {
        let ok = |m: &str| file_and_line_or_field(&rejection(m, 10), &["DIMENSION".to_string()]);
        assert_eq!(ok("a.toml:3: bad"), Ok(()));
        assert_eq!(ok("a.toml:11:4: at the end"), Ok(()));
        assert_eq!(ok("a.toml: no DIMENSION"), Ok(()));
        assert!(ok("a.toml:0: whole file").is_err());
        assert!(ok("a.toml:12: past the end").is_err());
        assert!(ok("b.toml:3: another file").is_err());
        assert!(ok("line 3: no file").is_err());
        assert!(ok("a.toml: no DIMENSIONS").is_err(), "a whole word");
        assert!(ok("a.toml: something is wrong").is_err());
        assert!(ok("a.toml:3x: not a line").is_err());
    }

    #[test]
    fn words_are_whole() {
        assert!(contains_word("missing `width` here", "width"));
        assert!(contains_word("width", "width"));
        assert!(!contains_word("widths", "width"));
        assert!(!contains_word("pgm_width", "width"));
        assert!(contains_word("robot.lrf.n_beams = 0", "robot.lrf.n_beams"));
    }

    #[test]
    fn numbers_and_words_are_found_where_a_reader_sees_them() {
        let text = b"DIMENSION : 52\nx = -1.5e-3, y=2\nname_2 = \"a.b\"\n";
        let numbers: Vec<&[u8]> = number_spans(text).iter().map(|&(s, e)| &text[s..e]).collect();
        assert_eq!(numbers, [&b"52"[..], b"-1.5e-3", b"2"]);
        let words: Vec<&[u8]> = word_spans(text).iter().map(|&(s, e)| &text[s..e]).collect();
        assert_eq!(words, [&b"DIMENSION"[..], b"52", b"x", b"-1.5e-3", b"y", b"2", b"name_2", b"a.b"]);
    }

    #[test]
    fn mutations_apply_to_any_input_and_say_what_they_did() {
        let mut runner = TestRunner::deterministic();
        let strategy = prop::collection::vec(mutation(), 1..=4);
        for seed in [&b""[..], b"\n", b"x", b"DIMENSION : 52\nEOF\n"] {
            for _ in 0..500 {
                let tree = strategy.new_tree(&mut runner).expect("a tree");
                let mut bytes = seed.to_vec();
                for m in tree.current() {
                    let step = apply(&mut bytes, &m, 1024);
                    assert!(!step.is_empty());
                }
                assert!(bytes.len() <= 1024 + 4 * 400, "{}", bytes.len());
            }
        }
        let mut bytes = b"DIMENSION : 52\n".to_vec();
        let step = apply(&mut bytes, &Mutation::InflateNumber { which: Pick(0), zeros: 3 }, 1024);
        assert_eq!(bytes, b"DIMENSION : 52000\n");
        assert_eq!(step, "inflate the number 52 at byte 12 by 3 zeros");
        let step = apply(&mut bytes, &Mutation::DuplicateLine { line: Pick(0), times: 100 }, 60);
        assert_eq!(bytes.len(), 54, "{step}");
    }

    #[test]
    fn lines_are_counted_with_or_without_a_last_newline() {
        assert_eq!(count_lines(b""), 0);
        assert_eq!(count_lines(b"a"), 1);
        assert_eq!(count_lines(b"a\n"), 1);
        assert_eq!(count_lines(b"a\nb"), 2);
    }

    #[test]
    fn a_line_is_read_only_from_line_and_column_prefixes() {
        assert_eq!(leading_line(":3: x"), Some(3));
        assert_eq!(leading_line(":3:14: x"), Some(3));
        assert_eq!(leading_line(": x"), None);
        assert_eq!(leading_line(":3 x"), None);
        assert_eq!(leading_line(":3:1x"), None);
    }
}

//! CPU time and peak memory of the run's processes, read from Linux's `/proc`.
//!
//! The launcher samples every live process about every 100 ms and once more just before it reaps
//! it. `/proc/PID/stat` holds the CPU time of all the process's threads, those that ended
//! included, and still does once the process has exited and waits to be reaped, so the last
//! sample has the whole run's CPU time. `VmHWM` in `/proc/PID/status` is the peak resident set
//! size; it is gone once the process has exited, so the peak is the largest value seen while it
//! ran.

use serde::Serialize;
use std::path::Path;

/// The kernel's unit of the CPU times in `/proc/PID/stat` (`USER_HZ`, 100 on Linux's ABI).
const USER_HZ: f64 = 100.0;

/// What the launcher measured of one process.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ProcessUsage {
    /// User plus system CPU time of all its threads, seconds.
    pub cpu_time_s: f64,
    /// Of that, in user mode.
    pub user_time_s: f64,
    /// The peak resident set size, mebibytes (0 when never sampled).
    pub peak_rss_mib: f64,
}

impl ProcessUsage {
    /// Takes a new sample from `proc_dir` (`/proc/PID`): the CPU times are the newest, the peak
    /// (read only with `read_peak`) the largest seen.
    pub fn update(&mut self, proc_dir: &Path, read_peak: bool) {
        if let Some((user, system)) = std::fs::read_to_string(proc_dir.join("stat")).ok().and_then(|s| cpu_ticks(&s)) {
            self.user_time_s = user as f64 / USER_HZ;
            self.cpu_time_s = (user + system) as f64 / USER_HZ;
        }
        if !read_peak {
            return;
        }
        if let Some(kib) = std::fs::read_to_string(proc_dir.join("status")).ok().and_then(|s| peak_rss_kib(&s)) {
            self.peak_rss_mib = self.peak_rss_mib.max(kib as f64 / 1024.0);
        }
    }
}

/// The resident set size now (`VmRSS` of `/proc/PID/status`), mebibytes.
pub fn rss_mib(proc_dir: &Path) -> Option<f64> {
    let status = std::fs::read_to_string(proc_dir.join("status")).ok()?;
    Some(status_kib(&status, "VmRSS:")? as f64 / 1024.0)
}

/// `utime` and `stime` (fields 14 and 15) of a `/proc/PID/stat` line. The command name (field 2)
/// is in parentheses and may hold spaces, so the fields are counted after its closing one.
fn cpu_ticks(stat: &str) -> Option<(u64, u64)> {
    let after_name = &stat[stat.rfind(')')? + 1..];
    let mut fields = after_name.split_whitespace().skip(11);
    Some((fields.next()?.parse().ok()?, fields.next()?.parse().ok()?))
}

/// The `VmHWM:` line of `/proc/PID/status`, in KiB.
fn peak_rss_kib(status: &str) -> Option<u64> {
    status_kib(status, "VmHWM:")
}

/// A `KEY:   N kB` line of `/proc/PID/status`, in KiB.
fn status_kib(status: &str, key: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with(key))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_ticks_are_counted_after_the_command_name_even_with_spaces() {
        let stat = "4242 (my (odd) stage) S 1 4242 4242 0 -1 4194560 900 0 0 0 1234 56 0 0 20 0 3 0 99";
        assert_eq!(cpu_ticks(stat), Some((1234, 56)));
        assert_eq!(cpu_ticks("garbage"), None);
    }

    #[test]
    fn the_peak_comes_from_vm_hwm() {
        let status = "Name:\tslam\nVmPeak:\t  900000 kB\nVmHWM:\t   51200 kB\nVmRSS:\t   40000 kB\n";
        assert_eq!(peak_rss_kib(status), Some(51200));
        assert_eq!(status_kib(status, "VmRSS:"), Some(40000));
        assert_eq!(peak_rss_kib("Name:\tx\n"), None);
    }

    #[test]
    fn this_process_has_cpu_time_and_memory() {
        let mut usage = ProcessUsage::default();
        let spin: u64 = (0..20_000_000u64).fold(0, |a, b| a.wrapping_add(b * b));
        assert!(spin > 0);
        usage.update(Path::new("/proc/self"), true);
        assert!(usage.peak_rss_mib > 1.0, "{usage:?}");
        assert!(rss_mib(Path::new("/proc/self")).is_some_and(|m| m > 1.0 && m <= usage.peak_rss_mib + 1.0));
        assert!(usage.cpu_time_s >= usage.user_time_s, "{usage:?}");
    }
}

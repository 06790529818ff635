//! What a soak samples of each stage process every second, from `/proc`.

/// One sample of one process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProcessSample {
    /// Process id.
    pub pid: u32,
    /// Resident set size, KiB (`VmRSS`): includes the shared-memory pages the process touched.
    pub rss_kib: u64,
    /// Private resident memory, KiB (`RssAnon`): heap and stacks, what a leak grows.
    pub anon_kib: u64,
    /// Open file descriptors.
    pub fds: u64,
    /// Threads.
    pub threads: u64,
    /// True when the process is a zombie (exited, not reaped).
    pub zombie: bool,
}

/// The children of `parent` with their command lines' second word (the stage name for the
/// launcher's children), from `/proc/*/stat` and `/proc/*/cmdline`.
pub fn children(parent: u32) -> Vec<(u32, String)> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in entries.flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) else {
            continue;
        };
        if parent_of(&stat) != Some(parent) {
            continue;
        }
        let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
        let name = cmd
            .split(|b| *b == 0)
            .nth(1)
            .map(|a| String::from_utf8_lossy(a).into_owned())
            .unwrap_or_default();
        out.push((pid, name));
    }
    out
}

/// The parent pid in a `/proc/<pid>/stat` line (the field after the state, past the command
/// in parentheses, which may itself hold spaces and parentheses).
fn parent_of(stat: &str) -> Option<u32> {
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(1)?.parse().ok()
}

/// When process `pid` started, in clock ticks since boot (`/proc/<pid>/stat` field 22): with
/// the pid it names one process, as a pid is reused once its process is gone.
pub fn start_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = &stat[stat.rfind(')')? + 1..];
    // The fields after the command start at the state, field 3.
    rest.split_whitespace().nth(22 - 3)?.parse().ok()
}

/// Samples process `pid`, `None` if it is gone.
pub fn sample(pid: u32) -> Option<ProcessSample> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse::<u64>().ok())
    };
    let zombie = status
        .lines()
        .find_map(|l| l.strip_prefix("State:"))
        .is_some_and(|s| s.trim_start().starts_with('Z'));
    let fds = std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count() as u64);
    Some(ProcessSample {
        pid,
        rss_kib: field("VmRSS:").unwrap_or(0),
        anon_kib: field("RssAnon:").unwrap_or(0),
        fds,
        threads: field("Threads:").unwrap_or(0),
        zombie,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_parent_is_read_past_a_command_with_spaces_and_parentheses() {
        assert_eq!(parent_of("42 (pcag (x) y) S 17 42 42 0"), Some(17));
        assert_eq!(parent_of("garbage"), None);
    }

    #[test]
    fn this_process_samples_with_memory_fds_and_threads() {
        let s = sample(std::process::id()).expect("this process exists");
        assert!(s.rss_kib > 1000, "{s:?}");
        assert!(s.anon_kib > 100 && s.anon_kib <= s.rss_kib, "{s:?}");
        assert!(s.fds >= 3, "{s:?}");
        assert!(s.threads >= 1, "{s:?}");
        assert!(!s.zombie);
    }

    #[test]
    fn a_process_start_time_is_read_and_tells_a_child_from_its_parent() {
        let me = start_ticks(std::process::id()).expect("this process exists");
        assert_eq!(start_ticks(std::process::id()), Some(me), "stable");
        let mut child = std::process::Command::new("sleep")
            .arg("1")
            .spawn()
            .unwrap();
        let theirs = start_ticks(child.id()).expect("the child exists");
        assert!(
            theirs >= me,
            "a child starts after its parent: {theirs} < {me}"
        );
        child.kill().unwrap();
        child.wait().unwrap();
        assert_eq!(start_ticks(u32::MAX), None);
    }
}

//! When each process worked on each policy frame, kept so that the run's report can join the
//! processes' records frame by frame and tell what made the slowest policy updates slow (the
//! stages' histograms cannot: a p99 of one step and of another are rarely the same update).
//!
//! A span is a named interval of `CLOCK_MONOTONIC` (the same clock in every process on a
//! machine) for one frame of one episode. Recording never allocates: the records are reserved
//! up front, and those beyond the reserve are counted as dropped, not kept. Written on exit as
//! `<stage>.spans[-restartN].csv` beside the histograms.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Records one process keeps at most: 2¹⁸ (7 hours of a 5 Hz policy at two spans a frame,
/// 8 MB, of which only the part written is ever touched).
pub const MAX_RECORDS: usize = 1 << 18;

/// One interval of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Span {
    /// Which span, as an index into the recorder's names.
    pub name: usize,
    /// Episode.
    pub episode: u32,
    /// Frame sequence within the episode.
    pub frame: u64,
    /// Start, monotonic ns.
    pub start_ns: u64,
    /// End, monotonic ns.
    pub end_ns: u64,
}

/// The spans of one process.
#[derive(Debug)]
pub struct FrameSpans {
    names: Vec<&'static str>,
    records: Vec<Span>,
    capacity: usize,
    dropped: u64,
}

/// A span as read back from a file: its name, episode, frame, start and end (monotonic ns).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadSpan {
    /// `<stage>.<span>`.
    pub name: String,
    /// Episode.
    pub episode: u32,
    /// Frame sequence within the episode.
    pub frame: u64,
    /// Start, monotonic ns.
    pub start_ns: u64,
    /// End, monotonic ns.
    pub end_ns: u64,
}

impl FrameSpans {
    /// Spans named `names` (no names: records nothing and reserves nothing), at most
    /// `capacity` of them.
    pub fn new(names: &[&'static str], capacity: usize) -> Self {
        let capacity = if names.is_empty() { 0 } else { capacity };
        Self {
            names: names.to_vec(),
            records: Vec::with_capacity(capacity),
            capacity,
            dropped: 0,
        }
    }

    /// Records span `name` (an index into the names) of `frame` of `episode`. Never
    /// allocates; beyond the capacity the span is counted as dropped. An unknown index is
    /// ignored.
    #[inline]
    pub fn record(&mut self, name: usize, episode: u32, frame: u64, start_ns: u64, end_ns: u64) {
        if name >= self.names.len() {
            return;
        }
        if self.records.len() == self.capacity {
            self.dropped += 1;
            return;
        }
        self.records.push(Span {
            name,
            episode,
            frame,
            start_ns,
            end_ns,
        });
    }

    /// Writes `<dir>/<stage>.spans<suffix>.csv` (a `# dropped N` line, a header, one line a
    /// span named `<stage>.<span>`) unless nothing was recorded or dropped; returns the path.
    pub fn write(&self, dir: &Path, stage: &str, suffix: &str) -> std::io::Result<Option<PathBuf>> {
        if self.records.is_empty() && self.dropped == 0 {
            return Ok(None);
        }
        std::fs::create_dir_all(dir)?;
        let path = dir.join(format!("{stage}.spans{suffix}.csv"));
        let mut out = std::io::BufWriter::new(std::fs::File::create(&path)?);
        writeln!(out, "# dropped {}", self.dropped)?;
        writeln!(out, "span,episode,frame,start_ns,end_ns")?;
        for s in &self.records {
            writeln!(
                out,
                "{stage}.{},{},{},{},{}",
                self.names[s.name], s.episode, s.frame, s.start_ns, s.end_ns
            )?;
        }
        out.flush()?;
        Ok(Some(path))
    }
}

/// Reads a file [`FrameSpans::write`] wrote: its spans and how many were dropped.
pub fn read_spans(path: &Path) -> Result<(Vec<ReadSpan>, u64), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let bad = |line: usize, what: &str| format!("{}:{}: {what}", path.display(), line + 1);
    let mut spans = Vec::new();
    let mut dropped = 0;
    for (i, line) in text.lines().enumerate() {
        if let Some(n) = line.strip_prefix("# dropped ") {
            dropped = n
                .trim()
                .parse()
                .map_err(|_| bad(i, "a count of dropped spans"))?;
            continue;
        }
        if line.is_empty() || line.starts_with('#') || line.starts_with("span,") {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let [name, episode, frame, start, end] = f[..] else {
            return Err(bad(i, "five fields: span,episode,frame,start_ns,end_ns"));
        };
        let number = |s: &str| s.parse::<u64>().map_err(|_| bad(i, "a number"));
        spans.push(ReadSpan {
            name: name.to_string(),
            episode: u32::try_from(number(episode)?).map_err(|_| bad(i, "an episode"))?,
            frame: number(frame)?,
            start_ns: number(start)?,
            end_ns: number(end)?,
        });
    }
    Ok((spans, dropped))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_are_kept_in_order_up_to_the_capacity_and_the_rest_counted() {
        let mut spans = FrameSpans::new(&["integrate", "publish"], 3);
        let reserved = spans.records.capacity();
        spans.record(0, 1, 2, 10, 20);
        spans.record(1, 1, 2, 20, 25);
        spans.record(7, 1, 2, 0, 0);
        spans.record(0, 1, 3, 30, 40);
        spans.record(1, 1, 3, 40, 45);
        spans.record(1, 1, 4, 50, 55);
        assert_eq!(spans.records.len(), 3);
        assert_eq!(spans.dropped, 2, "the unknown name is ignored, not dropped");
        assert_eq!(
            spans.records.capacity(),
            reserved,
            "recording never grew the reserve"
        );
        assert_eq!(
            spans.records[2],
            Span {
                name: 0,
                episode: 1,
                frame: 3,
                start_ns: 30,
                end_ns: 40
            }
        );
        let none = FrameSpans::new(&[], MAX_RECORDS);
        assert_eq!(none.records.capacity(), 0);
    }

    #[test]
    fn a_written_file_reads_back_with_its_names_and_drops() {
        let dir = std::env::temp_dir().join(format!("pcag-spans-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut spans = FrameSpans::new(&["plan"], 2);
        spans.record(0, 4, 9, 1_000, 3_500);
        spans.record(0, 4, 11, u64::MAX - 1, u64::MAX);
        spans.record(0, 4, 13, 5, 6);
        let path = spans.write(&dir, "planner", "-restart1").unwrap().unwrap();
        assert!(path.ends_with("planner.spans-restart1.csv"));
        let (read, dropped) = read_spans(&path).unwrap();
        assert_eq!(dropped, 1);
        assert_eq!(
            read,
            vec![
                ReadSpan {
                    name: "planner.plan".into(),
                    episode: 4,
                    frame: 9,
                    start_ns: 1_000,
                    end_ns: 3_500
                },
                ReadSpan {
                    name: "planner.plan".into(),
                    episode: 4,
                    frame: 11,
                    start_ns: u64::MAX - 1,
                    end_ns: u64::MAX
                }
            ]
        );
        // Nothing recorded: no file.
        let empty = FrameSpans::new(&["plan"], 2);
        assert_eq!(empty.write(&dir, "grasper", "").unwrap(), None);
        // A damaged line is an error that names the file and the line.
        std::fs::write(
            &path,
            "# dropped 0\nspan,episode,frame,start_ns,end_ns\nplanner.plan,4,x,1,2\n",
        )
        .unwrap();
        let e = read_spans(&path).unwrap_err();
        assert!(e.contains("planner.spans-restart1.csv:3"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

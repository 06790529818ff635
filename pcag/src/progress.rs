//! Progress a person can read while episodes run.
//!
//! On a terminal ([`ProgressMode::Live`]): one live line for the running episode (seed, world
//! time, views, best grasp probability) under a bar with the ETA over all seeds; each finished
//! episode leaves one line above them. Elsewhere (CI, pipes; [`ProgressMode::Plain`]): a few
//! plain lines, one per finished episode. [`ProgressMode::Views`] adds a line per new view, for
//! scripts and tests that follow an episode as it runs.

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::time::Duration;

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProgressMode {
    /// Live lines and a bar (a terminal).
    Live,
    /// One line per finished episode.
    Plain,
    /// One line per new view and per finished episode.
    Views,
    /// Nothing but errors.
    Quiet,
}

impl ProgressMode {
    /// [`ProgressMode::Live`] when stdout is a terminal, else [`ProgressMode::Plain`].
    pub fn detect() -> Self {
        if std::io::stdout().is_terminal() {
            ProgressMode::Live
        } else {
            ProgressMode::Plain
        }
    }
}

/// The bars of a live display.
struct Live {
    multi: MultiProgress,
    overall: Option<ProgressBar>,
    episode: ProgressBar,
}

/// The progress display of one run.
pub struct Progress {
    mode: ProgressMode,
    live: Option<Live>,
    last_views: Option<(u64, u32)>,
}

impl Progress {
    /// A display for `episodes` episodes.
    pub fn new(mode: ProgressMode, episodes: usize) -> Self {
        let live = (mode == ProgressMode::Live).then(|| {
            let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stdout());
            let overall = (episodes > 1).then(|| {
                let bar = multi.add(ProgressBar::new(episodes as u64));
                bar.set_style(
                    ProgressStyle::with_template(
                        "{bar:30.cyan/blue} {pos}/{len} episodes  {elapsed_precise} elapsed, ETA {eta}",
                    )
                    .expect("a valid template"),
                );
                bar
            });
            let episode = multi.add(ProgressBar::new_spinner());
            episode.set_style(
                ProgressStyle::with_template("{spinner} {msg}").expect("a valid template"),
            );
            episode.enable_steady_tick(Duration::from_millis(200));
            Live {
                multi,
                overall,
                episode,
            }
        });
        Self {
            mode,
            live,
            last_views: None,
        }
    }

    /// True when nothing but errors is shown.
    pub fn quiet(&self) -> bool {
        self.mode == ProgressMode::Quiet
    }

    /// A line of information (above the live lines on a terminal).
    pub fn say(&self, text: &str) {
        match (&self.live, self.mode) {
            (_, ProgressMode::Quiet) => {}
            (Some(l), _) => {
                let _ = l.multi.println(text);
            }
            (None, _) => println!("{text}"),
        }
    }

    /// A warning on stderr (shown even when quiet), without tearing the live lines.
    pub fn warn(&self, text: &str) {
        match &self.live {
            Some(l) => l.multi.suspend(|| eprintln!("{text}")),
            None => eprintln!("{text}"),
        }
    }

    /// An episode of `seed` started.
    pub fn episode_started(&mut self, seed: u64) {
        self.last_views = None;
        if let Some(l) = &self.live {
            l.episode.set_message(format!("seed {seed}  starting"));
        }
    }

    /// The newest view plan of the running episode: its world time, views, and the best grasp
    /// probability seen so far.
    pub fn view(&mut self, seed: u64, world_time_s: f64, views: u32, best_p: f64) {
        let line = format!(
            "seed {seed}  t={world_time_s:6.2} s  views={views:3}  best grasp p={best_p:.3}"
        );
        match self.mode {
            ProgressMode::Live => {
                if let Some(l) = &self.live {
                    l.episode.set_message(line);
                }
            }
            ProgressMode::Views if self.last_views != Some((seed, views)) => {
                self.last_views = Some((seed, views));
                println!("  {line}");
            }
            _ => {}
        }
    }

    /// An episode ended; `line` says how.
    pub fn episode_finished(&mut self, line: &str) {
        self.say(line);
        if let Some(bar) = self.live.as_ref().and_then(|l| l.overall.as_ref()) {
            bar.inc(1);
        }
    }

    /// Removes the live lines (before the final table).
    pub fn finish(&mut self) {
        if let Some(l) = self.live.take() {
            l.episode.finish_and_clear();
            if let Some(bar) = l.overall {
                bar.finish_and_clear();
            }
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.finish();
    }
}

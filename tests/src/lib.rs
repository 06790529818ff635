//! Helpers for the multi-process tests: building and finding the `pcag` binary, running the
//! launcher with a private iceoryx2 prefix and a temporary run folder, and cleaning up shared
//! memory even when a test fails; [`fixtures`] builds fused maps for benchmarks.

pub mod fixtures;

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The `pcag` binary of this build profile, built on first use (`cargo build -p pcag`), so the
/// tests run the same code the workspace tests compile.
pub fn pcag_binary() -> &'static Path {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let exe = std::env::current_exe().expect("test executable path");
        // target/<profile>/deps/<test> → target/<profile>
        let profile_dir = exe
            .parent()
            .and_then(Path::parent)
            .expect("target/<profile>")
            .to_path_buf();
        let target_dir = profile_dir.parent().expect("target dir").to_path_buf();
        let profile = profile_dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("debug")
            .to_string();
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args([
            "build",
            "--quiet",
            "-p",
            "pcag",
            "--bin",
            "pcag",
            "--target-dir",
        ])
        .arg(&target_dir);
        if profile == "release" {
            cmd.arg("--release");
        }
        let status = cmd
            .status()
            .expect("running cargo build for the pcag binary");
        assert!(status.success(), "cargo build -p pcag failed");
        let bin = profile_dir.join("pcag");
        assert!(bin.exists(), "{} missing after the build", bin.display());
        bin
    })
}

/// A unique iceoryx2 prefix for one test.
pub fn unique_prefix(tag: &str) -> String {
    static COUNTER: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    format!("pt{}{}{}_", std::process::id(), tag, n)
}

/// A running `pcag demo` or `pcag episodes`, with its own prefix and run folder. Dropping it
/// kills the launcher (the stages follow it through their parent-death signal) and removes the
/// prefix's shared-memory resources.
pub struct Launch {
    child: Option<Child>,
    lines: Receiver<String>,
    /// Every stdout line read so far.
    pub stdout: Vec<String>,
    /// The run folder.
    pub out: tempfile::TempDir,
    /// The iceoryx2 prefix.
    pub prefix: String,
}

impl Launch {
    /// Starts `pcag <args…> --config <config> --out <tmp> --ipc-prefix <unique>`.
    pub fn start(args: &[&str], config_toml: &str) -> Launch {
        let out = tempfile::tempdir().expect("temporary run folder");
        let config = out.path().join("test-config.toml");
        std::fs::write(&config, config_toml).expect("writing the test configuration");
        let prefix = unique_prefix(args.first().copied().unwrap_or("x"));
        let mut child = Command::new(pcag_binary())
            .args(args)
            .arg("--config")
            .arg(&config)
            .arg("--out")
            .arg(out.path())
            .arg("--ipc-prefix")
            .arg(&prefix)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("starting pcag");
        let stdout = child.stdout.take().expect("piped stdout");
        let (tx, rx) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Launch {
            child: Some(child),
            lines: rx,
            stdout: Vec::new(),
            out,
            prefix,
        }
    }

    /// Reads stdout until a line satisfies `pred` or `timeout` passes; returns the line.
    pub fn wait_for_line(
        &mut self,
        timeout: Duration,
        pred: impl Fn(&str) -> bool,
    ) -> Option<String> {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.stdout.push(line.clone());
                    if pred(&line) {
                        return Some(line);
                    }
                }
                Err(RecvTimeoutError::Timeout) | Err(RecvTimeoutError::Disconnected) => {
                    return None
                }
            }
        }
    }

    /// Waits for the launcher to exit (killing it after `timeout`) and returns its status.
    pub fn finish(&mut self, timeout: Duration) -> ExitStatus {
        let child = self.child.as_mut().expect("launcher running");
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = child.try_wait().expect("waiting for pcag") {
                while let Ok(line) = self.lines.recv_timeout(Duration::from_millis(200)) {
                    self.stdout.push(line);
                }
                self.child = None;
                return status;
            }
            if Instant::now() > deadline {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "pcag did not finish within {timeout:?}; output so far:\n{}",
                    self.stdout.join("\n")
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Reads a JSON file of the run folder.
    pub fn json(&self, name: &str) -> Value {
        read_json(&self.out.path().join(name))
    }

    /// The process id of a stage, from the run folder's processes.json.
    pub fn stage_pid(&self, stage: &str) -> i32 {
        self.json("processes.json")[stage]
            .as_i64()
            .unwrap_or_else(|| panic!("no pid for {stage}")) as i32
    }
}

impl Drop for Launch {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
            // The stages end through their parent-death signal; give them a moment.
            std::thread::sleep(Duration::from_millis(300));
        }
        let _ = runtime::ipc::finish_domain(&self.prefix);
    }
}

/// A JSON file, parsed; panics with the path when it cannot be read or parsed.
pub fn read_json(path: &Path) -> Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The configuration that puts the Panda between the controller and the world.
pub const ARM: &str = "[robot]\nmodel = \"panda\"\n";

/// A small configuration for fast episodes: few views, no grasping.
///
/// Exploration only: a 1 cm opening leaves the grasper no pair, so these episodes end at
/// `max_views` and test the pipeline's plumbing, not grasping.
pub fn small_config(max_views: u32, extra: &str) -> String {
    format!("[controller]\nmax_views = {max_views}\n[grasper]\nmax_opening_m = 0.01\n{extra}")
}

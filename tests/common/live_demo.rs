//! `circum demo --live` as a child process for the live view's tests: started (optionally
//! under a descriptor limit), its live view's address read from its header, its stdout lines
//! kept, and the counts of its `live view: published ...` line parsed.

use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How long a demo may take to print its live view's address, and a client to see topics.
pub const WITHIN: Duration = Duration::from_secs(20);

/// A running demo and its stdout lines.
pub struct Demo {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Demo {
    pub fn start(out: &Path, extra: &[&str]) -> Demo {
        let mut command = Command::new(env!("CARGO_BIN_EXE_circum"));
        command.arg("demo").arg("--out").arg(out);
        Demo::spawn(command, extra)
    }

    /// [`Demo::start`] under `ulimit -n descriptors`.
    pub fn start_limited(out: &Path, descriptors: u32, extra: &[&str]) -> Demo {
        let mut command = Command::new("sh");
        command
            .arg("-c")
            .arg(format!("ulimit -n {descriptors} && exec \"$0\" \"$@\""))
            .arg(env!("CARGO_BIN_EXE_circum"))
            .arg("demo")
            .arg("--out")
            .arg(out);
        Demo::spawn(command, extra)
    }

    fn spawn(mut command: Command, extra: &[&str]) -> Demo {
        let mut child = command
            .args(["--live", "127.0.0.1:0", "--time-scale", "40"])
            .args(extra)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start circum demo");
        let stdout = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Demo {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// The live view's address from the demo's header.
    pub fn live_address(&mut self) -> SocketAddr {
        let deadline = Instant::now() + WITHIN;
        while Instant::now() < deadline {
            if let Ok(line) = self.lines.recv_timeout(Duration::from_millis(100)) {
                self.seen.push(line.clone());
                if let Some(a) = line.trim().strip_prefix("live view ws://") {
                    return a.parse().unwrap();
                }
            }
        }
        panic!("no live view address in {:#?}", self.seen);
    }

    /// Waits for the exit (at most 90 s) and returns every stdout line.
    pub fn finish(mut self) -> Vec<String> {
        let deadline = Instant::now() + Duration::from_secs(90);
        loop {
            match self.lines.recv_timeout(Duration::from_millis(100)) {
                Ok(line) => self.seen.push(line),
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Err(mpsc::RecvTimeoutError::Timeout) if Instant::now() > deadline => {
                    let _ = self.child.kill();
                    panic!("the demo did not finish: {:#?}", self.seen);
                }
                Err(_) => {}
            }
        }
        let status = self.child.wait().unwrap();
        assert!(status.success(), "demo failed: {:#?}", self.seen);
        self.seen
    }
}

pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

/// The numbers of the demo's `live view: published ... (connected N, ...) slow-client episodes E`.
pub struct LiveLine {
    pub connected: u64,
    pub slow_episodes: u64,
    /// `refused R`, printed only when not 0.
    pub refused: Option<u64>,
}

pub fn live_counts(lines: &[String]) -> LiveLine {
    let line = lines
        .iter()
        .find_map(|l| l.strip_prefix("live view: published "))
        .unwrap_or_else(|| panic!("no live view counts in {lines:#?}"));
    let after = |key: &str| -> u64 {
        let (_, rest) = line
            .split_once(key)
            .unwrap_or_else(|| panic!("{key} in {line}"));
        let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
        digits.parse().unwrap_or_else(|_| panic!("{key} in {line}"))
    };
    LiveLine {
        connected: after("(connected "),
        slow_episodes: after("slow-client episodes "),
        refused: line.contains("refused ").then(|| after("refused ")),
    }
}

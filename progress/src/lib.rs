//! Progress on long work, where people read it.
//!
//! On a terminal a [`Progress`] draws an indicatif bar. Anywhere else (a SLURM or Kubernetes
//! log, CI, `| tee`) indicatif hides itself, and a five-minute run would print nothing until its
//! summary; there a [`Progress`] writes one plain line every few seconds instead:
//!
//! ```text
//! collisiongen [process 1 of 2] step 2: 120/480 scenarios (25.0 %), 4.1/s, ETA 1m28s, elapsed 29s · 30 kept
//! ```
//!
//! The mode comes from `COLLISIONGEN_PROGRESS` ([`Mode`]), the line interval from
//! `COLLISIONGEN_PROGRESS_SECONDS` (default 5). A `Progress` is shared between threads: the
//! counters behind a mutex are touched a few times a second, never per trajectory.

use std::io::Write;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};

/// How progress is shown.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// A redrawn bar (only where stderr is a terminal).
    Bar,
    /// A plain line every interval, on stderr.
    Lines,
    /// Nothing.
    Off,
}

impl Mode {
    /// `COLLISIONGEN_PROGRESS`: `auto` (the default: a bar on a terminal, lines elsewhere), `bar`,
    /// `lines` or `off`. An unknown value is reported once and read as `auto`.
    pub fn from_env() -> Mode {
        let auto = || if std::io::IsTerminal::is_terminal(&std::io::stderr()) { Mode::Bar } else { Mode::Lines };
        match std::env::var("COLLISIONGEN_PROGRESS").as_deref() {
            Err(_) | Ok("" | "auto") => auto(),
            Ok("bar") => Mode::Bar,
            Ok("lines") => Mode::Lines,
            Ok("off") => Mode::Off,
            Ok(other) => {
                eprintln!("COLLISIONGEN_PROGRESS = {other:?} is not one of auto, bar, lines, off; using auto");
                auto()
            }
        }
    }
}

/// The interval between plain lines: `COLLISIONGEN_PROGRESS_SECONDS`, default 5 s.
pub fn interval_from_env() -> Duration {
    std::env::var("COLLISIONGEN_PROGRESS_SECONDS")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s > 0.0)
        .map_or(Duration::from_secs(5), Duration::from_secs_f64)
}

struct Stage {
    name: String,
    unit: String,
    total: u64,
    done: u64,
    /// Where the stage started counting (a resumed training starts past 0); the rate is
    /// measured from here.
    first: u64,
    note: String,
    started: Instant,
    last_line: Option<Instant>,
}

/// Progress of one program (or one process of a multi-process run); see the crate doc.
pub struct Progress {
    mode: Mode,
    /// `collisiongen` or `collisiongen [process 1 of 2]`.
    who: String,
    interval: Duration,
    started: Instant,
    stage: Mutex<Option<Stage>>,
    bar: ProgressBar,
    lines: Mutex<Box<dyn Write + Send>>,
}

impl Progress {
    /// Progress of `program`, in the mode and interval the environment asks for. `process` is
    /// `(index, count)` in a multi-process run; its lines then name the process (0-based, as
    /// `--process` counts).
    pub fn new(program: &str, process: Option<(usize, usize)>) -> Self {
        Self::with(Mode::from_env(), program, process, interval_from_env(), Box::new(std::io::stderr()))
    }

    /// Progress in `mode`, writing lines to `lines` (tests give a buffer).
    pub fn with(
        mode: Mode,
        program: &str,
        process: Option<(usize, usize)>,
        interval: Duration,
        lines: Box<dyn Write + Send>,
    ) -> Self {
        let who = who(program, process);
        let bar = if mode == Mode::Bar { ProgressBar::new(0) } else { ProgressBar::hidden() };
        bar.set_style(
            ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {prefix} {bar:30} {pos}/{len} (eta {eta}) {msg}",
            )
            .expect("a valid template"),
        );
        Self { mode, who, interval, started: Instant::now(), stage: Mutex::new(None), bar, lines: Mutex::new(lines) }
    }

    /// A progress of `program` (single process) with stage `name` started, or one that shows
    /// nothing when not `enabled`.
    pub fn started(program: &str, enabled: bool, name: &str, total: u64, unit: &str) -> Self {
        let shown = if enabled { Self::new(program, None) } else { Self::off() };
        shown.stage(name, total, unit);
        shown
    }

    /// A progress that shows nothing.
    pub fn off() -> Self {
        Self::with(Mode::Off, "", None, Duration::MAX, Box::new(std::io::sink()))
    }

    /// Starts stage `name` of `total` `unit`s (0 while unknown); in lines mode it is announced
    /// at once.
    pub fn stage(&self, name: &str, total: u64, unit: &str) {
        self.stage_from(name, 0, total, unit);
    }

    /// Starts a stage at `done` of `total` (resumed work); the rate counts from `done`.
    pub fn stage_from(&self, name: &str, done: u64, total: u64, unit: &str) {
        let mut stage = self.stage.lock().expect("progress lock");
        *stage = Some(Stage {
            name: name.to_string(),
            unit: unit.to_string(),
            total,
            done,
            first: done,
            note: String::new(),
            started: Instant::now(),
            last_line: None,
        });
        self.bar.set_prefix(name.to_string());
        self.bar.set_length(total);
        self.bar.set_position(done);
        self.bar.set_message(String::new());
        self.bar.reset_eta();
        self.emit(stage.as_mut().expect("just set"), true);
    }

    /// Sets the total of the current stage.
    pub fn set_total(&self, total: u64) {
        self.update(|s| s.total = total);
        self.bar.set_length(total);
    }

    /// Sets how much of the current stage is done.
    pub fn set(&self, done: u64) {
        self.update(|s| s.done = done);
        self.bar.set_position(done);
    }

    /// Adds `n` to what is done.
    pub fn inc(&self, n: u64) {
        self.update(|s| s.done += n);
        self.bar.inc(n);
    }

    /// A short note after the counts (`30 kept`, `loss 0.41`).
    pub fn note(&self, note: impl Into<String>) {
        let note = note.into();
        self.bar.set_message(note.clone());
        self.update(|s| s.note = note);
    }

    /// Writes a line if the interval has passed (for callers that poll).
    pub fn tick(&self) {
        self.update(|_| {});
    }

    /// Ends the current stage: the bar is cleared, a last line says what was done and how fast.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
        let Some(stage) = self.stage.lock().expect("progress lock").take() else { return };
        if self.mode == Mode::Lines {
            let seconds = stage.started.elapsed().as_secs_f64();
            if stage.done == 0 && stage.total == 0 {
                self.write_line(&format!("{} {}: done in {}", self.who, stage.name, duration(seconds)));
                return;
            }
            let line = format!(
                "{} {}: done, {} {} in {}{}{}",
                self.who,
                stage.name,
                stage.done,
                stage.unit,
                duration(seconds),
                rate(stage.done - stage.first.min(stage.done), seconds).map(|r| format!(", {r}")).unwrap_or_default(),
                if stage.note.is_empty() { String::new() } else { format!(" · {}", stage.note) },
            );
            self.write_line(&line);
        }
    }

    fn update(&self, change: impl FnOnce(&mut Stage)) {
        let mut stage = self.stage.lock().expect("progress lock");
        if let Some(stage) = stage.as_mut() {
            change(stage);
            self.emit(stage, false);
        }
    }

    fn emit(&self, stage: &mut Stage, now: bool) {
        if self.mode != Mode::Lines {
            return;
        }
        let due = stage.last_line.is_none_or(|last| last.elapsed() >= self.interval);
        if !(now || due) {
            return;
        }
        stage.last_line = Some(Instant::now());
        let line = self.line(stage);
        self.write_line(&line);
    }

    fn line(&self, stage: &Stage) -> String {
        let seconds = stage.started.elapsed().as_secs_f64();
        if stage.unit.is_empty() && stage.done == 0 && stage.total == 0 {
            return format!(
                "{} {}: started, elapsed {}",
                self.who,
                stage.name,
                duration(self.started.elapsed().as_secs_f64())
            );
        }
        let mut line = format!("{} {}: {}", self.who, stage.name, stage.done);
        if stage.total > 0 {
            let percent = 100.0 * stage.done as f64 / stage.total as f64;
            line += &format!("/{} {} ({percent:.1} %)", stage.total, stage.unit);
        } else {
            line += &format!(" {}", stage.unit);
        }
        let progressed = stage.done.saturating_sub(stage.first);
        if let Some(rate) = rate(progressed, seconds) {
            line += &format!(", {rate}");
            if stage.total > stage.done && progressed > 0 {
                let eta = (stage.total - stage.done) as f64 * seconds / progressed as f64;
                line += &format!(", ETA {}", duration(eta));
            }
        }
        line += &format!(", elapsed {}", duration(self.started.elapsed().as_secs_f64()));
        if !stage.note.is_empty() {
            line += &format!(" · {}", stage.note);
        }
        line
    }

    fn write_line(&self, line: &str) {
        let mut lines = self.lines.lock().expect("progress lock");
        // Progress is advisory: a closed log must not stop the work.
        let _ = writeln!(lines, "{line}");
        let _ = lines.flush();
    }
}

/// How a program names itself in lines: `collisiongen run`, or `collisiongen run [process 1 of
/// 2]` for process 1 (0-based, as `--process` counts) of a multi-process run.
pub fn who(program: &str, process: Option<(usize, usize)>) -> String {
    match process {
        Some((index, count)) if count > 1 => format!("{program} [process {index} of {count}]"),
        _ => program.to_string(),
    }
}

/// `12.3/s`, or none before a measurable time has passed.
fn rate(done: u64, seconds: f64) -> Option<String> {
    (seconds >= 0.5 && done > 0).then(|| {
        let per_second = done as f64 / seconds;
        if per_second >= 100.0 { format!("{per_second:.0}/s") } else { format!("{per_second:.1}/s") }
    })
}

/// `42s`, `3m05s`, `1h02m`.
pub fn duration(seconds: f64) -> String {
    let whole = seconds.max(0.0).round() as u64;
    match whole {
        0..60 => format!("{whole}s"),
        60..3600 => format!("{}m{:02}s", whole / 60, whole % 60),
        _ => format!("{}h{:02}m", whole / 3600, (whole % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// A line sink the test can read back.
    #[derive(Clone, Default)]
    struct Buffer(Arc<Mutex<Vec<u8>>>);

    impl Write for Buffer {
        fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(bytes);
            Ok(bytes.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    impl Buffer {
        fn text(&self) -> String {
            String::from_utf8(self.0.lock().unwrap().clone()).unwrap()
        }
    }

    #[test]
    fn lines_name_the_process_stage_counts_and_note() {
        let buffer = Buffer::default();
        let progress =
            Progress::with(Mode::Lines, "collisiongen", Some((1, 2)), Duration::ZERO, Box::new(buffer.clone()));
        progress.stage("step 2", 480, "scenarios");
        progress.set(120);
        progress.note("30 kept");
        progress.finish();
        let text = buffer.text();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with("collisiongen [process 1 of 2] step 2: 0/480 scenarios (0.0 %)"), "{text}");
        assert!(lines.iter().any(|l| l.contains("120/480 scenarios (25.0 %)") && l.ends_with("· 30 kept")), "{text}");
        assert!(lines.last().unwrap().contains("step 2: done, 120 scenarios in"), "{text}");
    }

    #[test]
    fn lines_wait_for_the_interval() {
        let buffer = Buffer::default();
        let progress =
            Progress::with(Mode::Lines, "safefusion", None, Duration::from_secs(3600), Box::new(buffer.clone()));
        progress.stage("training", 100, "steps");
        for _ in 0..100 {
            progress.inc(1);
        }
        assert_eq!(buffer.text().lines().count(), 1, "only the announcement: {}", buffer.text());
        assert!(buffer.text().starts_with("safefusion training: 0/100 steps"));
    }

    #[test]
    fn bars_and_off_write_no_lines() {
        for mode in [Mode::Bar, Mode::Off] {
            let buffer = Buffer::default();
            let progress = Progress::with(mode, "x", None, Duration::ZERO, Box::new(buffer.clone()));
            progress.stage("s", 2, "items");
            progress.inc(2);
            progress.finish();
            assert_eq!(buffer.text(), "", "{mode:?}");
        }
    }

    #[test]
    fn durations_read_as_people_write_them() {
        assert_eq!(duration(0.2), "0s");
        assert_eq!(duration(42.0), "42s");
        assert_eq!(duration(185.0), "3m05s");
        assert_eq!(duration(3720.0), "1h02m");
    }
}

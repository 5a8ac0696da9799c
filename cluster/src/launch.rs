//! Launching the processes of a run on this machine and watching them: one display, one
//! summary, one exit status.

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How long the other processes get to stop on their own after one fails, before they are killed.
pub const GRACE: Duration = Duration::from_secs(5);

/// How a local multi-process run ended.
#[derive(Debug)]
pub struct Outcome {
    /// Exit status of each process, in process order.
    pub statuses: Vec<ExitStatus>,
    /// The first process that failed, if any.
    pub first_failure: Option<usize>,
    pub wall: Duration,
}

impl Outcome {
    pub fn success(&self) -> bool {
        self.first_failure.is_none()
    }
}

/// Forwards a child's output line by line, dropping timely's connection chatter.
fn forward(stream: impl std::io::Read + Send + 'static, prefix: String, to_stderr: bool) {
    std::thread::spawn(move || {
        for line in BufReader::new(stream).lines().map_while(Result::ok) {
            if line.starts_with("awaiting connections") {
                continue;
            }
            if to_stderr {
                eprintln!("{prefix}{line}");
            } else {
                println!("{prefix}{line}");
            }
        }
    });
}

/// Starts `program` once per argument list (process i gets `args[i]`), forwards process 0's
/// output as is and the others' prefixed with `[process i]`, and waits. When one process
/// fails, the others get [`GRACE`] to stop by themselves (a lost peer stops a timely process),
/// then are killed; no process is left behind.
pub fn run_local(
    program: &std::path::Path,
    args: &[Vec<String>],
    env: &[(String, String)],
) -> std::io::Result<Outcome> {
    let started = Instant::now();
    let mut children: Vec<Child> = Vec::with_capacity(args.len());
    for (i, arguments) in args.iter().enumerate() {
        let mut command = Command::new(program);
        command.args(arguments).stdout(Stdio::piped()).stderr(Stdio::piped());
        command.envs(env.iter().map(|(k, v)| (k.as_str(), v.as_str())));
        if i > 0 {
            // One progress display: process 0's.
            command.env("COLLISIONGEN_PROGRESS", "off");
        }
        let mut child = command.spawn()?;
        let prefix = if i == 0 { String::new() } else { format!("[process {i}] ") };
        forward(child.stdout.take().expect("piped"), prefix.clone(), false);
        forward(child.stderr.take().expect("piped"), prefix, true);
        children.push(child);
    }
    let mut statuses: Vec<Option<ExitStatus>> = vec![None; children.len()];
    let mut first_failure = None;
    let mut failed_at: Option<Instant> = None;
    // Processes this launcher killed after the grace: never the cause of the failure.
    let mut killed_here = vec![false; children.len()];
    let total = children.len();
    while statuses.iter().any(Option::is_none) {
        for (i, child) in children.iter_mut().enumerate() {
            if statuses[i].is_none()
                && let Some(status) = child.try_wait()?
            {
                statuses[i] = Some(status);
                if !status.success() && first_failure.is_none() {
                    eprintln!("process {i} of {total} stopped ({status}); stopping the others");
                    first_failure = Some(i);
                    failed_at = Some(Instant::now());
                }
            }
        }
        if let Some(at) = failed_at
            && at.elapsed() > GRACE
        {
            for (i, child) in children.iter_mut().enumerate() {
                if statuses[i].is_none() {
                    let _ = child.kill();
                    statuses[i] = Some(child.wait()?);
                    killed_here[i] = true;
                }
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let statuses: Vec<ExitStatus> = statuses.into_iter().map(|s| s.expect("every process ended")).collect();
    // A process killed by a signal from outside is the cause; the others stopped because they
    // lost it (one may have exited before this loop saw the killed one).
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        if let Some(killed) = statuses.iter().zip(&killed_here).position(|(s, &here)| s.signal().is_some() && !here) {
            first_failure = Some(killed);
        }
    }
    Ok(Outcome { statuses, first_failure, wall: started.elapsed() })
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    /// The process killed from outside is named, not the one this launcher killed after the
    /// grace because it never noticed (as a process still preparing its inputs does not).
    #[test]
    fn the_process_killed_from_outside_is_the_cause_not_the_one_killed_after_the_grace() {
        let shell = std::path::Path::new("/bin/sh");
        let args = vec![
            vec!["-c".to_string(), "sleep 60".to_string()],
            vec!["-c".to_string(), "sleep 0.2; kill -9 $$".to_string()],
        ];
        let outcome = run_local(shell, &args, &[]).unwrap();
        assert_eq!(outcome.first_failure, Some(1));
        assert!(outcome.wall < Duration::from_secs(30), "process 0 was killed after the grace");
    }
}

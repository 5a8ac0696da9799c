//! A run stopped by a signal says so. `scancel`, `kubectl delete`, `kill` and Ctrl-C send
//! SIGTERM or SIGINT; without a handler the process vanishes mid-line and a scheduler's log
//! ends with no word of what happened. With it, each process writes one line naming itself, the
//! signal and what to do, then exits with status 128 + the signal as a shell would report it.
//! Committed parts are atomic, so nothing half-written is left: a re-run resumes.

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// How long a process that lost a peer waits for a signal of its own before it reports the lost
/// peer: SLURM and Kubernetes signal a job's tasks one after another, milliseconds apart.
pub const PEER_SIGNAL_GRACE: Duration = Duration::from_secs(3);

static PEER_LOST: AtomicBool = AtomicBool::new(false);

/// Whether a thread of this process has already seen a peer of the run go away.
pub fn peer_lost() -> bool {
    PEER_LOST.load(Ordering::SeqCst)
}

/// Records that a peer went away; true for the first caller only, which reports it.
pub fn mark_peer_lost() -> bool {
    !PEER_LOST.swap(true, Ordering::SeqCst)
}

/// The line for each handled signal, formatted before any signal can arrive: a handler may
/// only call async-signal-safe functions (`write`, `_exit`), so it formats nothing itself.
static LINES: OnceLock<[(libc::c_int, Vec<u8>); 3]> = OnceLock::new();

/// Installs the handlers for SIGTERM, SIGINT and SIGHUP; `who` names the process in the line
/// (`collisiongen run [process 1 of 2]`).
pub fn report_termination(who: &str) {
    let line = |name: &str| {
        format!(
            "{who}: stopped by {name}; the parts committed so far are kept, run the same command again to \
             resume\n"
        )
        .into_bytes()
    };
    let lines = [
        (libc::SIGTERM, line("SIGTERM (scancel, kubectl delete or kill)")),
        (libc::SIGINT, line("SIGINT (Ctrl-C)")),
        (libc::SIGHUP, line("SIGHUP (the terminal closed)")),
    ];
    if LINES.set(lines).is_err() {
        return;
    }
    for (signal, _) in LINES.get().expect("just set") {
        // SAFETY: `on_signal` only reads the already initialised static and calls `write` and
        // `_exit`, both async-signal-safe.
        unsafe {
            libc::signal(*signal, on_signal as *const () as libc::sighandler_t);
        }
    }
}

extern "C" fn on_signal(signal: libc::c_int) {
    if let Some(lines) = LINES.get()
        && let Some((_, line)) = lines.iter().find(|(s, _)| *s == signal)
    {
        // SAFETY: writing a static buffer to stderr; a short or failed write changes nothing.
        unsafe {
            libc::write(2, line.as_ptr().cast(), line.len());
        }
    }
    // SAFETY: `_exit` ends the process at once without running destructors or atexit hooks.
    unsafe { libc::_exit(128 + signal) }
}

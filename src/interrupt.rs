//! Ctrl-C and SIGTERM: the first one asks the run to stop — the runner ends the app at the
//! next frame, and dropping it leaves the robot stopped, the pump off and (if configured) the
//! robot disabled; a second one ends the process at once.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// True once a stop was asked for.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// Asks the run to stop, as the signal handler does (for tests and embedders).
pub fn request() {
    REQUESTED.store(true, Ordering::Relaxed);
}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
extern "C" fn on_signal(signal: libc::c_int) {
    REQUESTED.store(true, Ordering::Relaxed);
    // SAFETY: `signal` is async-signal-safe; restoring the default makes a second Ctrl-C end
    // the process.
    unsafe {
        libc::signal(signal, libc::SIG_DFL);
    }
}

/// Installs the handler for SIGINT and SIGTERM.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn install() {
    let handler = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
    // SAFETY: the handler only stores to an atomic and calls `signal`, both async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, handler);
        libc::signal(libc::SIGTERM, handler);
    }
}

/// Elsewhere signals keep their default action (the process ends at once).
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn install() {}

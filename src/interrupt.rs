//! Ctrl-C and SIGTERM. The first asks the run to stop: the runner ends the app at the next
//! frame, and the robot's exit sequence leaves it stopped, the pump off and (if configured)
//! disabled. While a robot is connected a second one does not cut that short — it says what is
//! still to be done; a third aborts, saying what may be left unsafe. Without a robot the second
//! ends the process at once.

use std::sync::atomic::{AtomicUsize, Ordering};

static SIGNALS: AtomicUsize = AtomicUsize::new(0);

/// Exit status of a process aborted by a signal (128 + SIGINT).
const ABORTED: i32 = 130;

/// True once a stop was asked for.
pub fn requested() -> bool {
    SIGNALS.load(Ordering::Relaxed) > 0
}

/// Asks the run to stop, as the first signal does (for tests and embedders).
pub fn request() {
    let _ = SIGNALS.compare_exchange(0, 1, Ordering::Relaxed, Ordering::Relaxed);
}

/// What the n-th signal (from 1) does, given whether a robot is connected and what of its
/// exit sequence is left: the words to print, and whether to end the process now.
pub fn on_signal(n: usize, robot: bool, exit_left: Option<&str>) -> (String, bool) {
    let left = exit_left.unwrap_or("the run is ending; the exit sequence has not started");
    match n {
        1 if robot => (
            "stopping: the arm is stopped, the pump outputs switched off and the robot disabled before exiting".into(),
            false,
        ),
        1 => ("stopping at the next frame".into(), false),
        2 if robot => (
            format!(
                "still making the robot safe ({left}); press Ctrl-C once more to abort, which may leave it enabled and a pump output on"
            ),
            false,
        ),
        _ if robot => (
            format!(
                "aborted while making the robot safe ({left}): it may still be enabled and a pump output on; check with `tacpalm doctor` and the pendant"
            ),
            true,
        ),
        _ => ("aborted".into(), true),
    }
}

/// Installs the handler for SIGINT and SIGTERM (a thread that waits for them).
#[cfg(unix)]
pub fn install() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let mut signals = match signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) {
        Ok(s) => s,
        Err(e) => {
            tracing::warn!("cannot catch Ctrl-C ({e}): it will end the process at once");
            return;
        }
    };
    std::thread::spawn(move || {
        for _ in signals.forever() {
            let n = SIGNALS.fetch_add(1, Ordering::Relaxed) + 1;
            let left = tacpalm_robot::exit_in_progress();
            let (words, abort) =
                on_signal(n, tacpalm_robot::robots_connected() > 0, left.as_deref());
            eprintln!("{words}");
            if abort {
                std::process::exit(ABORTED);
            }
        }
    });
}

/// Elsewhere signals keep their default action (the process ends at once).
#[cfg(not(unix))]
pub fn install() {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn with_a_robot_only_the_third_signal_aborts_and_it_says_what_is_left() {
        assert!(!on_signal(1, true, None).1);
        let (words, abort) = on_signal(2, true, Some("not yet confirmed: DisableRobot()"));
        assert!(!abort && words.contains("DisableRobot()"), "{words}");
        let (words, abort) = on_signal(3, true, Some("not yet confirmed: DisableRobot()"));
        assert!(abort && words.contains("may still be enabled"), "{words}");
        assert!(on_signal(2, false, None).1);
    }
}

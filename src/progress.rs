//! The text of `dfsim run`'s progress display and Ctrl-C messages: pure functions, so
//! that tests pin them and the binary only prints.

use std::path::Path;

/// Seconds between two log lines without a terminal.
const EVERY_S: f64 = 10.0;
/// Or a line at each such fraction of the runs, whichever comes first.
const EVERY_FRACTION: f64 = 0.05;

/// When the next plain log line is due.
#[derive(Debug, Clone)]
pub struct Throttle {
    todo: u64,
    last_s: f64,
    last_done: u64,
}

impl Throttle {
    /// A throttle for `todo` runs, started at 0 s.
    pub fn new(todo: u64) -> Self {
        Throttle {
            todo,
            last_s: 0.0,
            last_done: 0,
        }
    }

    /// Whether a line is due at `done` runs and `elapsed_s` seconds: 10 s or 5 % of
    /// the runs since the last line, or the last run; records it when it is.
    pub fn due(&mut self, done: u64, elapsed_s: f64) -> bool {
        let step = (EVERY_FRACTION * self.todo as f64).ceil().max(1.0) as u64;
        let due = done >= self.todo
            || elapsed_s - self.last_s >= EVERY_S
            || done >= self.last_done + step;
        if due && done > self.last_done {
            (self.last_s, self.last_done) = (elapsed_s, done);
            return true;
        }
        false
    }
}

/// `2 h 05 min`, `3 min 07 s`, `42 s`: a duration as people plan by.
pub fn duration_text(secs: f64) -> String {
    if !secs.is_finite() {
        return "unknown".into();
    }
    let s = secs.max(0.0).round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, s / 60 % 60),
    }
}

/// `512 runs/s`, or `2.3 runs/s` below 10.
pub fn rate_text(per_s: f64) -> String {
    if per_s < 10.0 {
        format!("{per_s:.1} runs/s")
    } else {
        format!("{per_s:.0} runs/s")
    }
}

/// A plain progress line: done/total, share, rate and ETA.
pub fn line(done: u64, todo: u64, elapsed_s: f64) -> String {
    let rate = done as f64 / elapsed_s.max(1e-9);
    let share = 100.0 * done as f64 / todo.max(1) as f64;
    let eta = if done == 0 {
        f64::NAN
    } else {
        todo.saturating_sub(done) as f64 / rate
    };
    format!(
        "dfsim: {done}/{todo} runs ({share:.1} %), {}, ETA {}",
        rate_text(rate),
        duration_text(eta)
    )
}

/// The command that finishes an interrupted run.
pub fn resume_command(campaign: Option<&Path>, out: &Path) -> String {
    match campaign {
        Some(c) => format!("dfsim run {} --out {} --resume", c.display(), out.display()),
        None => format!("dfsim run --out {} --resume", out.display()),
    }
}

/// What a Ctrl-C does: the first lets the runs in flight finish and commits them; the
/// second exits at once, keeping only committed parts.
pub fn interrupt_message(second: bool, resume: &str) -> String {
    if second {
        format!(
            "dfsim: second Ctrl-C, exiting now: committed parts are kept, the runs of the \
             open part are dropped and run again by\n  {resume}"
        )
    } else {
        "dfsim: Ctrl-C: finishing the runs in flight and committing them \
         (Ctrl-C again to exit at once)"
            .into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_is_due_every_ten_seconds_or_five_percent() {
        let mut t = Throttle::new(1000);
        assert!(!t.due(10, 1.0), "1 % after 1 s");
        assert!(t.due(50, 2.0), "5 % of 1000 runs");
        assert!(!t.due(60, 3.0));
        assert!(t.due(61, 12.0), "10 s after the last line");
        assert!(!t.due(61, 30.0), "no new run, no line");
        assert!(t.due(1000, 12.5), "the last run");
    }

    #[test]
    fn a_line_says_done_total_rate_and_eta() {
        // 3072 of 89760 runs in 6 s: 512 runs/s, 86688 left, 169.3 s.
        assert_eq!(
            line(3072, 89760, 6.0),
            "dfsim: 3072/89760 runs (3.4 %), 512 runs/s, ETA 2 min 49 s"
        );
        assert_eq!(
            line(0, 10, 1.0),
            "dfsim: 0/10 runs (0.0 %), 0.0 runs/s, ETA unknown"
        );
        assert_eq!(duration_text(7500.0), "2 h 05 min");
        assert_eq!(duration_text(42.4), "42 s");
    }

    #[test]
    fn the_second_ctrl_c_says_how_to_resume() {
        let cmd = resume_command(Some(Path::new("c.toml")), Path::new("out"));
        assert_eq!(cmd, "dfsim run c.toml --out out --resume");
        let kept = resume_command(None, Path::new("out"));
        assert_eq!(kept, "dfsim run --out out --resume");
        assert!(interrupt_message(true, &cmd).ends_with(&cmd));
        assert!(interrupt_message(false, &cmd).contains("Ctrl-C again"));
    }
}

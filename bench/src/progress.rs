//! Progress of a long run: a bar with an ETA on a terminal, and plain lines on stderr
//! (one per finished step, with elapsed time and ETA) when stderr is not a terminal
//! (CI, a redirected log), where indicatif would draw nothing at all.

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

pub struct Progress {
    bar: ProgressBar,
    plain: bool,
    start: Instant,
    total: u64,
    state: Mutex<(u64, String)>,
}

/// `1h02m03s`, `4m05s`, `12s`.
pub fn fmt_duration(d: Duration) -> String {
    let s = d.as_secs();
    match (s / 3600, (s / 60) % 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m{s:02}s"),
        (h, m, s) => format!("{h}h{m:02}m{s:02}s"),
    }
}

/// The time left if the remaining steps take as long on average as the finished ones.
pub fn eta(elapsed: Duration, done: u64, total: u64) -> Option<Duration> {
    (done > 0 && total >= done).then(|| elapsed.mul_f64((total - done) as f64 / done as f64))
}

impl Progress {
    /// `total` steps; a bar when stderr is a terminal, plain lines otherwise.
    pub fn new(total: u64) -> Progress {
        Progress::with_mode(total, !std::io::stderr().is_terminal())
    }

    pub fn with_mode(total: u64, plain: bool) -> Progress {
        let bar = if plain {
            ProgressBar::hidden()
        } else {
            let b = ProgressBar::new(total);
            b.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {pos}/{len} ETA {eta} {msg}",
                )
                .unwrap()
                .progress_chars("=> "),
            );
            b
        };
        Progress {
            bar,
            plain,
            start: Instant::now(),
            total,
            state: Mutex::new((0, String::new())),
        }
    }

    /// A line above the bar (or on its own).
    pub fn println(&self, line: impl AsRef<str>) {
        if self.plain {
            eprintln!("{}", line.as_ref());
        } else {
            self.bar.println(line.as_ref());
        }
    }

    /// What is running now.
    pub fn set_message(&self, msg: impl Into<String>) {
        let msg = msg.into();
        self.state.lock().unwrap().1 = msg.clone();
        self.bar.set_message(msg);
    }

    /// `n` more steps finished.
    pub fn inc(&self, n: u64) {
        self.bar.inc(n);
        let mut st = self.state.lock().unwrap();
        st.0 += n;
        if self.plain {
            let el = self.start.elapsed();
            let eta = eta(el, st.0, self.total).map_or("-".into(), fmt_duration);
            eprintln!(
                "[{}/{}] {} elapsed, ETA {}: {} done",
                st.0,
                self.total,
                fmt_duration(el),
                eta,
                st.1
            );
        }
    }

    pub fn elapsed(&self) -> Duration {
        self.start.elapsed()
    }

    pub fn finish_and_clear(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eta_scales_the_elapsed_time_by_the_steps_left() {
        let e = eta(Duration::from_secs(60), 3, 12).unwrap();
        assert_eq!(e, Duration::from_secs(180));
        assert_eq!(eta(Duration::from_secs(5), 0, 12), None);
        assert_eq!(fmt_duration(Duration::from_secs(245)), "4m05s");
        assert_eq!(fmt_duration(Duration::from_secs(3723)), "1h02m03s");
    }
}

//! Interleaved timing rounds: the order of the methods in each round, how many frames a
//! row gets per round, and how a row's rounds become its figure.
//!
//! A scene's methods are timed in `rounds` rounds. Each round runs every method's
//! warm-up and timed frames once, in an order rotated from round to round, so that no
//! method is always the first GPU row after CPU work (the rows that read several times
//! slow on the device machine). A row's figure is the median of its round
//! medians; its spread is the largest round median over the smallest.

/// The order of `n` methods in round `round` of `rounds`: the list rotated by
/// `round * ceil(n / rounds)`, so the rounds start at methods spread over the list.
pub fn order(n: usize, round: usize, rounds: usize) -> Vec<usize> {
    if n == 0 {
        return Vec::new();
    }
    let step = n.div_ceil(rounds.max(1));
    let start = (round * step) % n;
    (0..n).map(|i| (start + i) % n).collect()
}

/// The median of `v` (0 when empty).
pub fn median(v: &[f64]) -> f64 {
    render::gpu::timing::median(v).unwrap_or(0.0)
}

/// A row's figure from its round medians: the median of the medians.
pub fn median_of_medians(round_medians: &[f64]) -> f64 {
    median(round_medians)
}

/// Largest over smallest round median (1 for one round; 0 when there is none or a round
/// took no time).
pub fn spread(round_medians: &[f64]) -> f64 {
    let lo = round_medians.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = round_medians.iter().copied().fold(0.0, f64::max);
    if round_medians.is_empty() || lo <= 0.0 {
        0.0
    } else {
        hi / lo
    }
}

/// REPORT.md flags a row whose round spread is over this.
pub const SPREAD_FLAG: f64 = 1.10;

/// Time a row may take per round, about: a row whose frame takes longer than
/// `ROUND_BUDGET_MS / reps` gets fewer timed frames per round (at least one), and one
/// over [`LONG_FRAME_MS`] no warm-up frames (a frame that long is its own warm-up).
pub const ROUND_BUDGET_MS: f64 = 150.0;
pub const LONG_FRAME_MS: f64 = 100.0;

/// (warm-up, timed) frames per round for a row whose frame takes about `frame_ms`
/// (measured once before the rounds), given the `--warmup` and `--reps` asked for.
pub fn frames_per_round(frame_ms: f64, warmup: usize, reps: usize) -> (usize, usize) {
    let reps = reps.max(1);
    // not `<= 0.0`: a NaN frame time takes this branch too
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(frame_ms > 0.0) {
        return (warmup, reps);
    }
    let fit = (ROUND_BUDGET_MS / frame_ms).floor() as usize;
    let timed = fit.clamp(1, reps);
    let warm = if frame_ms > LONG_FRAME_MS { 0 } else { warmup };
    (warm, timed)
}

/// One row's samples, gathered over the rounds.
#[derive(Clone, Debug, Default)]
pub struct RoundSamples {
    /// Per round, the row's render times (ms).
    pub render_ms: Vec<Vec<f64>>,
    /// Per round, the wall times (ms).
    pub wall_ms: Vec<Vec<f64>>,
    /// Per round, the median SM clock where it was read.
    pub clock_mhz: Vec<f64>,
    pub discarded: usize,
    pub clock_check: String,
    pub clock: String,
}

impl RoundSamples {
    pub fn push(&mut self, t: &render::renderer::Timings, clock_name: &str) {
        self.render_ms.push(t.render_ms.clone());
        self.wall_ms.push(t.wall_ms.clone());
        if let Some(m) = t.gpu_clock_mhz {
            self.clock_mhz.push(m);
        }
        self.discarded += t.discarded_samples;
        if self.clock_check.is_empty() || t.discarded_samples > 0 {
            self.clock_check = t.clock_check.clone();
        }
        self.clock = clock_name.into();
    }

    pub fn round_medians(&self) -> Vec<f64> {
        self.render_ms.iter().map(|r| median(r)).collect()
    }

    /// Every render sample of every round.
    pub fn all_render(&self) -> Vec<f64> {
        self.render_ms.iter().flatten().copied().collect()
    }

    pub fn all_wall(&self) -> Vec<f64> {
        self.wall_ms.iter().flatten().copied().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_round_is_a_permutation_and_the_first_method_moves() {
        for (n, rounds) in [(1, 5), (7, 5), (40, 5), (3, 2), (10, 1)] {
            let firsts: Vec<usize> = (0..rounds).map(|r| order(n, r, rounds)[0]).collect();
            for r in 0..rounds {
                let mut o = order(n, r, rounds);
                o.sort();
                assert_eq!(o, (0..n).collect::<Vec<_>>(), "n {n} round {r}");
            }
            // With at least as many methods as rounds, each round starts elsewhere.
            if n >= rounds {
                let mut f = firsts.clone();
                f.dedup();
                assert_eq!(f.len(), rounds, "n {n}: {firsts:?}");
            }
        }
        // 40 methods in 5 rounds: starts 8 apart.
        assert_eq!(
            (0..5).map(|r| order(40, r, 5)[0]).collect::<Vec<_>>(),
            vec![0, 8, 16, 24, 32]
        );
        assert!(order(0, 3, 5).is_empty());
    }

    #[test]
    fn median_of_medians_ignores_one_slow_round() {
        let mut s = RoundSamples::default();
        let t = |ms: Vec<f64>| render::renderer::Timings::cpu_wall(ms);
        s.push(&t(vec![1.0, 1.1, 0.9]), "wall");
        s.push(&t(vec![4.0, 4.2, 3.9]), "wall"); // an injected slow round
        s.push(&t(vec![1.05, 1.0, 1.02]), "wall");
        s.push(&t(vec![0.98, 1.0]), "wall");
        s.push(&t(vec![1.01]), "wall");
        let m = s.round_medians();
        assert_eq!(m, vec![1.0, 4.0, 1.02, 0.99, 1.01]);
        assert_eq!(median_of_medians(&m), 1.01);
        assert!((spread(&m) - 4.0 / 0.99).abs() < 1e-12);
        assert!(spread(&m) > SPREAD_FLAG);
        assert_eq!(spread(&[2.0]), 1.0);
        assert_eq!(spread(&[]), 0.0);
        assert_eq!(median_of_medians(&[3.0, 1.0]), 2.0);
        assert_eq!(s.all_render().len(), 12);
    }

    #[test]
    fn long_frames_get_fewer_frames_per_round() {
        assert_eq!(frames_per_round(0.3, 1, 3), (1, 3));
        assert_eq!(frames_per_round(70.0, 1, 3), (1, 2));
        assert_eq!(frames_per_round(120.0, 1, 3), (0, 1));
        assert_eq!(frames_per_round(540.0, 2, 7), (0, 1));
        assert_eq!(frames_per_round(f64::NAN, 1, 3), (1, 3));
        assert_eq!(frames_per_round(50.0, 1, 0), (1, 1));
    }
}

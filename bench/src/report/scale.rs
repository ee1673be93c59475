//! How big the default report is. At 1920x1080 on a CPU-emulated adapter (lavapipe)
//! with two cores the full report runs for hours, so a newcomer's first
//! `bench report` there would never finish. Without `--size` it is scaled down to what
//! was measured to finish in about ten minutes on two cores (NOTES.md); `--size
//! 1920x1080` asks for the full size explicitly.

/// The image size and run length of a report, and the sentence that says how they
/// were chosen (the first output line and the top of REPORT.md).
#[derive(Clone, Debug, PartialEq)]
pub struct Scale {
    pub width: u32,
    pub height: u32,
    /// Timed runs and warm-up runs per row, when the choice overrides the flags.
    pub reps_warmup: Option<(usize, usize)>,
    /// The largest sphere of the scaling sweep, when the choice lowers it.
    pub sweep_max: Option<usize>,
    /// The most timing rounds, when the choice lowers `--rounds`.
    pub rounds_max: Option<usize>,
    /// The secondary ray workloads on the base view only, with
    /// [`LIGHT_WORKLOAD_METHODS`] unless `--workload-methods` names others.
    pub light_workloads: bool,
    pub note: String,
}

/// The workload casters of a scaled-down report.
pub const LIGHT_WORKLOAD_METHODS: [&str; 3] = ["embree", "cpu-cast:bvh", "gpu-cast:bvh"];
/// Timing rounds of a scaled-down report.
pub const SMALL_ROUNDS: usize = 2;

/// Full size: the study's tables are at 1920x1080.
pub const FULL: (u32, u32) = (1920, 1080);
/// The size of a report on a CPU-emulated adapter with no `--size`.
pub const CPU_DEFAULT: (u32, u32) = (320, 180);
/// Its timed and warm-up runs per row, and its sweep's largest sphere.
pub const CPU_REPS_WARMUP: (usize, usize) = (1, 1);
pub const CPU_SWEEP_MAX: usize = 10_000;

/// The scale from the flags (`size`: `--size`, `quick`: `--quick`) and whether the
/// GPU methods run on a CPU-emulated adapter. `size` is checked by `parse_size`.
pub fn choose(
    size: Option<(u32, u32)>,
    quick: bool,
    cpu_emulated: bool,
    cpu_threads: usize,
) -> Scale {
    let scale = |(width, height): (u32, u32), rw: Option<(usize, usize)>, sm, note: String| Scale {
        width,
        height,
        reps_warmup: rw,
        sweep_max: sm,
        rounds_max: rw.map(|_| SMALL_ROUNDS),
        light_workloads: rw.is_some(),
        note,
    };
    if quick {
        let s = size.unwrap_or(CPU_DEFAULT);
        return scale(
            s,
            Some((2, 1)),
            Some(CPU_SWEEP_MAX),
            format!("{}x{}, {SMALL_ROUNDS} rounds of 2 runs after 1 warm-up per row, secondary workloads on the base view with {} (--quick)", s.0, s.1, LIGHT_WORKLOAD_METHODS.join(", ")),
        );
    }
    match size {
        Some(s) => scale(s, None, None, format!("{}x{} as asked (--size)", s.0, s.1)),
        None if cpu_emulated => scale(
            CPU_DEFAULT,
            Some(CPU_REPS_WARMUP),
            Some(CPU_SWEEP_MAX),
            format!(
                "{}x{}, {SMALL_ROUNDS} rounds of {} run after {} warm-up per row, sweep to {} triangles, secondary workloads on the base view with {}: chosen because the GPU adapter is CPU-emulated \
(here {cpu_threads} CPU threads), so that the report finishes in about 10 minutes on 2 cores; \
give --size 1920x1080 for the full size",
                CPU_DEFAULT.0, CPU_DEFAULT.1, CPU_REPS_WARMUP.0, CPU_REPS_WARMUP.1, CPU_SWEEP_MAX, LIGHT_WORKLOAD_METHODS.join(", ")
            ),
        ),
        None => scale(FULL, None, None, "1920x1080 (the default on a real GPU)".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cpu_adapter_without_size_gets_the_small_report() {
        let s = choose(None, false, true, 2);
        assert_eq!((s.width, s.height), CPU_DEFAULT);
        assert_eq!(s.reps_warmup, Some(CPU_REPS_WARMUP));
        assert_eq!(s.sweep_max, Some(CPU_SWEEP_MAX));
        assert!(s.note.contains("CPU-emulated") && s.note.contains("--size 1920x1080"));
    }

    #[test]
    fn an_explicit_size_is_kept_on_any_adapter() {
        for cpu in [true, false] {
            let s = choose(Some(FULL), false, cpu, 2);
            assert_eq!((s.width, s.height), FULL);
            assert_eq!((s.reps_warmup, s.sweep_max), (None, None));
        }
    }

    #[test]
    fn a_real_gpu_without_size_gets_full_size() {
        let s = choose(None, false, false, 16);
        assert_eq!((s.width, s.height), FULL);
        assert_eq!((s.reps_warmup, s.sweep_max), (None, None));
    }

    #[test]
    fn quick_is_small_everywhere() {
        for cpu in [true, false] {
            let s = choose(None, true, cpu, 2);
            assert_eq!((s.width, s.height), CPU_DEFAULT);
            assert_eq!(s.reps_warmup, Some((2, 1)));
        }
    }
}

//! The GPU's SM clock, read through NVML (never set: no clock locking, no application
//! clocks). GPU timing uses it the way NVIDIA's nvbench does: a sample taken while the
//! SM clock is under [`LOW_CLOCK_FRACTION`] of the card's maximum is discarded and taken
//! again (see [`super::timing::time_frames`]).
//!
//! NVML is optional at run time: `nvml-wrapper` opens `libnvidia-ml.so.1` when first
//! asked, so on lavapipe, another vendor's GPU or a machine without the NVIDIA driver
//! [`reader`] is `None` and the rows say "clock not read".

use nvml_wrapper::enum_wrappers::device::Clock;
use nvml_wrapper::{Device, Nvml};
use std::sync::OnceLock;

/// A sample is discarded when the SM clock is under this fraction of the maximum
/// (nvbench's default throttle threshold).
pub const LOW_CLOCK_FRACTION: f64 = 0.75;

/// One NVML device, matched to the adapter that wgpu opened.
pub struct ClockReader {
    device: Device<'static>,
    /// The device's maximum SM clock (MHz), the reference for [`LOW_CLOCK_FRACTION`].
    pub max_sm_mhz: u32,
    /// The NVML device name, for the report.
    pub name: String,
}

impl ClockReader {
    /// The SM clock now, in MHz (`None` if NVML stops answering).
    pub fn sm_mhz(&self) -> Option<u32> {
        self.device.clock_info(Clock::SM).ok()
    }

    /// Whether `mhz` is low enough for a sample to be discarded.
    pub fn is_low(&self, mhz: u32) -> bool {
        (mhz as f64) < LOW_CLOCK_FRACTION * self.max_sm_mhz as f64
    }
}

static NVML: OnceLock<Option<Nvml>> = OnceLock::new();
static READER: OnceLock<Option<ClockReader>> = OnceLock::new();

/// The clock reader of the NVIDIA device named like `adapter_name` (wgpu's adapter
/// name, e.g. "NVIDIA H100 80GB HBM3"), or of the only NVIDIA device when the names
/// do not match; `None` where NVML cannot be loaded or finds no device. Opened once.
pub fn reader(adapter_name: &str) -> Option<&'static ClockReader> {
    READER
        .get_or_init(|| {
            let nvml = NVML.get_or_init(|| Nvml::init().ok()).as_ref()?;
            let count = nvml.device_count().ok()?;
            let devices: Vec<Device<'static>> = (0..count)
                .filter_map(|i| nvml.device_by_index(i).ok())
                .collect();
            let named = devices
                .iter()
                .position(|d| d.name().is_ok_and(|n| names_match(&n, adapter_name)));
            let index = match named {
                Some(i) => i,
                None if devices.len() == 1 => 0,
                None => return None,
            };
            let device = devices.into_iter().nth(index)?;
            let max_sm_mhz = device.max_clock_info(Clock::SM).ok()?;
            let name = device.name().unwrap_or_default();
            (max_sm_mhz > 0).then_some(ClockReader {
                device,
                max_sm_mhz,
                name,
            })
        })
        .as_ref()
}

/// NVML and Vulkan spell the same card alike up to case and spaces
/// ("NVIDIA H100 80GB HBM3" in both on the device machine).
fn names_match(nvml: &str, adapter: &str) -> bool {
    let norm = |s: &str| {
        s.chars()
            .filter(|c| !c.is_whitespace())
            .flat_map(char::to_lowercase)
            .collect::<String>()
    };
    let (a, b) = (norm(nvml), norm(adapter));
    !a.is_empty() && (a.contains(&b) || b.contains(&a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_up_to_case_and_spaces() {
        assert!(names_match(
            "NVIDIA H100 80GB HBM3",
            "NVIDIA H100 80GB HBM3"
        ));
        assert!(names_match("NVIDIA H200", "nvidia h200"));
        assert!(!names_match(
            "NVIDIA H100 80GB HBM3",
            "llvmpipe (LLVM 15.0.6, 256 bits)"
        ));
        assert!(!names_match("", "llvmpipe"));
    }
}

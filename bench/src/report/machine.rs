//! What the report ran on.

use super::results::Machine;

pub fn describe() -> Machine {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let os = std::fs::read_to_string("/etc/os-release")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("PRETTY_NAME="))
                .map(|l| l[12..].trim_matches('"').to_string())
        })
        .unwrap_or_else(|| std::env::consts::OS.into());
    let mut m = Machine {
        date_utc: date_utc(),
        cpu,
        cpu_threads: std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        os,
        ..Default::default()
    };
    match render::gpu::GpuContext::shared() {
        Ok(ctx) => {
            m.gpu_adapter = format!("{} ({:?})", ctx.info.name, ctx.info.device_type);
            m.gpu_backend = format!("{:?}", ctx.info.backend);
            m.gpu_driver = format!("{} {}", ctx.info.driver, ctx.info.driver_info)
                .trim()
                .to_string();
            m.gpu_timestamps = ctx.has_timestamps() && !ctx.is_cpu_emulated();
        }
        Err(e) => m.gpu_adapter = format!("none: {e}"),
    }
    m
}

/// UTC date and time, from the system clock (civil-from-days, no extra crate).
pub fn date_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86400), secs.rem_euclid(86400));
    let z = days + 719468;
    let era = z.div_euclid(146097);
    let doe = z - era * 146097;
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

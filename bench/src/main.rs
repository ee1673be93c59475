//! `bench`: the command-line program of the workspace.

mod allocator;
mod args;
mod build_table;
mod camera_flags;
mod cli;
mod cost_model;
mod progress;
mod report;
mod repro;
mod runtime_dir;
mod stress;
mod workloads;

fn main() {
    // SAFETY: first in `main`, before any other thread
    unsafe { allocator::keep_freed_memory() };
    runtime_dir::ensure_xdg_runtime_dir();
    if let Err(e) = cli::run() {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

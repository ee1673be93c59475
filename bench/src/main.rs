//! `bench`: the command-line program of the workspace.

/// mimalloc, not the system allocator: the builders allocate and free large buffers
/// level by level, and glibc's malloc hands those back to the kernel and faults them in
/// again (a 10^7-triangle kd-tree build: 812k page faults with glibc, 52k with
/// mimalloc; NOTES.md v38). It serves Rust's allocations only: Embree, in C++, keeps its
/// own.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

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
    runtime_dir::ensure_xdg_runtime_dir();
    if let Err(e) = cli::run() {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

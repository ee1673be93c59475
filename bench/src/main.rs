//! `bench`: the command-line program of the workspace.

mod build_table;
mod cli;
mod cost_model;
mod report;
mod repro;
mod stress;
mod workloads;

fn main() {
    if let Err(e) = cli::run() {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

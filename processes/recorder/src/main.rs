//! The `recorder` process: writes the run as `OUT/run.mcap` for Foxglove.

mod node;

use clap::Parser;

#[derive(Debug, Parser)]
#[command(
    name = "recorder",
    about = "Records the run's maps, sensors, poses, plans and timings as run.mcap (Foxglove)"
)]
struct Args {
    #[command(flatten)]
    stage: vantage_runtime::StageArgs,
}

fn main() {
    let args = Args::parse();
    vantage_runtime::exit_on_error("recorder", node::run(&args.stage));
}

//! `pcag`: run episodes of probabilistic closed-loop active grasping, or one stage process.

use clap::Parser;

fn main() {
    let cli = pcag::cli::Cli::parse();
    match pcag::cli::run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("pcag: {e}");
            std::process::exit(2);
        }
    }
}

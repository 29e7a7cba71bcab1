//! `dlguard`: a thin command-line front end over the workspace crates.
//! Each subcommand lives in its own module under `cmd/` and owns its arguments.

mod cmd;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "dlguard",
    version,
    about = "Provably safe neural highway control (dL models, proofs, monitors, NN verification, simulation)",
    long_about = None
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse, expand and check a .kyx archive (or an NCubeV specification) and list its entries.
    Check(cmd::check::Args),
    /// Parse a .kyx archive and print it normalised (or as a JSON AST).
    Parse(cmd::parse::Args),
    /// Evaluate a formula of an archive entry at a point (f64, exact rationals, or intervals).
    Eval(cmd::eval::Args),
    /// The highway simulator: traces and benchmarks.
    #[command(subcommand)]
    Sim(cmd::sim::SimCommand),
    /// Verify a ReLU network against a VNN-LIB or NCubeV specification.
    Verify(cmd::verify::Args),
    /// Merge the parts of a sharded `verify --shard K/N` run into what one process writes.
    Merge(cmd::merge::Args),
    /// Prove archive entries (loop invariants, ODE solutions, refinement; Z3, optionally cross-checked by cvc5).
    Prove(cmd::prove::Args),
    /// Synthesise a ModelPlex monitor from a model (and check it against a given formula).
    Monitor(cmd::monitor::Args),
    /// The paper's Table 1: the network alone, monitored (VeriPhy) and shielded (JSC).
    Evaluate(cmd::evaluate::Args),
    /// Replay every certain counterexample region in the simulator (crashes, always-brake, Euler crashes).
    Replay(cmd::replay::Args),
    /// The whole paper end to end (proofs, monitor, verification, replay, Table 1, retraining, figures) as an HTML report.
    Reproduce(cmd::reproduce::Args),
    /// Train a Q-network with DQN (the paper's regimes, optionally shielded) and export it to ONNX.
    Train(cmd::train::Args),
}

/// The stack of the thread that runs a command. Long chains in generated archives and specs
/// (thousands of `->`, `;` or `+`) make deep trees, and several passes over them recurse; the
/// parsers bound the depth, and this stack holds that depth
/// in every pass. It is virtual memory: only what is used is committed.
const COMMAND_STACK_BYTES: usize = 1 << 30;

fn main() {
    let cli = Cli::parse();
    let worker = std::thread::Builder::new()
        .name("dlguard".into())
        .stack_size(COMMAND_STACK_BYTES)
        .spawn(move || run(cli))
        .expect("start the command thread");
    let code = worker.join().unwrap_or(101);
    std::process::exit(code);
}

fn run(cli: Cli) -> i32 {
    let result = match cli.command {
        Command::Check(a) => cmd::check::run(a),
        Command::Parse(a) => cmd::parse::run(a),
        Command::Eval(a) => cmd::eval::run(a),
        Command::Sim(a) => cmd::sim::run(a),
        Command::Verify(a) => cmd::verify::run(a),
        Command::Merge(a) => cmd::merge::run(a),
        Command::Prove(a) => cmd::prove::run(a),
        Command::Monitor(a) => cmd::monitor::run(a),
        Command::Evaluate(a) => cmd::evaluate::run(a),
        Command::Replay(a) => cmd::replay::run(a),
        Command::Reproduce(a) => cmd::reproduce::run(a),
        Command::Train(a) => cmd::train::run(a),
    };
    match result {
        Ok(code) => code,
        Err(failure) => {
            eprintln!("{}", failure.message.trim_end());
            failure.code
        }
    }
}

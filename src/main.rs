use clap::Parser;

fn main() -> std::process::ExitCode {
    match rotordiag::cli::run(rotordiag::cli::Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("rotordiag: {message}");
            std::process::ExitCode::FAILURE
        }
    }
}

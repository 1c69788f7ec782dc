//! The README's shell blocks run as written, in order, against a test server: every fenced
//! `sh` block but the set-up ones (`cargo install`, `cargo run … serve`, `cargo test`, the
//! container's `docker` commands), with `localhost:8080` pointed at the test server and the
//! built `rotordiag` first on the PATH.

use std::process::Command;

use crate::api::TestServer;

/// Lines of the README's set-up blocks, which the test itself stands in for.
const SET_UP: [&str; 2] = ["cargo ", "docker "];

/// The README's fenced `sh` blocks, joined in order, without the set-up lines.
fn readme_script() -> String {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md"))
        .expect("the README");
    let mut script = Vec::new();
    let mut inside = false;
    for line in readme.lines() {
        match (inside, line.trim_end()) {
            (false, "```sh") => inside = true,
            (true, "```") => inside = false,
            (true, code) if !SET_UP.iter().any(|s| code.starts_with(s)) => {
                script.push(code.to_owned())
            }
            _ => {}
        }
    }
    assert!(!inside, "an sh block of the README is not closed");
    script.join("\n")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_readme_commands_run_as_written() {
    let script = readme_script();
    assert!(script.contains("rotordiag diagnose"), "{script}");
    let server = TestServer::start("readme", |_| {}).await;
    let address = server.base.trim_start_matches("http://").to_owned();
    let script = script.replace("localhost:8080", &address);
    let binary = std::path::Path::new(env!("CARGO_BIN_EXE_rotordiag"));
    let path = format!(
        "{}:{}",
        binary.parent().unwrap().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let output = tokio::task::spawn_blocking(move || {
        Command::new("timeout")
            .args(["600", "bash", "-euo", "pipefail", "-c", &script])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .env("PATH", path)
            .output()
            .expect("bash runs")
    })
    .await
    .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success(),
        "{}\n{stdout}\n{stderr}",
        output.status
    );
    // Every answer was a result, never a problem (a problem always has `detail`).
    assert!(
        !stdout.contains("\"detail\""),
        "a problem answered:\n{stdout}"
    );
    // The quick start's diagnoses and the machine's measurement read the rubbing example.
    assert!(
        stdout.matches("\"reading\":\"rub\"").count() >= 2,
        "{stdout}"
    );
    assert!(
        stdout.contains("\"sensors\""),
        "the machine's health:\n{stdout}"
    );
}

//! The command line as a user runs it: the binary, its stdout, stderr and exit status.

use std::process::{Command, Output};

use rotordiag::model::{RotorSystem, preset};
use rotordiag::simulation::SimulationResult;

fn rotordiag(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rotordiag"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn temp_file(name: &str, contents: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("rotordiag-cli-{}-{name}", std::process::id()));
    std::fs::write(&path, contents).unwrap();
    path
}

#[test]
fn preset_prints_the_rig_as_json_that_reads_back() {
    let output = rotordiag(&["preset", "dual-rotor-rig"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let printed: RotorSystem = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(printed, preset("dual-rotor-rig").unwrap());
    assert_eq!(
        printed.nodes.iter().map(|n| n.id).collect::<Vec<_>>(),
        (1..=9).collect::<Vec<_>>()
    );
}

#[test]
fn an_edited_preset_simulates_from_a_file() {
    let mut system = preset("dual-rotor-rig").unwrap();
    system.rubs.clear();
    let path = temp_file("healthy.json", &serde_json::to_string(&system).unwrap());
    let output = rotordiag(&[
        "simulate",
        "--system",
        path.to_str().unwrap(),
        "--speed",
        "lp=2000",
        "--speed",
        "hp=3160",
        "--transient",
        "0.2",
        "--record",
        "0.2",
        "--sample-rate",
        "2000",
        "--channel",
        "7y",
        "--waveform",
    ]);
    std::fs::remove_file(&path).ok();
    assert!(output.status.success(), "{}", stderr(&output));
    let result: SimulationResult = serde_json::from_slice(&output.stdout).unwrap();
    assert!(result.rub.is_empty());
    assert_eq!(result.channels.len(), 1);
    assert_eq!(result.channels[0].samples.as_ref().map(Vec::len), Some(400));
    assert!(result.solver.accepted_steps > 0);
}

#[test]
fn default_channels_are_x_and_y_of_the_unbalanced_nodes() {
    let output = rotordiag(&[
        "simulate",
        "--preset",
        "dual-rotor-rig",
        "--speed",
        "lp=2000",
        "--speed",
        "hp=3160",
        "--transient",
        "0.1",
        "--record",
        "0.1",
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let result: SimulationResult = serde_json::from_slice(&output.stdout).unwrap();
    let channels: Vec<String> = result
        .channels
        .iter()
        .map(|c| format!("{}{:?}", c.node, c.direction))
        .collect();
    assert_eq!(channels, ["2X", "2Y", "4X", "4Y", "7X", "7Y", "8X", "8Y"]);
    assert!(result.channels.iter().all(|c| c.samples.is_none()));
}

#[test]
fn bad_command_lines_fail_on_stderr_naming_the_problem() {
    let cases: &[(&[&str], &str)] = &[
        (
            &[
                "simulate",
                "--preset",
                "dual-rotor-rig",
                "--speed",
                "lp=2000",
            ],
            "speeds_rpm.hp",
        ),
        (
            &[
                "simulate",
                "--preset",
                "dual-rotor-rig",
                "--speed",
                "lp=fast",
                "--speed",
                "hp=1",
            ],
            "not a number of rpm",
        ),
        (
            &[
                "simulate",
                "--preset",
                "dual-rotor-rig",
                "--speed",
                "lp=1",
                "--speed",
                "hp=1",
                "--channel",
                "7q",
            ],
            "7q",
        ),
        (
            &[
                "simulate",
                "--preset",
                "dual-rotor-rig",
                "--speed",
                "lp=1",
                "--speed",
                "hp=1",
                "--channel",
                "12y",
            ],
            "channels[0].node",
        ),
        (
            &[
                "simulate",
                "--preset",
                "dual-rotor-rig",
                "--speed",
                "lp=1",
                "--speed",
                "hp=1",
                "--record=-2",
            ],
            "record_time",
        ),
        (
            &["simulate", "--preset", "no-such-rig", "--speed", "lp=1"],
            "no-such-rig",
        ),
        (
            &[
                "simulate",
                "--system",
                "/nonexistent/rig.json",
                "--speed",
                "lp=1",
            ],
            "cannot read",
        ),
        (&["preset", "nothing"], "nothing"),
    ];
    for (args, phrase) in cases {
        let output = rotordiag(args);
        assert!(!output.status.success(), "{args:?} succeeded");
        assert!(output.stdout.is_empty(), "{args:?} printed to stdout");
        assert!(
            stderr(&output).contains(phrase),
            "{args:?}: {}",
            stderr(&output)
        );
    }
}

#[test]
fn a_bad_system_file_is_named_with_its_field() {
    let mut json: serde_json::Value =
        serde_json::from_str(rotordiag::model::preset_json("dual-rotor-rig").unwrap()).unwrap();
    json["nodes"][2]["mass"] = (-2.0).into();
    let negative = temp_file("negative.json", &json.to_string());
    json["nodes"][2]["mass"] = 2.0.into();
    json["nodes"][2]["masss"] = 2.0.into();
    let misspelt = temp_file("misspelt.json", &json.to_string());
    for (path, phrase) in [
        (&negative, "system.nodes[2].mass: must be positive"),
        (&misspelt, "unknown field `masss`"),
    ] {
        let output = rotordiag(&[
            "simulate",
            "--system",
            path.to_str().unwrap(),
            "--speed",
            "lp=2000",
            "--speed",
            "hp=3160",
        ]);
        std::fs::remove_file(path).ok();
        assert!(!output.status.success());
        assert!(stderr(&output).contains(phrase), "{}", stderr(&output));
    }
}

/// Table 2's lines (docs/model.md §6) as a CSV with a time column, 4 s at 1 kHz.
fn table_2_csv() -> String {
    let lines = [
        (15.94, 0.05),
        (18.0, 0.15),
        (33.89, 1.0),
        (51.89, 0.7),
        (67.78, 0.15),
        (85.72, 0.05),
    ];
    let mut text = String::from("time_s,displacement\n");
    for n in 0..4000 {
        let t = n as f64 / 1000.0;
        let x: f64 = lines
            .iter()
            .map(|(f, a)| a * (std::f64::consts::TAU * f * t).cos())
            .sum();
        text += &format!("{t:.3},{x:.9}\n");
    }
    text
}

#[test]
fn diagnose_prints_speeds_labelled_peaks_and_a_verdict() {
    let path = temp_file("table2.csv", &table_2_csv());
    let output = rotordiag(&["diagnose", path.to_str().unwrap(), "--max-order", "3"]);
    let with_speeds = rotordiag(&[
        "diagnose",
        path.to_str().unwrap(),
        "--n1-rpm",
        "2030",
        "--n2-rpm",
        "3110",
    ]);
    let against_itself = rotordiag(&[
        "diagnose",
        path.to_str().unwrap(),
        "--baseline",
        path.to_str().unwrap(),
    ]);
    std::fs::remove_file(&path).ok();
    assert!(output.status.success(), "{}", stderr(&output));
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(report["speeds"]["estimated"], true);
    assert!(
        (report["speeds"]["n1_hz"].as_f64().unwrap() - 33.89).abs() < 0.05,
        "{report}"
    );
    let labels: Vec<&str> = report["peaks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["label"].as_str().unwrap())
        .collect();
    assert_eq!(labels, ["2N1-N2", "N2-N1", "N1", "N2", "2N1", "N1+N2"]);
    for field in ["frequency_hz", "amplitude", "m", "n", "kind", "error_hz"] {
        assert!(report["peaks"][0].get(field).is_some(), "{field}");
    }
    assert!(report["verdict"]["rub_impact"].is_boolean());
    assert!(report["verdict"]["severity"].is_number());
    assert!(report["verdict"]["evidence"].is_array());

    let refined: serde_json::Value = serde_json::from_slice(&with_speeds.stdout).unwrap();
    assert_eq!(refined["speeds"]["estimated"], false);
    assert!(
        (refined["speeds"]["n2_hz"].as_f64().unwrap() - 51.89).abs() < 0.05,
        "{refined}"
    );

    let same: serde_json::Value = serde_json::from_slice(&against_itself.stdout).unwrap();
    assert_eq!(same["verdict"]["basis"], "baseline");
    assert_eq!(same["verdict"]["rub_impact"], false);
    assert_eq!(same["verdict"]["indicator"], 0.0);
}

/// Table 2's record with its time column headed `header` and a second value column, or
/// without a header at all.
fn table_2_csv_headed(header: Option<&str>, second_column: bool) -> String {
    let mut rows = table_2_csv()
        .lines()
        .skip(1)
        .map(str::to_owned)
        .collect::<Vec<_>>();
    if second_column {
        for (n, row) in rows.iter_mut().enumerate() {
            *row += &format!(",{:.6}", (n as f64 * 0.1).sin());
        }
    }
    let head = header.map(|h| {
        let extra = if second_column { ",probe_b" } else { "" };
        format!("{h},displacement{extra}\n")
    });
    head.unwrap_or_default() + &rows.join("\n") + "\n"
}

#[test]
fn diagnose_finds_the_time_column_by_its_values_and_asks_for_a_channel() {
    for header in [Some("Zeit"), Some("seconds"), Some("x"), None] {
        let path = temp_file(
            &format!("{header:?}.csv"),
            &table_2_csv_headed(header, false),
        );
        let output = rotordiag(&["diagnose", path.to_str().unwrap(), "--max-order", "3"]);
        std::fs::remove_file(&path).ok();
        assert!(output.status.success(), "{header:?}: {}", stderr(&output));
        let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
        // Table 2's speeds: 33.89 and 51.89 Hz, so the rate is the time column's 1 kHz and
        // the column diagnosed is the displacement, not the time.
        let n1 = report["speeds"]["n1_hz"].as_f64().unwrap();
        assert!((n1 - 33.89).abs() < 0.1, "{header:?}: N1 {n1} Hz");
        let labels: Vec<&str> = report["peaks"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p["label"].as_str().unwrap())
            .collect();
        assert!(labels.contains(&"N2-N1"), "{header:?}: {labels:?}");
    }
    // Two value columns and no --channel: refused, listing them; given one, read.
    let path = temp_file("two.csv", &table_2_csv_headed(Some("Zeit"), true));
    let refused = rotordiag(&["diagnose", path.to_str().unwrap()]);
    let chosen = rotordiag(&[
        "diagnose",
        path.to_str().unwrap(),
        "--channel",
        "displacement",
    ]);
    // Time that is monotonic but uneven: refused, naming the column and the row.
    let uneven = table_2_csv_headed(Some("Zeit"), false).replacen("\n0.010,", "\n0.0106,", 1);
    let uneven_path = temp_file("uneven.csv", &uneven);
    let uneven_out = rotordiag(&["diagnose", uneven_path.to_str().unwrap()]);
    std::fs::remove_file(&path).ok();
    std::fs::remove_file(&uneven_path).ok();
    assert!(!refused.status.success());
    let message = stderr(&refused);
    assert!(
        message.contains("channel:") && message.contains("[\"displacement\", \"probe_b\"]"),
        "{message}"
    );
    assert!(chosen.status.success(), "{}", stderr(&chosen));
    assert!(!uneven_out.status.success());
    let message = stderr(&uneven_out);
    assert!(
        message.contains("row 12") && message.contains("\"Zeit\""),
        "{message}"
    );
}

#[test]
fn diagnose_refuses_bad_files_on_stderr() {
    let short = temp_file("short.csv", "1\n2\n3\n");
    let text = temp_file("text.csv", "a,b\n1,x\n");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["diagnose", short.to_str().unwrap()], "sample_rate_hz"),
        (
            vec!["diagnose", short.to_str().unwrap(), "--sample-rate", "1000"],
            "are needed",
        ),
        (vec!["diagnose", text.to_str().unwrap()], "row 2, column 2"),
        (vec!["diagnose", "/nonexistent.wav"], "cannot read"),
        (
            vec!["diagnose", short.to_str().unwrap(), "--n1-rpm", "2000"],
            "--n2-rpm",
        ),
    ];
    // A model-based verdict needs the machine, a node it has, and a record that resolves the
    // beat N2 − N1 (0.2 s here, 22 Hz beat: 0.18 s needed, so 0.1 s is refused).
    let tone: String = (0..100)
        .map(|n| format!("{}\n", (f64::from(n) * 0.3).sin() * 1e-6))
        .collect();
    let tenth = temp_file("tenth.csv", &tone);
    let tenth = tenth.to_str().unwrap();
    let speeds = [
        "--sample-rate",
        "1000",
        "--resolution",
        "10",
        "--n1-rpm",
        "2400",
        "--n2-rpm",
        "3720",
    ];
    let with = |extra: &[&'static str]| {
        let mut args = vec!["diagnose", tenth];
        args.extend(speeds);
        args.extend(extra);
        args
    };
    let cases = [
        (with(&["--node", "7"]), "--node needs the machine"),
        (
            with(&["--node", "99", "--preset", "dual-rotor-rig"]),
            "no node with id 99",
        ),
        (
            with(&["--node", "7", "--preset", "dual-rotor-rig"]),
            "N2 − N1",
        ),
        (with(&["--baseline", "x.csv@2000"]), "N1_RPM:N2_RPM"),
        (
            with(&["--baseline", "a.csv", "--baseline", "b.csv"]),
            "several references at their own speeds need --node",
        ),
    ]
    .into_iter()
    .chain(cases);
    for (args, phrase) in cases {
        let output = rotordiag(&args);
        assert!(!output.status.success(), "{args:?}");
        assert!(
            stderr(&output).contains(phrase),
            "{args:?}: {}",
            stderr(&output)
        );
    }
    std::fs::remove_file(short).ok();
    std::fs::remove_file(text).ok();
}

#[test]
fn simulate_results_carry_labels_and_verdicts() {
    let output = rotordiag(&[
        "simulate",
        "--preset",
        "dual-rotor-rig",
        "--speed",
        "lp=2000",
        "--speed",
        "hp=3160",
        "--channel",
        "7y",
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let result: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let channel = &result["channels"][0];
    assert_eq!(
        channel["verdict"]["rub_impact"], true,
        "{}",
        channel["verdict"]
    );
    let peaks = channel["spectrum"]["peaks"].as_array().unwrap();
    assert!(
        peaks
            .iter()
            .any(|p| p["label"] == "N2-N1" && p["kind"] == "mixed")
    );
    assert!(
        peaks
            .iter()
            .any(|p| p["label"] == "VC(B1)" && p["kind"] == "bearing")
    );
    assert_eq!(result["bearing_lines"].as_array().unwrap().len(), 4);
}

#[test]
fn cascade_prints_the_sweep_and_draws_it_and_plot_draws_the_saved_result() {
    let svg =
        std::env::temp_dir().join(format!("rotordiag-cli-{}-cascade.svg", std::process::id()));
    let output = rotordiag(&[
        "cascade",
        "--preset",
        "dual-rotor-rig",
        "--lp-rpm",
        "1800:2200",
        "--steps",
        "3",
        "--speed-ratio",
        "1.58",
        "--channel",
        "7y",
        "--transient",
        "0.3",
        "--record",
        "0.5",
        "--threads",
        "2",
        "--static-start",
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let result: rotordiag::simulation::CascadeResult =
        serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(result.points.len(), 3);
    assert_eq!(result.threads, 2);
    let text = std::fs::read_to_string(&svg).unwrap();
    roxmltree::Document::parse(&text).expect("the plot is XML");
    assert!(text.contains("Spectrum cascade, node 7 y"));

    // The saved result drawn again, as its tracked lines.
    let saved = temp_file("cascade.json", &String::from_utf8_lossy(&output.stdout));
    let tracks =
        std::env::temp_dir().join(format!("rotordiag-cli-{}-tracks.svg", std::process::id()));
    let output = rotordiag(&[
        "plot",
        saved.to_str().unwrap(),
        "--plot",
        tracks.to_str().unwrap(),
        "--plot-kind",
        "tracks",
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(
        std::fs::read_to_string(&tracks)
            .unwrap()
            .contains("Tracked lines against speed")
    );
    // An orbit is not drawn from a cascade; the reason names the option.
    let output = rotordiag(&[
        "plot",
        saved.to_str().unwrap(),
        "--plot",
        tracks.to_str().unwrap(),
        "--plot-kind",
        "orbit",
    ]);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("--plot: kind: orbit plots are drawn from a simulation"),
        "{}",
        stderr(&output)
    );
    for path in [svg, tracks, saved] {
        std::fs::remove_file(path).ok();
    }
}

#[test]
fn bad_cascade_arguments_are_refused_by_name() {
    let base = [
        "cascade",
        "--preset",
        "dual-rotor-rig",
        "--steps",
        "3",
        "--speed-ratio",
        "1.58",
    ];
    for (extra, says) in [
        (&["--lp-rpm", "1800-2200"][..], "write START:STOP"),
        (&["--lp-rpm", "1800:fast"][..], "\"fast\" is not a number"),
        (
            &["--lp-rpm", "1800:2200", "--threads", "0"][..],
            "--threads: must be at least 1",
        ),
        (
            &["--lp-rpm", "1800:2200", "--max-frequency", "9000"][..],
            "max_frequency_hz",
        ),
        (
            &["--lp-rpm", "1800:2200", "--plot-kind", "orbit"][..],
            "--plot",
        ),
    ] {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        let output = rotordiag(&args);
        assert!(!output.status.success(), "{args:?}");
        assert!(
            stderr(&output).contains(says),
            "{args:?}: {}",
            stderr(&output)
        );
    }
}

/// A negative speed reads the same in both forms, and is refused for what it is; a refinement
/// window the service refuses is refused here too (one constructor checks both).
#[test]
fn diagnose_checks_its_options_as_the_service_does() {
    let file = "docs/examples/rig-node7y.csv";
    let refusals: [(&[&str], &str); 4] = [
        (
            &["--n1-rpm=-2000", "--n2-rpm=3160"],
            "n1_rpm: must be a positive",
        ),
        (
            &["--n1-rpm", "-2000", "--n2-rpm", "3160"],
            "n1_rpm: must be a positive",
        ),
        (
            &["--n1-rpm", "2000", "--n2-rpm", "-3160"],
            "n2_rpm: must be a positive",
        ),
        (
            &["--speed-window", "0.9"],
            "speed_window: must be between 0 and 0.5",
        ),
    ];
    for (options, reason) in refusals {
        let mut args = vec!["diagnose", file];
        args.extend_from_slice(options);
        let output = rotordiag(&args);
        assert!(!output.status.success(), "{options:?} was taken");
        assert!(
            stderr(&output).contains(reason),
            "{options:?}: {}",
            stderr(&output)
        );
    }
    let output = rotordiag(&["diagnose", file, "--n1-rpm", "2000", "--n2-rpm", "3160"]);
    assert!(output.status.success(), "{}", stderr(&output));
}

/// `rotordiag machine …` against a running service with tokens: every answer printed as
/// JSON, a refusal said in words with its field and a failing exit status.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn machine_commands_talk_to_a_running_service() {
    use crate::api::TestServer;
    use crate::api::machines::{RATE_HZ, RATIO, drawn_rig, record};
    // A population of 32 rigs, half the default: the commands' plumbing is what is tested,
    // and a rubbing record still reads too like rub for a reference.
    let server = TestServer::start("cli-machines", |settings| {
        settings.auth_tokens = Some("secret".into());
        settings.population_rigs = 32;
    })
    .await;
    let url = server.base.clone();
    let machine = |args: &[&str]| {
        let mut all = vec!["machine", "--url", &url, "--token", "secret"];
        all.extend_from_slice(args);
        tokio::task::block_in_place(|| rotordiag(&all))
    };
    let json = |output: &Output| -> serde_json::Value {
        assert!(output.status.success(), "{}", stderr(output));
        serde_json::from_slice(&output.stdout).unwrap()
    };
    let created = json(&machine(&[
        "create",
        "--name",
        "cli-rig",
        "--preset",
        "dual-rotor-rig",
        "--sensor",
        "7y:7:y",
        "--tag",
        "site=lab",
    ]));
    let id = created["id"].as_str().unwrap().to_owned();
    assert_eq!(created["tags"]["site"], "lab");
    assert_eq!(json(&machine(&["list"]))["machines"][0]["name"], "cli-rig");

    let mut healthy = drawn_rig(5);
    healthy.rubs.clear();
    let (samples, _) = tokio::task::block_in_place(|| record(&healthy, 2000.0, 3));
    let text: Vec<String> = samples.iter().map(f64::to_string).collect();
    let file = temp_file("record.csv", &text.join("\n"));
    let file = file.to_str().unwrap();
    let (rate, n2) = (RATE_HZ.to_string(), (2000.0 * RATIO).to_string());
    // A record of sensor 7y at 2000 rpm, with `extra` arguments.
    let measure = |file: &str, extra: &[&str]| {
        let mut args = vec![
            "measure",
            &id,
            file,
            "--sensor",
            "7y",
            "--sample-rate-hz",
            &rate,
            "--n1-rpm",
            "2000",
            "--n2-rpm",
            &n2,
        ];
        args.extend_from_slice(extra);
        machine(&args)
    };
    let measured = json(&measure(file, &["--taken-at", "2026-12-16T08:00:00Z"]));
    assert_eq!(
        measured["report"]["verdict"]["basis"], "model",
        "{measured}"
    );
    let health = json(&machine(&["health", &id]));
    assert_eq!(health["sensors"][0]["trend"].as_array().unwrap().len(), 1);
    assert_eq!(
        json(&machine(&["health"]))["machines"][0]["name"],
        "cli-rig"
    );

    // Refusals: in words, with the field, and a failing status.
    let refused = machine(&[
        "measure",
        &id,
        file,
        "--sensor",
        "5x",
        "--sample-rate-hz",
        &rate,
    ]);
    assert!(!refused.status.success());
    assert!(
        stderr(&refused).contains("field sensor"),
        "{}",
        stderr(&refused)
    );
    let unauthorised =
        tokio::task::block_in_place(|| rotordiag(&["machine", "--url", &url, "list"]));
    assert!(!unauthorised.status.success());
    assert!(
        stderr(&unauthorised).contains("401"),
        "{}",
        stderr(&unauthorised)
    );

    // The service's options after the subcommand, as a user types them.
    let listed = tokio::task::block_in_place(|| {
        rotordiag(&["machine", "list", "--url", &url, "--token", "secret"])
    });
    assert_eq!(json(&listed)["machines"][0]["name"], "cli-rig");

    // A rubbing record is no healthy reference: the refusal names the command line's --force.
    let mut worn = drawn_rig(5);
    worn.rubs[0].clearance *= 0.5;
    let (samples, _) = tokio::task::block_in_place(|| record(&worn, 2000.0, 4));
    let text: Vec<String> = samples.iter().map(f64::to_string).collect();
    let worn_file = temp_file("worn.csv", &text.join("\n"));
    let refused = measure(worn_file.to_str().unwrap(), &["--reference"]);
    std::fs::remove_file(&worn_file).ok();
    assert!(!refused.status.success());
    let said = stderr(&refused);
    assert!(said.contains("Give --force"), "{said}");
    assert!(!said.contains("force_reference"), "{said}");

    assert!(machine(&["delete", &id]).status.success());
    assert!(
        json(&machine(&["list"]))["machines"]
            .as_array()
            .unwrap()
            .is_empty()
    );
}

/// The stderr of a command line that fails.
fn refusal(args: &[&str]) -> String {
    let output = rotordiag(args);
    assert!(!output.status.success(), "{args:?} succeeded");
    stderr(&output)
}

#[test]
fn service_options_are_taken_after_the_machine_subcommand() {
    let unreachable = ["--url", "http://127.0.0.1:1", "--timeout", "2"];
    let said = refusal(&[&["machine", "list"][..], &unreachable].concat());
    assert!(said.contains("cannot reach http://127.0.0.1:1"), "{said}");
}

#[test]
fn negative_numbers_reach_the_checks_that_name_their_fields() {
    let rig = ["--preset", "dual-rotor-rig"];
    let sweep = [
        "--lp-rpm",
        "1000:1200",
        "--steps",
        "2",
        "--speed-ratio",
        "-1.58",
    ];
    let said = refusal(&[&["cascade"][..], &rig, &sweep].concat());
    assert!(said.contains("speeds.range.speed_ratio"), "{said}");
    let speeds = [
        "--speed",
        "lp=2000",
        "--speed",
        "hp=3160",
        "--transient",
        "-1",
    ];
    let said = refusal(&[&["simulate"][..], &rig, &speeds].concat());
    assert!(said.contains("transient_time"), "{said}");
}

/// Runs the binary with its stdout closed before it writes, as `| head` leaves it.
fn with_stdout_closed(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rotordiag"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    drop(child.stdout.take());
    child.wait_with_output().expect("the binary ends")
}

#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    let short_simulation: Vec<&str> = "simulate --preset dual-rotor-rig --speed lp=2000 \
        --speed hp=3160 --transient 0.05 --record 0.05 --sample-rate 2000"
        .split_whitespace()
        .collect();
    for args in [
        &["openapi"][..],
        &["preset", "dual-rotor-rig"],
        &short_simulation,
    ] {
        let output = with_stdout_closed(args);
        let said = stderr(&output);
        assert!(output.status.success(), "{args:?}: {said}");
        assert!(!said.contains("panicked"), "{args:?}: {said}");
        assert!(!said.contains("Broken pipe"), "{args:?}: {said}");
    }
}

#[test]
fn logs_off_a_terminal_carry_no_colour_codes() {
    use std::io::BufRead;
    let folder = std::env::temp_dir().join(format!("rotordiag-cli-logs-{}", std::process::id()));
    std::fs::create_dir_all(&folder).unwrap();
    let database = folder.join("jobs.db");
    let mut child = Command::new(env!("CARGO_BIN_EXE_rotordiag"))
        .args(["serve", "--listen", "127.0.0.1:0", "--database"])
        .arg(&database)
        .env_remove("RUST_LOG")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the service starts");
    let lines = std::io::BufReader::new(child.stdout.take().unwrap()).lines();
    let mut seen = Vec::new();
    for line in lines {
        let line = line.unwrap();
        let listening = line.contains("rotordiag listening");
        seen.push(line);
        if listening {
            break;
        }
    }
    child.kill().ok();
    let output = child.wait_with_output().unwrap();
    std::fs::remove_dir_all(&folder).ok();
    assert!(
        seen.last()
            .is_some_and(|l| l.contains("rotordiag listening")),
        "{seen:?} {}",
        stderr(&output)
    );
    for line in seen.iter().chain([&stderr(&output)]) {
        assert!(!line.contains('\u{1b}'), "a colour code in {line:?}");
    }
}

#[test]
fn diagnose_help_gives_the_verdicts_population_size() {
    let output = rotordiag(&["diagnose", "--help"]);
    assert!(output.status.success(), "{}", stderr(&output));
    let help = String::from_utf8_lossy(&output.stdout);
    let rigs = format!("{} rigs", rotordiag::assessment::DEFAULT_RIGS);
    assert!(help.contains(&rigs), "{help}");
}

/// A CSV whose columns are headed by sensor names is read as those sensors without flags:
/// the one at --node first, the others judged with it; a file whose sensors leave out the
/// one asked for is refused with its columns.
#[test]
fn columns_named_as_sensors_are_read_as_those_sensors() {
    let example = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/examples/rig-node7y.csv"
    ))
    .unwrap();
    // The example's 7y beside a 7x made of it a quarter period later (its samples rotated).
    let rows: Vec<(&str, &str)> = example
        .lines()
        .skip(1)
        .filter_map(|l| l.split_once(','))
        .collect();
    let shift = 10;
    let mut csv = String::from("time_s,7x,7y\n");
    for (k, (t, y)) in rows.iter().enumerate() {
        let x = rows[(k + shift) % rows.len()].1;
        csv.push_str(&format!("{t},{x},{y}\n"));
    }
    let path = temp_file("sensors.csv", &csv);
    let file = path.to_str().unwrap();
    let common = [
        "--preset",
        "dual-rotor-rig",
        "--n1-rpm",
        "2000",
        "--n2-rpm",
        "3160",
    ];
    let output = rotordiag(&[&["diagnose", file, "--node", "7"][..], &common].concat());
    assert!(output.status.success(), "{}", stderr(&output));
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let channels = &report["verdict"]["population"]["channels"];
    assert_eq!(channels, &serde_json::json!(["7y", "7x"]), "{report}");
    assert_eq!(report["channel_verdicts"].as_array().unwrap().len(), 2);
    let output = rotordiag(&[&["diagnose", file, "--node", "5"][..], &common].concat());
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("7x, 7y") && message.contains("5y"),
        "{message}"
    );
    std::fs::remove_file(path).ok();
}

//! The deployment files are right: the compose file, the Prometheus configuration and the
//! Grafana dashboard parse and point at each other, every metric the dashboard queries is one
//! the service's `/metrics` really exports, and the Dockerfile keeps its promises.

use std::path::Path;

use serde_json::Value;

fn read(path: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path))
        .unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn yaml(path: &str) -> serde_yaml::Value {
    serde_yaml::from_str(&read(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn strings(value: &serde_yaml::Value) -> Vec<String> {
    value
        .as_sequence()
        .map(|s| {
            s.iter()
                .filter_map(|v| v.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn the_compose_stack_wires_service_prometheus_and_grafana() {
    let compose = yaml("docker/compose.yml");
    let services = &compose["services"];
    let service = &services["rotordiag"];
    assert_eq!(service["build"]["context"].as_str(), Some(".."));
    assert!(strings(&service["ports"]).contains(&"8080:8080".to_owned()));
    assert!(strings(&service["volumes"]).contains(&"rotordiag-data:/var/lib/rotordiag".to_owned()));
    assert!(
        compose["volumes"].get("rotordiag-data").is_some(),
        "the named volume is declared"
    );

    let prometheus = &services["prometheus"];
    assert!(
        strings(&prometheus["volumes"])
            .contains(&"./prometheus.yml:/etc/prometheus/prometheus.yml:ro".to_owned())
    );
    let config = yaml("docker/prometheus.yml");
    let job = &config["scrape_configs"][0];
    assert_eq!(job["metrics_path"].as_str(), Some("/metrics"));
    assert_eq!(
        strings(&job["static_configs"][0]["targets"]),
        ["rotordiag:8080"]
    );

    let grafana = &services["grafana"];
    let mounts = strings(&grafana["volumes"]);
    assert!(mounts.contains(&"./grafana/provisioning:/etc/grafana/provisioning:ro".to_owned()));
    assert!(mounts.contains(&"./grafana/dashboards:/var/lib/grafana/dashboards:ro".to_owned()));
    let datasource = yaml("docker/grafana/provisioning/datasources/prometheus.yml");
    assert_eq!(
        datasource["datasources"][0]["url"].as_str(),
        Some("http://prometheus:9090")
    );
    let provider = yaml("docker/grafana/provisioning/dashboards/rotordiag.yml");
    assert_eq!(
        provider["providers"][0]["options"]["path"].as_str(),
        Some("/var/lib/grafana/dashboards")
    );
}

/// Every `rotordiag_*` name in the dashboard's queries.
fn dashboard_metrics() -> Vec<String> {
    let dashboard: Value =
        serde_json::from_str(&read("docker/grafana/dashboards/rotordiag.json")).unwrap();
    let mut names = Vec::new();
    for panel in dashboard["panels"].as_array().unwrap() {
        assert_eq!(panel["datasource"]["uid"], "prometheus", "{panel}");
        for target in panel["targets"].as_array().unwrap() {
            let expr = target["expr"].as_str().unwrap();
            for (start, _) in expr.match_indices("rotordiag_") {
                let name: String = expr[start..]
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                names.push(name);
            }
        }
    }
    names.sort();
    names.dedup();
    names
}

#[tokio::test]
async fn every_metric_the_dashboard_queries_is_exported() {
    let names = dashboard_metrics();
    for wanted in [
        "rotordiag_http_requests_total",
        "rotordiag_http_request_duration_seconds_bucket",
        "rotordiag_jobs",
        "rotordiag_queue_depth",
        "rotordiag_simulated_seconds_total",
    ] {
        assert!(
            names.iter().any(|n| n == wanted),
            "the dashboard does not show {wanted}: {names:?}"
        );
    }
    let folder = std::env::temp_dir().join(format!("rotordiag-deploy-{}", std::process::id()));
    std::fs::create_dir_all(&folder).unwrap();
    let config =
        rotordiag::api::ServiceConfig::new("127.0.0.1:0".parse().unwrap(), folder.join("jobs.db"));
    let server = rotordiag::api::start(config).await.unwrap();
    let base = format!("http://{}", server.address);
    reqwest::get(format!("{base}/healthz")).await.unwrap();
    let exported = reqwest::get(format!("{base}/metrics"))
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    for name in &names {
        let found = exported.lines().any(|line| {
            !line.starts_with('#')
                && (line.starts_with(&format!("{name}{{")) || line.starts_with(&format!("{name} ")))
        });
        assert!(
            found,
            "the dashboard queries {name}, which /metrics does not export:\n{exported}"
        );
    }
    server.stop().await.unwrap();
    std::fs::remove_dir_all(folder).ok();
}

#[test]
fn the_dockerfile_keeps_its_promises() {
    let dockerfile = read("Dockerfile");
    for promise in [
        "ARG BUILDER_IMAGE=rust:1.95-slim-bookworm",
        "ARG RUNTIME_IMAGE=debian:bookworm-slim",
        "EXPOSE 8080",
        "ROTORDIAG_LISTEN=0.0.0.0:8080",
        "VOLUME [\"/var/lib/rotordiag\"]",
        "USER 10001:10001",
        "HEALTHCHECK",
        "\"rotordiag\", \"healthcheck\"",
    ] {
        assert!(
            dockerfile.contains(promise),
            "the Dockerfile lacks {promise:?}"
        );
    }
    let ignored = read(".dockerignore");
    assert!(ignored.lines().any(|l| l.trim() == "target/"));
    // The Rust image's version is the project's toolchain.
    let manifest = read("Cargo.toml");
    assert!(manifest.contains("rust-version = \"1.95\""));
}

//! The deployment files are right: the compose file, the Prometheus configuration and the
//! Grafana dashboard parse and point at each other, every metric the dashboard queries is one
//! the service's `/metrics` really exports, and the Dockerfile keeps its promises.

use std::path::Path;

use serde_json::Value;

use crate::api::TestServer;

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

/// Every `rotordiag_*` name in a query.
/// The replicas stack: every replica on the postgres service's database under a name of its
/// own, nginx and Prometheus pointing at exactly the replicas, the smoke test's override
/// naming only services the stack has.
#[test]
fn the_replicas_stack_points_nginx_and_prometheus_at_every_replica() {
    let mut compose = yaml("docker/compose.replicas.yml");
    compose.apply_merge().unwrap();
    let services = compose["services"].as_mapping().unwrap();
    let mut replicas: Vec<String> = Vec::new();
    let mut names = std::collections::HashSet::new();
    for (name, service) in services {
        let environment = &service["environment"];
        let Some(database) = environment["ROTORDIAG_DATABASE"].as_str() else {
            continue;
        };
        assert!(database.starts_with("postgres://") && database.contains("@postgres:5432/"));
        let replica = environment["ROTORDIAG_REPLICA_NAME"].as_str().unwrap();
        assert!(names.insert(replica.to_owned()), "{replica} named twice");
        replicas.push(format!("{}:8080", name.as_str().unwrap()));
    }
    replicas.sort();
    assert_eq!(replicas, ["rotordiag-1:8080", "rotordiag-2:8080"]);

    let nginx = read("docker/nginx.conf");
    let mut upstream: Vec<String> = nginx
        .lines()
        .filter_map(|l| l.trim().strip_prefix("server "))
        .filter(|l| !l.ends_with('{'))
        .map(|l| {
            l.split_whitespace()
                .next()
                .unwrap()
                .trim_end_matches(';')
                .to_owned()
        })
        .collect();
    upstream.sort();
    assert_eq!(upstream, replicas, "nginx balances over every replica");
    let balancer = &compose["services"]["balancer"];
    assert!(
        strings(&balancer["volumes"]).contains(&"./nginx.conf:/etc/nginx/nginx.conf:ro".to_owned())
    );

    let prometheus = yaml("docker/prometheus.replicas.yml");
    let mut targets = strings(&prometheus["scrape_configs"][0]["static_configs"][0]["targets"]);
    targets.sort();
    assert_eq!(targets, replicas, "Prometheus scrapes every replica");

    let local = yaml("docker/local/compose.override.yml");
    for (name, _) in local["services"].as_mapping().unwrap() {
        assert!(services.contains_key(name), "{name:?} is not in the stack");
    }
}

fn metric_names(expr: &str) -> Vec<String> {
    expr.match_indices("rotordiag_")
        .map(|(start, _)| {
            expr[start..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect()
        })
        .collect()
}

/// Every `rotordiag_*` name in a dashboard's queries.
fn dashboard_metrics(file: &str) -> Vec<String> {
    let dashboard: Value = serde_json::from_str(&read(file)).unwrap();
    let mut names = Vec::new();
    for panel in dashboard["panels"].as_array().unwrap() {
        assert_eq!(panel["datasource"]["uid"], "prometheus", "{panel}");
        for target in panel["targets"].as_array().unwrap() {
            names.extend(metric_names(target["expr"].as_str().unwrap()));
        }
    }
    names.sort();
    names.dedup();
    names
}

/// The machine-health dashboard and the alerting rules query only the machine gauges that
/// /metrics declares, every panel for the machine its selector picks.
#[tokio::test]
async fn the_machine_health_dashboard_and_the_alerts_query_declared_gauges() {
    let file = "docker/grafana/dashboards/machine-health.json";
    let dashboard: Value = serde_json::from_str(&read(file)).unwrap();
    assert_eq!(dashboard["title"], "Machine health");
    let selector = &dashboard["templating"]["list"][0];
    assert_eq!(selector["name"], "machine");
    let mut names = dashboard_metrics(file);
    names.extend(metric_names(selector["definition"].as_str().unwrap()));
    for panel in dashboard["panels"].as_array().unwrap() {
        for target in panel["targets"].as_array().unwrap() {
            let expr = target["expr"].as_str().unwrap();
            assert!(expr.contains("machine=\"$machine\""), "{expr}");
        }
    }
    let rules = yaml("docker/alerts.yml");
    for rule in rules["groups"][0]["rules"].as_sequence().unwrap() {
        names.extend(metric_names(rule["expr"].as_str().unwrap()));
    }
    for wanted in [
        "rotordiag_machine_rub_probability",
        "rotordiag_machine_contact_fraction",
        "rotordiag_machine_evidence",
        "rotordiag_machine_last_measurement_timestamp_seconds",
        "rotordiag_machine_mixed_line_amplitude_metres",
    ] {
        assert!(
            names.iter().any(|n| n == wanted),
            "{wanted} is not shown: {names:?}"
        );
    }
    let mut server = TestServer::start("gauges", |_| {}).await;
    let exported = server.metrics().await;
    for name in &names {
        assert!(
            exported.contains(&format!("# TYPE {name} gauge")),
            "{name} is not declared by /metrics:\n{exported}"
        );
    }
    server.stop().await;
}

#[tokio::test]
async fn every_metric_the_dashboard_queries_is_exported() {
    let names = dashboard_metrics("docker/grafana/dashboards/rotordiag.json");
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
    let mut server = TestServer::start("deploy", |_| {}).await;
    server.get("/healthz").await;
    let exported = server.metrics().await;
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
    server.stop().await;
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

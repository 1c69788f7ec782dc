# Prometheus of docker/compose.replicas.yml: every replica scraped on its own, so that the
# per-replica figures (requests, running jobs) stay apart; the queue depth and jobs by state
# are the shared store's, the same from each.
global:
  scrape_interval: 5s
  evaluation_interval: 5s

rule_files:
  - /etc/prometheus/alerts.yml

scrape_configs:
  - job_name: rotordiag
    metrics_path: /metrics
    static_configs:
      - targets: ["rotordiag-1:8080", "rotordiag-2:8080"]

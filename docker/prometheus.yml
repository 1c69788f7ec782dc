global:
  scrape_interval: 5s
  evaluation_interval: 5s

scrape_configs:
  - job_name: rotordiag
    metrics_path: /metrics
    static_configs:
      - targets: ["rotordiag:8080"]

# The service beside Prometheus and Grafana: docker compose -f docker/compose.yml up --build
# API page http://localhost:8080/docs, Prometheus http://localhost:9090,
# Grafana http://localhost:3000 (dashboards "rotordiag" and "Machine health", anonymous
# viewing on). Prometheus loads the alerting rules of alerts.yml.
name: rotordiag

services:
  rotordiag:
    build:
      context: ..
      dockerfile: Dockerfile
    image: rotordiag:latest
    ports:
      - "8080:8080"
    environment:
      ROTORDIAG_LOG_FORMAT: json
    volumes:
      - rotordiag-data:/var/lib/rotordiag
    restart: unless-stopped

  prometheus:
    image: prom/prometheus:v2.54.1
    command:
      - --config.file=/etc/prometheus/prometheus.yml
    ports:
      - "9090:9090"
    volumes:
      - ./prometheus.yml:/etc/prometheus/prometheus.yml:ro
      - ./alerts.yml:/etc/prometheus/alerts.yml:ro
    depends_on:
      - rotordiag

  grafana:
    image: grafana/grafana:11.2.0
    ports:
      - "3000:3000"
    environment:
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
    volumes:
      - ./grafana/provisioning:/etc/grafana/provisioning:ro
      - ./grafana/dashboards:/var/lib/grafana/dashboards:ro
    depends_on:
      - prometheus

volumes:
  rotordiag-data:

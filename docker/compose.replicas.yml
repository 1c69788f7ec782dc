# Replicas over one shared PostgreSQL, behind a load balancer:
#   docker compose -f docker/compose.replicas.yml up --build
# Ports are published on loopback; ROTORDIAG_BIND=0.0.0.0 publishes them on every interface
# (ROTORDIAG_PORT, PROMETHEUS_PORT and GRAFANA_PORT move them).
# The API through nginx on http://localhost:8080 (each job names the replica that ran it),
# Prometheus on http://localhost:9090 scraping every replica, Grafana on http://localhost:3000.
# The replicas share the job queue: a job submitted to one may run on the other, and a replica
# that dies leaves its running jobs to the other when their lease runs out (15 s).
name: rotordiag-replicas

x-replica: &replica
  build:
    context: ..
    dockerfile: Dockerfile
  image: rotordiag:latest
  environment: &replica-environment
    ROTORDIAG_LOG_FORMAT: json
    # The URL, password included, from the file a secret would mount in production.
    ROTORDIAG_DATABASE: postgres://rotordiag:rotordiag@postgres:5432/rotordiag
    ROTORDIAG_MAX_RUNNING: "2"
  depends_on:
    postgres:
      condition: service_healthy
  restart: unless-stopped

services:
  postgres:
    image: postgres:16-bookworm
    environment:
      POSTGRES_USER: rotordiag
      POSTGRES_PASSWORD: rotordiag
      POSTGRES_DB: rotordiag
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "rotordiag", "-d", "rotordiag"]
      interval: 2s
      timeout: 5s
      retries: 30
    restart: unless-stopped

  rotordiag-1:
    <<: *replica
    environment:
      <<: *replica-environment
      ROTORDIAG_REPLICA_NAME: rotordiag-1

  rotordiag-2:
    <<: *replica
    environment:
      <<: *replica-environment
      ROTORDIAG_REPLICA_NAME: rotordiag-2

  balancer:
    image: nginx:1.27-bookworm
    ports:
      - "${ROTORDIAG_BIND:-127.0.0.1}:${ROTORDIAG_PORT:-8080}:8080"
    volumes:
      - ./nginx.conf:/etc/nginx/nginx.conf:ro
    depends_on:
      - rotordiag-1
      - rotordiag-2
    restart: unless-stopped

  prometheus:
    image: prom/prometheus:v2.54.1
    command:
      - --config.file=/etc/prometheus/prometheus.yml
    ports:
      - "${ROTORDIAG_BIND:-127.0.0.1}:${PROMETHEUS_PORT:-9090}:9090"
    volumes:
      - ./prometheus.replicas.yml:/etc/prometheus/prometheus.yml:ro
      - ./alerts.yml:/etc/prometheus/alerts.yml:ro
    depends_on:
      - rotordiag-1
      - rotordiag-2

  grafana:
    image: grafana/grafana:11.2.0
    ports:
      - "${ROTORDIAG_BIND:-127.0.0.1}:${GRAFANA_PORT:-3000}:3000"
    environment:
      GF_AUTH_ANONYMOUS_ENABLED: "true"
      GF_AUTH_ANONYMOUS_ORG_ROLE: Viewer
    volumes:
      - ./grafana/provisioning:/etc/grafana/provisioning:ro
      - ./grafana/dashboards:/var/lib/grafana/dashboards:ro
    depends_on:
      - prometheus

volumes:
  postgres-data:

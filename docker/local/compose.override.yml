# docker/compose.replicas.yml on the images docker/smoke-test.sh makes locally (no registry
# is reachable there). Grafana has no Debian package, so the smoke test leaves it out.
services:
  postgres:
    image: localhost/rotordiag-postgres:smoke
  rotordiag-1:
    image: localhost/rotordiag:smoke
  rotordiag-2:
    image: localhost/rotordiag:smoke
  balancer:
    image: localhost/rotordiag-nginx:smoke
  prometheus:
    image: localhost/rotordiag-prometheus:smoke

apiVersion: 1
providers:
  - name: rotordiag
    folder: ""
    type: file
    options:
      path: /var/lib/grafana/dashboards

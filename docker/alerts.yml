# Alerting rules on the machines' health (GET /metrics, rotordiag_machine_*), loaded by the
# compose Prometheus and checked in CI with `promtool check rules` and `promtool test rules`
# (docker/alerts.test.yml).
groups:
  - name: rotordiag-machines
    rules:
      - alert: MachineRubProbabilityHigh
        expr: rotordiag_machine_rub_probability > 0.5
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.machine }} {{ $labels.sensor }}: rub-impact likely"
          description: >-
            The model-based probability of rub on {{ $labels.machine }} at sensor
            {{ $labels.sensor }} has been {{ $value | humanizePercentage }} (above 50%) for 10
            minutes. See GET /v1/machines/{id}/health for the trend and the evidence lines.
      - alert: MachineMeasurementStale
        expr: time() - rotordiag_machine_last_measurement_timestamp_seconds > 86400
        for: 30m
        labels:
          severity: info
        annotations:
          summary: "{{ $labels.machine }} {{ $labels.sensor }}: no measurement for a day"
          description: >-
            The latest measurement of {{ $labels.machine }} at sensor {{ $labels.sensor }} was
            taken {{ $value | humanizeDuration }} ago.

# Alerting rules on the machines' health (GET /metrics, rotordiag_machine_*), loaded by the
# compose Prometheus and checked in CI with `promtool check rules` and `promtool test rules`
# (docker/alerts.test.yml).
groups:
  - name: rotordiag-machines
    rules:
      - alert: MachineRubEvidence
        expr: rotordiag_machine_evidence == 2
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.machine }} {{ $labels.sensor }}: rub-impact found"
          description: >-
            The sequential test over the latest measurements of {{ $labels.machine }} at
            sensor {{ $labels.sensor }} at one operating point reads rub (at most 1% of
            healthy machines do within ten measurements). See GET /v1/machines/{id}/health
            for its evidence, the trend and the evidence lines.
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

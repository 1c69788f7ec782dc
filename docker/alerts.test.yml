# Unit tests of docker/alerts.yml: `promtool test rules docker/alerts.test.yml`.
rule_files:
  - alerts.yml
evaluation_interval: 1m
tests:
  # A machine whose probability rises past 0.5 and stays: the alert fires after 10 minutes
  # above, not before; a healthy machine beside it never does.
  - interval: 1m
    input_series:
      - series: 'rotordiag_machine_rub_probability{machine="rig-7",sensor="7y"}'
        values: "0.05 0.1 0.2 0.7 0.8x20"
      - series: 'rotordiag_machine_rub_probability{machine="rig-3",sensor="7y"}'
        values: "0.05x25"
    alert_rule_test:
      - eval_time: 10m
        alertname: MachineRubProbabilityHigh
        exp_alerts: []
      - eval_time: 14m
        alertname: MachineRubProbabilityHigh
        exp_alerts:
          - exp_labels:
              severity: warning
              machine: rig-7
              sensor: 7y
            exp_annotations:
              summary: "rig-7 7y: rub-impact likely"
              description: "The model-based probability of rub on rig-7 at sensor 7y has been 80% (above 50%) for 10 minutes. See GET /v1/machines/{id}/health for the trend and the evidence lines."
  # The last measurement two days old: stale after its 30 minutes.
  - interval: 1m
    input_series:
      - series: 'rotordiag_machine_last_measurement_timestamp_seconds{machine="rig-7",sensor="7y"}'
        values: "-172800x60"
    alert_rule_test:
      - eval_time: 20m
        alertname: MachineMeasurementStale
        exp_alerts: []
      - eval_time: 45m
        alertname: MachineMeasurementStale
        exp_alerts:
          - exp_labels:
              severity: info
              machine: rig-7
              sensor: 7y
            exp_annotations:
              summary: "rig-7 7y: no measurement for a day"
              description: "The latest measurement of rig-7 at sensor 7y was taken 2d 0h 45m 0s ago."

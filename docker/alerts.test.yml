# Unit tests of docker/alerts.yml: `promtool test rules docker/alerts.test.yml`.
rule_files:
  - alerts.yml
evaluation_interval: 1m
tests:
  # A machine whose evidence turns to rub and stays: the alert fires after 5 minutes of it,
  # not before; a marginal machine beside it never does.
  - interval: 1m
    input_series:
      - series: 'rotordiag_machine_evidence{machine="rig-7",sensor="7y"}'
        values: "0 0 1 2x20"
      - series: 'rotordiag_machine_evidence{machine="rig-3",sensor="7y"}'
        values: "1x25"
    alert_rule_test:
      - eval_time: 5m
        alertname: MachineRubEvidence
        exp_alerts: []
      - eval_time: 10m
        alertname: MachineRubEvidence
        exp_alerts:
          - exp_labels:
              severity: warning
              machine: rig-7
              sensor: 7y
            exp_annotations:
              summary: "rig-7 7y: rub-impact found"
              description: "The sequential test over the latest measurements of rig-7 at sensor 7y at one operating point reads rub (at most 1% of healthy machines do within ten measurements). See GET /v1/machines/{id}/health for its evidence, the trend and the evidence lines."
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

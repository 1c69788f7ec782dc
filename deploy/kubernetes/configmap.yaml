# Settings of every replica (each is a ROTORDIAG_* variable; `rotordiag serve --help` lists
# them all, with their defaults).
apiVersion: v1
kind: ConfigMap
metadata:
  name: rotordiag
  labels:
    app.kubernetes.io/name: rotordiag
data:
  ROTORDIAG_LOG_FORMAT: json
  ROTORDIAG_MAX_RUNNING: "2"
  ROTORDIAG_LEASE_SECONDS: "15"
  ROTORDIAG_SHUTDOWN_GRACE: "10"

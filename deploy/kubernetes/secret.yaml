# The database URL, password included. Replace the value (or create the Secret from your
# secret store): kubectl create secret generic rotordiag-database --from-literal=url=postgres://…
apiVersion: v1
kind: Secret
metadata:
  name: rotordiag-database
  labels:
    app.kubernetes.io/name: rotordiag
type: Opaque
stringData:
  url: postgres://rotordiag:change-me@postgres:5432/rotordiag

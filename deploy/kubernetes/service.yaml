apiVersion: v1
kind: Service
metadata:
  name: rotordiag
  labels:
    app.kubernetes.io/name: rotordiag
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: rotordiag
  ports:
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP

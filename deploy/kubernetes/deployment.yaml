# Stateless replicas over the shared PostgreSQL store. A replica stopped by Kubernetes
# (SIGTERM) puts its running jobs back in the queue within its shutdown grace; one that dies
# leaves them to another replica when their lease runs out.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: rotordiag
  labels:
    app.kubernetes.io/name: rotordiag
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: rotordiag
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: rotordiag
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "8080"
        prometheus.io/path: /metrics
    spec:
      # More than the service's shutdown grace (10 s) plus the load balancer's drain.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: rotordiag
          image: rotordiag:latest
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
          env:
            - name: ROTORDIAG_LISTEN
              value: 0.0.0.0:8080
            - name: ROTORDIAG_DATABASE
              valueFrom:
                secretKeyRef:
                  name: rotordiag-database
                  key: url
            # The pod's name names the replica in the jobs it runs.
            - name: ROTORDIAG_REPLICA_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          envFrom:
            - configMapRef:
                name: rotordiag
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 2
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 5
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
            limits:
              cpu: "2"
              memory: 2Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: tmp
          emptyDir: {}

# The service: 3 replicas behind a Service, scaled on CPU, at most one
# replica down in a voluntary disruption. Settings come from the ConfigMap as
# SWATCH_* variables (see docs/api.md, "Service configuration"). Health,
# readiness and metrics are on their own port (SWATCH_ADMIN_ADDR, "admin"),
# which the Service does not expose: probes and the Prometheus scrape reach
# the pod directly, and a public listener full of clients cannot fail them.
# The memory
# budget (SWATCH_MAX_MEMORY) is 1 GiB of the 1.5 GiB limit: the rest is the
# process itself, responses being written, and the estimate's slack.
apiVersion: v1
kind: ConfigMap
metadata:
  name: swatch
  labels:
    app.kubernetes.io/name: swatch
data:
  SWATCH_ADDR: "0.0.0.0:8080"
  SWATCH_ADMIN_ADDR: "0.0.0.0:9090"
  SWATCH_MAX_MEMORY: "1GiB"
  SWATCH_CONCURRENCY: "0"
  SWATCH_QUEUE_DEPTH: "64"
  SWATCH_TIMEOUT_MS: "10000"
  SWATCH_HEADER_TIMEOUT_MS: "10000"
  SWATCH_IDLE_TIMEOUT_MS: "60000"
  SWATCH_LOG_FORMAT: "json"
  RUST_LOG: "info"
  # glibc: two heaps, not 8 per core (see the Dockerfile; soak figures there).
  MALLOC_ARENA_MAX: "2"
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: swatch
  labels:
    app.kubernetes.io/name: swatch
spec:
  replicas: 3
  selector:
    matchLabels:
      app.kubernetes.io/name: swatch
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: swatch
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9090"
        prometheus.io/path: /metrics
    spec:
      # SIGTERM: the service stops accepting and finishes in-flight renders
      # (each within --timeout-ms).
      terminationGracePeriodSeconds: 20
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: swatch
          image: swatch:0.1.0
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
            - name: admin
              containerPort: 9090
          envFrom:
            - configMapRef:
                name: swatch
          resources:
            requests:
              cpu: "2"
              memory: 1536Mi
            limits:
              memory: 1536Mi
          # Ready: the render pool runs a job within 1 s and the queue has room.
          readinessProbe:
            httpGet:
              path: /readyz
              port: admin
            periodSeconds: 5
            timeoutSeconds: 3
          livenessProbe:
            httpGet:
              path: /healthz
              port: admin
            initialDelaySeconds: 5
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          securityContext:
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
---
apiVersion: v1
kind: Service
metadata:
  name: swatch
  labels:
    app.kubernetes.io/name: swatch
spec:
  selector:
    app.kubernetes.io/name: swatch
  ports:
    - name: http
      port: 80
      targetPort: http
---
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: swatch
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: swatch
  minReplicas: 3
  maxReplicas: 12
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: swatch
spec:
  maxUnavailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: swatch

# One fcmi-server with its store on a persistent volume. Probes use gRPC health checking on the
# plaintext health-only port, which keeps working when the API takes TLS and tokens.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: fcmi
  labels: {app: fcmi}
spec:
  serviceName: fcmi-pods
  replicas: 1
  selector:
    matchLabels: {app: fcmi}
  template:
    metadata:
      labels: {app: fcmi}
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        fsGroup: 10001
      containers:
        - name: fcmi-server
          image: fcmi:latest
          imagePullPolicy: IfNotPresent
          env:
            - {name: FCMI_LISTEN, value: "0.0.0.0:50051"}
            - {name: FCMI_DATA_DIR, value: /data}
            - {name: FCMI_METRICS, value: "0.0.0.0:9090"}
            - {name: FCMI_HEALTH_LISTEN, value: "0.0.0.0:50052"}
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9090}
            - {name: health, containerPort: 50052}
          volumeMounts:
            - {name: data, mountPath: /data}
          startupProbe:
            grpc: {port: 50052}
            periodSeconds: 5
            failureThreshold: 60     # restoring a large store recomputes its surfaces
          livenessProbe:
            grpc: {port: 50052}
            periodSeconds: 10
          readinessProbe:
            grpc: {port: 50052}
            periodSeconds: 5
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {memory: 8Gi}
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: {storage: 10Gi}

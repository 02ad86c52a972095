# One fcmi-server with its store on a persistent volume; probes use gRPC health checking.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: fcmi
  labels: {app: fcmi}
spec:
  serviceName: fcmi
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
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9090}
          volumeMounts:
            - {name: data, mountPath: /data}
          startupProbe:
            grpc: {port: 50051}
            periodSeconds: 5
            failureThreshold: 60     # restoring a large store recomputes its surfaces
          livenessProbe:
            grpc: {port: 50051}
            periodSeconds: 10
          readinessProbe:
            grpc: {port: 50051}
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

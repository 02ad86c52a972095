apiVersion: v1
kind: Service
metadata:
  name: fcmi
  labels: {app: fcmi}
spec:
  selector: {app: fcmi}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
    - {name: metrics, port: 9090, targetPort: metrics}

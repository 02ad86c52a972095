# The headless Service the StatefulSet names: it gives the pod its stable DNS name
# (fcmi-0.fcmi-pods). Clients use the ClusterIP Service in service.yaml.
apiVersion: v1
kind: Service
metadata:
  name: fcmi-pods
  labels: {app: fcmi}
spec:
  clusterIP: None
  selector: {app: fcmi}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}

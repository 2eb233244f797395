# The address workers and clients use: a ClusterIP Service (a stable virtual
# IP). With one learner there is nothing to load-balance, which is the usual
# reason to pick a headless Service for gRPC; the virtual IP instead survives
# the server pod being rescheduled with a new pod IP, so a worker's gRPC
# channel reconnects to the same address without depending on DNS re-resolution
# or DNS caching. Only ready pods (gRPC health SERVING) receive traffic.
apiVersion: v1
kind: Service
metadata:
  name: e2eaff-server
  labels:
    app.kubernetes.io/name: e2eaff-server
  # For annotation-driven Prometheus setups. /metrics needs the bearer token
  # (the Secret e2eaff-token), which such scrape configs must be given; the
  # ServiceMonitor of components/monitoring carries it.
  annotations:
    prometheus.io/scrape: "true"
    prometheus.io/port: "8080"
    prometheus.io/path: /metrics
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: e2eaff-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP
      appProtocol: grpc
    # Dashboard, JSON API and /metrics (kubectl port-forward svc/e2eaff-server 8080).
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
      appProtocol: http
---
# The governing Service the StatefulSet requires for its pods' stable DNS
# names (e2eaff-server-0.e2eaff-server-pods); not used by workers.
apiVersion: v1
kind: Service
metadata:
  name: e2eaff-server-pods
  labels:
    app.kubernetes.io/name: e2eaff-server
spec:
  clusterIP: None
  selector:
    app.kubernetes.io/name: e2eaff-server
  ports:
    - name: grpc
      port: 50051
      targetPort: grpc
      protocol: TCP

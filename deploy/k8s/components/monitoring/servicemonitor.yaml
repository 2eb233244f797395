apiVersion: monitoring.coreos.com/v1
kind: ServiceMonitor
metadata:
  name: e2eaff-server
  labels:
    app.kubernetes.io/name: e2eaff-server
spec:
  selector:
    matchLabels:
      app.kubernetes.io/name: e2eaff-server
  endpoints:
    - port: http
      path: /metrics
      interval: 15s
      scrapeTimeout: 10s
      authorization:
        type: Bearer
        credentials:
          name: e2eaff-token
          key: token

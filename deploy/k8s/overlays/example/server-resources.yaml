apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: e2eaff-server
spec:
  template:
    spec:
      containers:
        - name: server
          resources:
            requests:
              cpu: "8"
              memory: 24Gi
            limits:
              cpu: "16"
              memory: 32Gi
  # A StatefulSet's volumeClaimTemplates are immutable once created: pick the
  # size (and storageClassName, if not the cluster default) before the first
  # apply.
  volumeClaimTemplates:
    - metadata:
        name: run
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 50Gi

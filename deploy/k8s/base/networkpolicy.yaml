# Only pods of this namespace (workers, e2eaffctl jobs) reach the learner's
# gRPC port; workers accept no connections at all (they only dial out).
# Kubelet probes come from the node and are allowed by common CNIs. Clients in
# other namespaces need an extra `from:` entry (namespaceSelector) in an
# overlay. Without a NetworkPolicy-enforcing CNI these objects have no effect.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: e2eaff-server
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: e2eaff-server
  policyTypes: ["Ingress"]
  ingress:
    - from:
        - podSelector: {}
      ports:
        - protocol: TCP
          port: 50051
        # The dashboard and /metrics; a Prometheus in another namespace needs
        # a namespaceSelector entry (components/monitoring adds one).
        - protocol: TCP
          port: 8080
---
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: e2eaff-worker
spec:
  podSelector:
    matchLabels:
      app.kubernetes.io/name: e2eaff-worker
  policyTypes: ["Ingress"]
  ingress: []

# Component: Prometheus Operator scraping of the learner's /metrics.
#
# Adds a ServiceMonitor (monitoring.coreos.com/v1: the Prometheus Operator's
# CRD must be installed) that scrapes the e2eaff-server Service's "http" port
# every 15 s with the run's bearer token (the Secret e2eaff-token, key
# "token"), and lets pods of the namespace labelled
# kubernetes.io/metadata.name=monitoring reach that port. Metric names and
# meanings: docs/DASHBOARD.md. Use it from an overlay:
#   components:
#     - ../../components/monitoring
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component

resources:
  - servicemonitor.yaml

patches:
  - target:
      kind: NetworkPolicy
      name: e2eaff-server
    patch: |-
      - op: add
        path: /spec/ingress/-
        value:
          from:
            - namespaceSelector:
                matchLabels:
                  kubernetes.io/metadata.name: monitoring
          ports:
            - protocol: TCP
              port: 8080

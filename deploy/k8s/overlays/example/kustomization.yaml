# Example overlay: a namespace of its own, 8 workers, bigger learner.
#   kubectl create namespace e2eaff
#   kubectl -n e2eaff create secret generic e2eaff-token \
#     --from-literal=token="$(openssl rand -hex 32)"
#   kubectl apply -k deploy/k8s/overlays/example
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

namespace: e2eaff

resources:
  - ../../base

# The scale knob: simulation workers.
replicas:
  - name: e2eaff-worker
    count: 8

images:
  - name: e2eaff
    newName: registry.example.org/e2eaff
    newTag: "0.1.0"

patches:
  - path: server-resources.yaml
  - path: worker-resources.yaml

# Prometheus Operator scraping of /metrics (needs the operator's CRDs).
components:
  - ../../components/monitoring

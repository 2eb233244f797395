# e2eaff on Kubernetes: the base.
#
# One learner (e2eaff-server) as a StatefulSet of exactly one replica with a
# persistent volume for its run directory (checkpoints), a ClusterIP Service
# for its gRPC port, and stateless sim_worker pods as a Deployment whose
# replica count is the scale knob. See deploy/README.md.
#
# Not generated here: the Secret "e2eaff-token" (key "token"), the bearer token
# shared by server and workers. Create it once per namespace, e.g.
#   kubectl create secret generic e2eaff-token \
#     --from-literal=token="$(openssl rand -hex 32)"
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

labels:
  - pairs:
      app.kubernetes.io/part-of: e2eaff
    includeSelectors: false

resources:
  - server-service.yaml
  - server-statefulset.yaml
  - worker-deployment.yaml
  - networkpolicy.yaml

configMapGenerator:
  # The learner configuration, mounted at /etc/e2eaff/config/e2eaff.json.
  - name: e2eaff-config
    files:
      - e2eaff.json
  # What workers need to find the server (and nothing else).
  - name: e2eaff-worker
    envs:
      - worker.env

images:
  - name: e2eaff
    newName: e2eaff
    newTag: latest

# Example overlay: the learner on a GPU node. Needs an image built against a
# CUDA-enabled LibTorch (Debian's libtorch is CPU-only; see deploy/README.md,
# "GPU learner"), the NVIDIA device plugin on the cluster, and the learner's
# "device" set to "cuda" in the configuration below.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

namespace: e2eaff

resources:
  - ../../base

replicas:
  - name: e2eaff-worker
    count: 8

images:
  - name: e2eaff
    newName: registry.example.org/e2eaff
    newTag: "0.1.0-cuda"

configMapGenerator:
  - name: e2eaff-config
    behavior: replace
    files:
      - e2eaff.json

patches:
  - path: server-gpu.yaml

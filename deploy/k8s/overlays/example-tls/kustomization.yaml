# The example overlay with TLS on the learner's port (components/tls).
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization

resources:
  - ../example

components:
  - ../../components/tls

# Component: TLS on the learner's gRPC port.
#
# Needs a Secret "e2eaff-tls" with keys tls.crt, tls.key (the server's
# certificate and key; its subjectAltName must include the name workers dial,
# e.g. DNS:e2eaff-server and DNS:e2eaff-server.<namespace>.svc) and ca.crt
# (the CA that signed it), e.g.
#   kubectl create secret generic e2eaff-tls --from-file=tls.crt=server.crt \
#     --from-file=tls.key=server.key --from-file=ca.crt=ca.crt
#
# Kubernetes' built-in gRPC probes speak plaintext and cannot be pointed at a
# TLS port, so this component replaces them with TCP probes on the same port.
apiVersion: kustomize.config.k8s.io/v1alpha1
kind: Component

patches:
  - target:
      kind: StatefulSet
      name: e2eaff-server
    patch: |-
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-cert
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: /etc/e2eaff/tls/tls.crt
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-key
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: /etc/e2eaff/tls/tls.key
      - op: add
        path: /spec/template/spec/containers/0/volumeMounts/-
        value: {name: tls, mountPath: /etc/e2eaff/tls, readOnly: true}
      - op: add
        path: /spec/template/spec/volumes/-
        value:
          name: tls
          secret:
            secretName: e2eaff-tls
            defaultMode: 0440
            items:
              - {key: tls.crt, path: tls.crt}
              - {key: tls.key, path: tls.key}
      - op: replace
        path: /spec/template/spec/containers/0/startupProbe
        value: {tcpSocket: {port: 50051}, periodSeconds: 5, timeoutSeconds: 3, failureThreshold: 60}
      - op: replace
        path: /spec/template/spec/containers/0/readinessProbe
        value: {tcpSocket: {port: 50051}, periodSeconds: 10, timeoutSeconds: 3, failureThreshold: 3}
      - op: replace
        path: /spec/template/spec/containers/0/livenessProbe
        value: {tcpSocket: {port: 50051}, periodSeconds: 20, timeoutSeconds: 5, failureThreshold: 6}
  - target:
      kind: Deployment
      name: e2eaff-worker
    patch: |-
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: --tls-ca
      - op: add
        path: /spec/template/spec/containers/0/args/-
        value: /etc/e2eaff/tls/ca.crt
      - op: add
        path: /spec/template/spec/containers/0/volumeMounts/-
        value: {name: tls, mountPath: /etc/e2eaff/tls, readOnly: true}
      - op: add
        path: /spec/template/spec/volumes/-
        value:
          name: tls
          secret:
            secretName: e2eaff-tls
            defaultMode: 0444
            items:
              - {key: ca.crt, path: ca.crt}

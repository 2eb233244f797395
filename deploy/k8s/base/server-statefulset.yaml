# The learner: one stateful process that owns all learning state. Exactly one
# replica (two learners would train two diverging models on one volume).
# Its run directory is a persistent volume; on start it resumes from the
# newest valid checkpoint there, and on SIGTERM it checkpoints and exits,
# hence the long termination grace period.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: e2eaff-server
  labels:
    app.kubernetes.io/name: e2eaff-server
    app.kubernetes.io/component: learner
spec:
  replicas: 1
  serviceName: e2eaff-server-pods
  podManagementPolicy: OrderedReady
  updateStrategy:
    type: RollingUpdate
  selector:
    matchLabels:
      app.kubernetes.io/name: e2eaff-server
  template:
    metadata:
      labels:
        app.kubernetes.io/name: e2eaff-server
        app.kubernetes.io/component: learner
    spec:
      terminationGracePeriodSeconds: 300
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        fsGroupChangePolicy: OnRootMismatch
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: server
          image: e2eaff
          imagePullPolicy: IfNotPresent
          command: ["/opt/e2eaff/bin/e2eaff-server"]
          args:
            - --config
            - /etc/e2eaff/config/e2eaff.json
            - --run-dir
            - /var/lib/e2eaff/run
            # In-cluster the server must listen on all interfaces (its own
            # default is 127.0.0.1:50051, unreachable from other pods).
            - --listen
            - 0.0.0.0:50051
            - --token-file
            - /etc/e2eaff/token/token
            # The dashboard, its JSON API and /metrics (Prometheus), guarded
            # by the same token (docs/DASHBOARD.md).
            - --http
            - 0.0.0.0:8080
          ports:
            - name: grpc
              containerPort: 50051
              protocol: TCP
            - name: http
              containerPort: 8080
              protocol: TCP
          env:
            # LibTorch and OpenBLAS size their thread pools from the host's
            # core count, not the container's CPU limit; pin them to it.
            - name: OMP_NUM_THREADS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
                  divisor: "1"
            - name: OPENBLAS_NUM_THREADS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
                  divisor: "1"
          resources:
            requests:
              cpu: "4"
              memory: 8Gi
              ephemeral-storage: 1Gi
            limits:
              cpu: "8"
              memory: 16Gi
              ephemeral-storage: 2Gi
          # Native gRPC probes (grpc.health.v1.Health/Check, service ""):
          # plaintext and without metadata, so the server's Health service
          # must answer without the bearer token. With TLS on this port use
          # the components/tls component, which switches them to tcpSocket.
          startupProbe:
            # Resuming a large checkpoint (networks, optimisers, contact
            # buffers) may take minutes: up to 60 x 5 s before liveness starts.
            grpc:
              port: 50051
            periodSeconds: 5
            timeoutSeconds: 3
            failureThreshold: 60
          readinessProbe:
            grpc:
              port: 50051
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          livenessProbe:
            grpc:
              port: 50051
            periodSeconds: 20
            timeoutSeconds: 5
            failureThreshold: 6
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            privileged: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: run
              mountPath: /var/lib/e2eaff/run
            - name: config
              mountPath: /etc/e2eaff/config
              readOnly: true
            - name: token
              mountPath: /etc/e2eaff/token
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: config
          configMap:
            name: e2eaff-config
        - name: token
          secret:
            secretName: e2eaff-token
            defaultMode: 0440
            items:
              - key: token
                path: token
        - name: tmp
          emptyDir:
            sizeLimit: 1Gi
  volumeClaimTemplates:
    - metadata:
        name: run
        labels:
          app.kubernetes.io/name: e2eaff-server
      spec:
        accessModes: ["ReadWriteOnce"]
        resources:
          requests:
            storage: 20Gi
  persistentVolumeClaimRetentionPolicy:
    whenDeleted: Retain
    whenScaled: Retain

# Stateless simulation workers: physics only, no learning state, no shared
# volume. The replica count is the scale knob (kubectl scale deployment
# e2eaff-worker --replicas=N, or an overlay). A worker killed mid-iteration
# loses only its in-flight steps; workers re-join a restarted server by
# themselves.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: e2eaff-worker
  labels:
    app.kubernetes.io/name: e2eaff-worker
    app.kubernetes.io/component: sim-worker
spec:
  replicas: 2
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 25%
      maxSurge: 25%
  selector:
    matchLabels:
      app.kubernetes.io/name: e2eaff-worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: e2eaff-worker
        app.kubernetes.io/component: sim-worker
    spec:
      terminationGracePeriodSeconds: 30
      automountServiceAccountToken: false
      enableServiceLinks: false
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        # Group owner of the mounted token file (mode 0440).
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: worker
          image: e2eaff
          imagePullPolicy: IfNotPresent
          command: ["/opt/e2eaff/bin/sim_worker"]
          # $(VAR) is expanded by Kubernetes from the env below.
          args:
            - --server
            - $(E2EAFF_SERVER)
            - --token-file
            - /etc/e2eaff/token/token
            - --threads
            - $(E2EAFF_THREADS)
            - --cache-dir
            - /var/cache/e2eaff
            - --name
            - $(POD_NAME)
          env:
            # The server address (host:port) from the ConfigMap.
            - name: E2EAFF_SERVER
              valueFrom:
                configMapKeyRef:
                  name: e2eaff-worker
                  key: E2EAFF_SERVER
            # One simulation thread per CPU of the limit (rounded up).
            - name: E2EAFF_THREADS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
                  divisor: "1"
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
              ephemeral-storage: 512Mi
            limits:
              cpu: "2"
              memory: 2Gi
              ephemeral-storage: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            privileged: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: token
              mountPath: /etc/e2eaff/token
              readOnly: true
            - name: cache
              mountPath: /var/cache/e2eaff
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: token
          secret:
            secretName: e2eaff-token
            defaultMode: 0440
            items:
              - key: token
                path: token
        # Object assets fetched from the server (content-addressed); losing
        # it only costs a re-fetch.
        - name: cache
          emptyDir:
            sizeLimit: 512Mi
        - name: tmp
          emptyDir:
            sizeLimit: 256Mi

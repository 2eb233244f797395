apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: e2eaff-server
spec:
  template:
    spec:
      # Adjust to how your cluster labels and taints its GPU nodes.
      nodeSelector:
        nvidia.com/gpu.present: "true"
      tolerations:
        - key: nvidia.com/gpu
          operator: Exists
          effect: NoSchedule
      containers:
        - name: server
          env:
            # The CUDA runtime's kernel cache; /tmp is the writable emptyDir
            # under the read-only root file system.
            - name: CUDA_CACHE_PATH
              value: /tmp/cuda-cache
          resources:
            requests:
              cpu: "8"
              memory: 32Gi
            limits:
              cpu: "8"
              memory: 32Gi
              nvidia.com/gpu: 1

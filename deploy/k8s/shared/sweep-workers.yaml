# A batch of workers for a large sweep: an Indexed Job of `granflow worker` pods on
# the shared store. Each claims and runs points until no job is queued or running,
# then exits 0; a pod that dies loses its lease, and another worker (or a replica of
# granflow.yaml) reclaims its point. Submit the sweep first (POST /v1/sweeps), then:
#   kubectl apply -f deploy/k8s/shared/sweep-workers.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: granflow-sweep-workers
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimit: 16
  template:
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: worker
          image: granflow:0.1.0
          args: [worker, --exit-when-empty, --lease-seconds, "15"]
          env:
            - name: GRANFLOW_STORE
              valueFrom:
                secretKeyRef: {name: granflow-store, key: dsn}
          resources:
            requests: {cpu: "2", memory: 1Gi}
            limits: {memory: 8Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: tmp, mountPath: /tmp}
      volumes:
        - name: tmp
          emptyDir: {}

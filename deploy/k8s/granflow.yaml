# granflow on Kubernetes: one replica (the job store is one SQLite database on one
# volume, so Recreate, never two pods at once), probes on /healthz, the bearer token
# from a Secret.   kubectl apply -f deploy/k8s/granflow.yaml
apiVersion: v1
kind: Secret
metadata:
  name: granflow-token
type: Opaque
stringData:
  token: change-me   # replace before applying, e.g. with `openssl rand -hex 32`
---
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: granflow-data
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 20Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: granflow
  labels: {app: granflow}
spec:
  replicas: 1
  strategy: {type: Recreate}
  selector:
    matchLabels: {app: granflow}
  template:
    metadata:
      labels: {app: granflow}
    spec:
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      # SIGTERM re-queues the running jobs; the solvers stop within a second
      terminationGracePeriodSeconds: 30
      containers:
        - name: granflow
          image: granflow:0.1.0
          args: [serve, --http, "0.0.0.0:8080", --grpc, "0.0.0.0:50051", --data, /data]
          env:
            - name: GRANFLOW_TOKEN
              valueFrom:
                secretKeyRef: {name: granflow-token, key: token}
          ports:
            - {name: http, containerPort: 8080}
            - {name: grpc, containerPort: 50051}
          readinessProbe:
            httpGet: {path: /healthz, port: http}
            periodSeconds: 5
          livenessProbe:
            httpGet: {path: /healthz, port: http}
            initialDelaySeconds: 5
            periodSeconds: 10
            failureThreshold: 3
          resources:
            # one worker thread per core runs the solver
            requests: {cpu: "2", memory: 1Gi}
            limits: {memory: 8Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: data, mountPath: /data}
            - {name: tmp, mountPath: /tmp}   # SQLite's temporary files; the root is read-only
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: granflow-data}
        - name: tmp
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: granflow
spec:
  selector: {app: granflow}
  ports:
    - {name: http, port: 8080, targetPort: http}
    - {name: grpc, port: 50051, targetPort: grpc, appProtocol: grpc}

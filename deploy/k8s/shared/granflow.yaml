# Several granflow servers on one PostgreSQL behind one Service: any replica accepts
# a job, runs it (claimed under a lease it renews), streams it and serves its
# results; a replica that dies loses its leases and another reclaims its jobs after
# --lease-seconds. Rolling updates are safe: SIGTERM puts running jobs back.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: granflow
  labels: {app: granflow}
spec:
  replicas: 3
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
      terminationGracePeriodSeconds: 30
      containers:
        - name: granflow
          image: granflow:0.1.0
          args: [serve, --http, "0.0.0.0:8080", --grpc, "0.0.0.0:50051", --lease-seconds, "15"]
          env:
            - name: GRANFLOW_STORE
              valueFrom:
                secretKeyRef: {name: granflow-store, key: dsn}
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
            requests: {cpu: "2", memory: 1Gi}
            limits: {memory: 8Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: tmp, mountPath: /tmp}   # a run's files until they are kept in the database
      volumes:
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

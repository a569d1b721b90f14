# A PostgreSQL for trials: one pod, its data on a volume. For production use a
# managed or operated database and give its DSN in store.yaml instead.
apiVersion: v1
kind: Secret
metadata:
  name: granflow-postgres
type: Opaque
stringData:
  password: change-me   # the same password as in store.yaml's DSN
---
apiVersion: v1
kind: Service
metadata:
  name: granflow-postgres
spec:
  selector: {app: granflow-postgres}
  ports:
    - {name: postgres, port: 5432, targetPort: postgres}
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: granflow-postgres
spec:
  serviceName: granflow-postgres
  replicas: 1
  selector:
    matchLabels: {app: granflow-postgres}
  template:
    metadata:
      labels: {app: granflow-postgres}
    spec:
      containers:
        - name: postgres
          image: postgres:15
          env:
            - {name: POSTGRES_USER, value: granflow}
            - {name: POSTGRES_DB, value: granflow}
            - name: POSTGRES_PASSWORD
              valueFrom:
                secretKeyRef: {name: granflow-postgres, key: password}
            - {name: PGDATA, value: /var/lib/postgresql/data/pgdata}
          ports:
            - {name: postgres, containerPort: 5432}
          readinessProbe:
            exec: {command: [pg_isready, -U, granflow, -d, granflow]}
            periodSeconds: 5
          resources:
            requests: {cpu: 500m, memory: 512Mi}
          volumeMounts:
            - {name: data, mountPath: /var/lib/postgresql/data}
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests:
            storage: 20Gi

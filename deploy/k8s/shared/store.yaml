# The shared store's DSN (granflow reads GRANFLOW_STORE). For an external PostgreSQL
# put its DSN here and skip postgres-trial.yaml; for a trial, apply that file too.
#   kubectl apply -f deploy/k8s/shared/
apiVersion: v1
kind: Secret
metadata:
  name: granflow-store
type: Opaque
stringData:
  # postgres://USER:PASSWORD@HOST:5432/DATABASE?sslmode=disable
  dsn: postgres://granflow:change-me@granflow-postgres:5432/granflow
---
apiVersion: v1
kind: Secret
metadata:
  name: granflow-token
type: Opaque
stringData:
  token: change-me   # replace before applying, e.g. with `openssl rand -hex 32`

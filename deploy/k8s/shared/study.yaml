# A study on the cluster: one submitter pod (`granflow study paper --store …`) that
# submits the cases with their dependencies, follows them, and writes the report,
# beside an Indexed Job of workers that run the cases. The workers exit once nothing
# has been queued or running for 10 minutes (the submitter adds some cases only when
# the case they start from has ended); a worker that dies loses its lease and
# another runs its case again from the start. Nothing is lost if the submitter dies:
# its Job starts it again and it submits nothing already in the store, following
# those jobs instead. The report regenerates from the store anywhere:
#   kubectl port-forward svc/granflow-postgres 5432 &
#   granflow study paper --store postgres://granflow:…@127.0.0.1:5432/granflow --out out/paper
# (into a folder of its own: a folder with runs of another machine is kept only
# where a run's summary is the job's, byte for byte)
# Apply store.yaml (and postgres-trial.yaml for a trial database) first, then:
#   kubectl apply -f deploy/k8s/shared/study.yaml
# and follow it: kubectl logs -f job/granflow-study, or GET /v1/studies/paper on a
# replica of granflow.yaml, or the dashboard's Studies table.
apiVersion: batch/v1
kind: Job
metadata:
  name: granflow-study
spec:
  backoffLimit: 6
  template:
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
      containers:
        - name: submitter
          image: granflow:0.1.0
          # --store from GRANFLOW_STUDY_STORE: the DSN stays out of the pod's args
          args: [study, paper, --out, /out]
          env:
            - name: GRANFLOW_STUDY_STORE
              valueFrom:
                secretKeyRef: {name: granflow-store, key: dsn}
          resources:
            # it only submits, polls and writes the report
            requests: {cpu: 250m, memory: 512Mi}
            limits: {memory: 2Gi}
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: out, mountPath: /out}
      volumes:
        # the report and the cases' copied files; the store keeps the results, so
        # an emptyDir is enough (regenerate the report from the store, above)
        - name: out
          emptyDir: {}
---
apiVersion: batch/v1
kind: Job
metadata:
  name: granflow-study-workers
spec:
  completionMode: Indexed
  # 2 pods of 2 threads: the paper study's longest case (order-lx80.0, 45.5 min)
  # sets its wall time from two machines on (docs/service.md, "Studies on many
  # workers"); more pay only for a study of more replicas
  completions: 2
  parallelism: 2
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
          args: [worker, --workers, "2", --exit-when-empty, --idle-seconds, "600", --lease-seconds, "15"]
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

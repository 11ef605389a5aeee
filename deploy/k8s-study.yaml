# The detection study on Kubernetes: an Indexed Job runs one shard per completion index (shard = index + 1 of
# `completions`), each writing to a shared volume; a second Job merges them once the first has succeeded:
#   kubectl apply -f deploy/k8s-study.yaml -l step=shards
#   kubectl wait --for=condition=complete job/softsmart-study --timeout=1h
#   kubectl apply -f deploy/k8s-study.yaml -l step=merge
# Trial seeds do not depend on the sharding, so the merged study.json equals the unsharded run's.
# Set the image to one with `softsmart` on its PATH and the claim to a ReadWriteMany volume.
apiVersion: batch/v1
kind: Job
metadata:
  name: softsmart-study
  labels: { app: softsmart, step: shards }
spec:
  completionMode: Indexed
  completions: 50
  parallelism: 50
  backoffLimit: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: softsmart:latest
          resources: { requests: { cpu: "2" } }
          env:
            - { name: TRIALS, value: "10000" }
            - { name: SHARDS, value: "50" }
            - { name: SEED, value: "1" }
            # "--dof 2" for the 2-DOF study (the merge Job reads which study its shards are).
            - { name: STUDY_ARGS, value: "" }
          command: ["sh", "-c"]
          args:
            - softsmart study detection $STUDY_ARGS --trials "$TRIALS" --seed "$SEED" --shard "$((JOB_COMPLETION_INDEX + 1))/$SHARDS" --out "/study/shard-$((JOB_COMPLETION_INDEX + 1))"
          volumeMounts: [{ name: study, mountPath: /study }]
      volumes:
        - name: study
          persistentVolumeClaim: { claimName: softsmart-study }
---
apiVersion: batch/v1
kind: Job
metadata:
  name: softsmart-study-merge
  labels: { app: softsmart, step: merge }
spec:
  backoffLimit: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: softsmart:latest
          env: [{ name: SHARDS, value: "50" }]
          command: ["sh", "-c"]
          args:
            - softsmart study merge $(seq -f "/study/shard-%g" 1 "$SHARDS") --out /study/merged
          volumeMounts: [{ name: study, mountPath: /study }]
      volumes:
        - name: study
          persistentVolumeClaim: { claimName: softsmart-study }

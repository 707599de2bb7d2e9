# bench/tracking's zoo as a Kubernetes indexed Job: pod K of `completions` runs every N-th draw
# of part 3 from K into a shared volume (skipping draws already scored there); once the Job has
# completed, a pod of its own (or any machine that mounts the volume) prints the table:
#
#   kubectl apply -f deploy/cluster/k8s-zoo-job.yaml
#   kubectl wait --for=condition=complete job/circum-zoo --timeout=1h
#   ZOO_DIR=/out ZOO_TASK=merge PARTS=3 CIRCUM=circum bench/tracking 1 1 20
#
# The image holds the circum binary on PATH, bash, awk and sed, and the repository's configs/
# and bench/ (see k8s-sweep-job.yaml); the claim `circum-zoo-out` is a ReadWriteMany volume. N
# appears twice below (completions and TASKS): keep them equal.
apiVersion: batch/v1
kind: Job
metadata:
  name: circum-zoo
spec:
  completionMode: Indexed
  completions: 32
  parallelism: 32
  backoffLimitPerIndex: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: draws
          image: circum:latest
          workingDir: /circum
          env:
            - { name: TASKS, value: "32" }
            - { name: CIRCUM, value: circum }
            - { name: ZOO_DIR, value: /out }
            - { name: PARTS, value: "3" }
          command: ["/bin/bash", "-c"]
          args:
            - >-
              ZOO_TASK="${JOB_COMPLETION_INDEX}/${TASKS}" exec bench/tracking 1 1 20
          resources:
            requests: { cpu: "1", memory: 1Gi }
            limits: { memory: 1Gi }
          volumeMounts:
            - { name: out, mountPath: /out }
      volumes:
        - name: out
          persistentVolumeClaim: { claimName: circum-zoo-out }

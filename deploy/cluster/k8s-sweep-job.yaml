# A `circum sweep` as a Kubernetes indexed Job: pod K of `completions` runs shard K/N of the grid
# into a shared volume; `circum sweep merge /out` (a pod of its own, or on any machine that
# mounts the volume) joins the shards once the Job has completed. Defaults run the field model's
# robustness cases, as bench/field-model/robustness does on one machine.
#
#   kubectl apply -f deploy/cluster/k8s-sweep-job.yaml
#   kubectl wait --for=condition=complete job/circum-sweep --timeout=2h
#
# The image holds the circum binary and the repository's configs/ and bench/ (build it from a
# checkout: `cargo build --release`, then copy target/release/circum, configs/ and bench/ into
# it); the claim `circum-sweep-out` is a ReadWriteMany volume for the shards. N appears twice
# below (completions and SHARDS): keep them equal.
apiVersion: batch/v1
kind: Job
metadata:
  name: circum-sweep
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: circum:latest
          workingDir: /circum
          env:
            - name: SHARDS
              value: "16"
          command: ["/bin/sh", "-c"]
          args:
            - >-
              exec circum sweep bench/field-model/robustness.toml
              --config configs/table3-field-compensated.toml
              --sim-model configs/uvc-sim-model-field-paper.toml
              --settle 200 --jobs 1
              --shard "${JOB_COMPLETION_INDEX}/${SHARDS}" --out /out
          resources:
            requests: { cpu: "1", memory: 2Gi }
            limits: { memory: 2Gi }
          volumeMounts:
            - { name: out, mountPath: /out }
      volumes:
        - name: out
          persistentVolumeClaim: { claimName: circum-sweep-out }

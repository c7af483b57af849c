# Batch generation without a long-lived server: an Indexed Job whose completion index is the
# shard (visa audit --shard i/N), each pod writing its own bank on the shared volume, then a
# merge Job (apply it when this one completes: kubectl wait --for=condition=complete
# job/visa-audit --timeout=24h && kubectl apply -f merge-job.yaml). Each index is resumable:
# a restarted pod continues its own bank.
apiVersion: batch/v1
kind: Job
metadata:
  name: visa-audit
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: OnFailure
      securityContext: {runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001, runAsNonRoot: true}
      containers:
        - name: audit
          image: visa:latest
          command: [/bin/sh, -c]
          args:
            - >-
              exec visa audit
              --manifest /data/crops/manifest.jsonl
              --vlm http://vllm-qwen3-vl:8000/v1
              --model Qwen/Qwen3-VL-8B-Instruct
              --bank /data/banks/shard-${JOB_COMPLETION_INDEX}
              --shard ${JOB_COMPLETION_INDEX}/16
              --bank-shards 1
              --inflight 64
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: visa-data}

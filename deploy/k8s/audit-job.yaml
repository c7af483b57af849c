# Batch generation without a long-lived server: an Indexed Job whose completion index is the
# shard (visa audit --shard i/N). Each pod writes its bank on node-local scratch (an emptyDir:
# a bank is written only on a local disk, never on the shared ReadWriteMany volume, which is
# normally NFS), then publishes it to the shared volume with visa-publish-bank (visa check, a
# copy under a temporary name, a rename into place). Then the merge Job (apply it when this one
# completes: kubectl wait --for=condition=complete job/visa-audit --timeout=24h &&
# kubectl apply -f merge-job.yaml). A failed pod is replaced by a new one (restartPolicy Never,
# as backoffLimitPerIndex requires), up to 3 times per index; it starts from the index's
# published bank if there is one, else from scratch.
# Every pod talks to every vLLM replica (vllm.yaml); 16 processes share each replica, so
# --vlm-max-in-flight 16 per endpoint is vLLM's --max-num-seqs (256) / 16 (docs/distributed.md).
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
    metadata:
      labels: {app: visa-audit}
    spec:
      restartPolicy: Never
      securityContext: {runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001, runAsNonRoot: true}
      containers:
        - name: audit
          image: visa:0.1.0
          command: [/bin/sh, -c]
          args:
            - |
              set -eu
              i=$JOB_COMPLETION_INDEX
              bank=/scratch/shard-$i
              shared=/data/banks/shard-$i
              if [ ! -d "$bank" ] && [ -d "$shared" ]; then cp -rp "$shared" "$bank"; fi
              vlm=""
              for k in 0 1 2 3; do  # the replicas of vllm.yaml
                vlm="$vlm${vlm:+,}http://vllm-qwen3-vl-$k.vllm-qwen3-vl:8000/v1"
              done
              visa audit --manifest /data/crops/manifest.jsonl --vlm-endpoints "$vlm" \
                --vlm-model Qwen/Qwen3-VL-8B-Instruct \
                --bank "$bank" --shard "$i/16" --bank-shards 1 --vlm-max-in-flight 16
              exec visa-publish-bank "$bank" "$shared"
          resources:
            requests: {cpu: "1", memory: 1Gi, ephemeral-storage: 2Gi}
            limits: {memory: 4Gi, ephemeral-storage: 10Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
            - {name: scratch, mountPath: /scratch}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: visa-data}
        - name: scratch
          emptyDir: {sizeLimit: 10Gi}

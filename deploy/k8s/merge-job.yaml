# Merges the 16 shard banks of audit-job.yaml (read where they were published, on the shared
# volume) into one bank written on node-local scratch, then publishes it to /data/bank
# (visa-publish-bank: visa check, a copy under a temporary name, a rename into place). Valid
# over invalid, then newer.
apiVersion: batch/v1
kind: Job
metadata:
  name: visa-merge
spec:
  backoffLimit: 2
  template:
    metadata:
      labels: {app: visa-merge}
    spec:
      restartPolicy: Never
      securityContext: {runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001, runAsNonRoot: true}
      containers:
        - name: merge
          image: visa:0.1.0
          command: [/bin/sh, -c]
          args:
            - |
              set -eu
              rm -rf /scratch/bank
              visa merge --out /scratch/bank --bank-shards 16 /data/banks/shard-*
              exec visa-publish-bank /scratch/bank /data/bank
          resources:
            requests: {cpu: "1", memory: 2Gi, ephemeral-storage: 2Gi}
            limits: {memory: 8Gi, ephemeral-storage: 20Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
            - {name: scratch, mountPath: /scratch}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: visa-data}
        - name: scratch
          emptyDir: {sizeLimit: 20Gi}

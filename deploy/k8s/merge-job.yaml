# Merges the 16 shard banks of audit-job.yaml into one bank (valid over invalid, then newer).
apiVersion: batch/v1
kind: Job
metadata:
  name: visa-merge
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: OnFailure
      securityContext: {runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001, runAsNonRoot: true}
      containers:
        - name: merge
          image: visa:latest
          command: [/bin/sh, -c]
          args:
            - exec visa merge --out /data/bank --shards 16 /data/banks/shard-*
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: visa-data}

# The shared volume of the Indexed Job and the merge Job: crops, manifest, per-shard banks.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: visa-data
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests: {storage: 100Gi}

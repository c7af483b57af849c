# The audit server: one replica owning the bank on its volume (SQLite wants one writer and a
# local disk, not a network filesystem). Tokens come from the Secret `visa-tokens`
# (keys reader, writer, admin: one token per line), the config from the ConfigMap below.
apiVersion: v1
kind: ConfigMap
metadata:
  name: visa-server-config
data:
  visa.toml: |
    [server]
    listen = "0.0.0.0:50051"
    [auth]
    reader_tokens_file = "/etc/visa/tokens/reader"
    writer_tokens_file = "/etc/visa/tokens/writer"
    admin_tokens_file = "/etc/visa/tokens/admin"
    [bank]
    dir = "/var/lib/visa/bank"
    shards = 16
    [vlm]
    endpoints = ["http://vllm-qwen3-vl:8000/v1"]
    model = "Qwen/Qwen3-VL-8B-Instruct"
    max_in_flight = 256
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: visa-audit-server
spec:
  serviceName: visa-audit-server
  replicas: 1
  selector:
    matchLabels: {app: visa-audit-server}
  template:
    metadata:
      labels: {app: visa-audit-server}
    spec:
      securityContext: {runAsUser: 10001, runAsGroup: 10001, fsGroup: 10001, runAsNonRoot: true}
      terminationGracePeriodSeconds: 60
      containers:
        - name: server
          image: visa:latest
          args: [serve, --config, /etc/visa/visa.toml]
          ports:
            - {name: grpc, containerPort: 50051}
          # The native grpc probe sends no token: grpc.health.v1.Health answers without one
          # (SERVING, or NOT_SERVING while draining); every other RPC needs a token.
          readinessProbe:
            grpc: {port: 50051}
            periodSeconds: 10
          volumeMounts:
            - {name: bank, mountPath: /var/lib/visa}
            - {name: config, mountPath: /etc/visa/visa.toml, subPath: visa.toml}
            - {name: tokens, mountPath: /etc/visa/tokens, readOnly: true}
      volumes:
        - name: config
          configMap: {name: visa-server-config}
        - name: tokens
          secret: {secretName: visa-tokens, defaultMode: 0400}
  volumeClaimTemplates:
    - metadata:
        name: bank
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: {storage: 20Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: visa-audit-server
spec:
  selector: {app: visa-audit-server}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}

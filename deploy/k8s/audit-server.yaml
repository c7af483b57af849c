# The audit server: one replica owning the bank on its own volume (SQLite wants one writer and a
# local disk: `visa serve` refuses a network filesystem), behind a headless Service (the
# StatefulSet's serviceName). Each vLLM replica of vllm.yaml is an endpoint of its own, with
# max_in_flight = vLLM's --max-num-seqs (256): the server is each replica's only client, so its
# batches stay full, and one bad replica is isolated by its circuit breaker.
# Secrets, created by the operator (docs/distributed.md):
#   visa-tokens            keys reader, writer, admin: one token per line
#   visa-audit-server-tls  a kubernetes.io/tls Secret (tls.crt, tls.key) whose certificate names
#                          visa-audit-server (and visa-audit-server.<namespace>.svc)
# Clients connect with TLS (`--tls-ca`, the CA that signed tls.crt). The probes are TCP: the
# kubelet's gRPC probe speaks no TLS.
apiVersion: v1
kind: ConfigMap
metadata:
  name: visa-server-config
data:
  visa.toml: |
    [server]
    listen = "0.0.0.0:50051"
    [tls]
    cert = "/etc/visa/tls/tls.crt"
    key = "/etc/visa/tls/tls.key"
    [auth]
    reader_tokens_file = "/etc/visa/tokens/reader"
    writer_tokens_file = "/etc/visa/tokens/writer"
    admin_tokens_file = "/etc/visa/tokens/admin"
    [bank]
    dir = "/var/lib/visa/bank"
    shards = 16
    [vlm]
    endpoints = [
      "http://vllm-qwen3-vl-0.vllm-qwen3-vl:8000/v1",
      "http://vllm-qwen3-vl-1.vllm-qwen3-vl:8000/v1",
      "http://vllm-qwen3-vl-2.vllm-qwen3-vl:8000/v1",
      "http://vllm-qwen3-vl-3.vllm-qwen3-vl:8000/v1",
    ]
    model = "Qwen/Qwen3-VL-8B-Instruct"
    max_in_flight = 256
---
apiVersion: v1
kind: Service
metadata:
  name: visa-audit-server
spec:
  clusterIP: None
  selector: {app: visa-audit-server}
  ports:
    - {name: grpc, port: 50051, targetPort: grpc}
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
          image: visa:0.1.0
          args: [serve, --config, /etc/visa/visa.toml]
          ports:
            - {name: grpc, containerPort: 50051}
          resources:
            requests: {cpu: "2", memory: 2Gi}
            limits: {memory: 8Gi}
          # The bank's quick_check runs before the port opens: about a second per GB.
          startupProbe:
            tcpSocket: {port: grpc}
            periodSeconds: 5
            failureThreshold: 120
          readinessProbe:
            tcpSocket: {port: grpc}
            periodSeconds: 10
          livenessProbe:
            tcpSocket: {port: grpc}
            periodSeconds: 20
            failureThreshold: 3
          volumeMounts:
            - {name: bank, mountPath: /var/lib/visa}
            - {name: config, mountPath: /etc/visa/visa.toml, subPath: visa.toml}
            - {name: tokens, mountPath: /etc/visa/tokens, readOnly: true}
            - {name: tls, mountPath: /etc/visa/tls, readOnly: true}
      volumes:
        - name: config
          configMap: {name: visa-server-config}
        - name: tokens
          secret: {secretName: visa-tokens, defaultMode: 0400}
        - name: tls
          secret: {secretName: visa-audit-server-tls, defaultMode: 0400}
  volumeClaimTemplates:
    - metadata:
        name: bank
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: {storage: 20Gi}
---
# Only trainer pods (label role: visa-trainer) reach the audit server. Pods that submit crops
# need the label too, or a rule of their own.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: visa-audit-server
spec:
  podSelector:
    matchLabels: {app: visa-audit-server}
  policyTypes: [Ingress]
  ingress:
    - from:
        - podSelector:
            matchLabels: {role: visa-trainer}
      ports:
        - {protocol: TCP, port: 50051}

# vLLM serving Qwen3-VL-8B-Instruct for the audit: a StatefulSet of 4 replicas, one GPU each,
# behind a headless Service, so that each replica has its own name
# (vllm-qwen3-vl-<k>.vllm-qwen3-vl:8000) and the audit server and the Job list every replica as
# an endpoint of their own: each gets its own in-flight limit and circuit breaker, so one bad
# replica is isolated. Scale `replicas` to the endpoints the capacity plan asks for
# (docs/distributed.md) and list the same names in audit-server.yaml and audit-job.yaml.
# The serving flags are those of docs/gpu.md (one image and no video per prompt, a context well
# below the 262K default, no multimodal cache: every crop is unique). The weights live on a
# volume per replica, fetched once, not at every restart.
apiVersion: v1
kind: Service
metadata:
  name: vllm-qwen3-vl
  labels: {app: vllm-qwen3-vl}
spec:
  clusterIP: None
  selector: {app: vllm-qwen3-vl}
  ports:
    - {name: http, port: 8000, targetPort: http}
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: vllm-qwen3-vl
  labels: {app: vllm-qwen3-vl}
spec:
  serviceName: vllm-qwen3-vl
  replicas: 4
  podManagementPolicy: Parallel
  selector:
    matchLabels: {app: vllm-qwen3-vl}
  template:
    metadata:
      labels: {app: vllm-qwen3-vl}
    spec:
      containers:
        - name: vllm
          image: vllm/vllm-openai:v0.11.0
          args:
            - --model=Qwen/Qwen3-VL-8B-Instruct
            - --port=8000
            - --limit-mm-per-prompt.image=1
            - --limit-mm-per-prompt.video=0
            - --max-model-len=8192
            - --mm-processor-cache-gb=0
            - --max-num-seqs=256
          env:
            - {name: HF_HOME, value: /models/huggingface}
          ports:
            - {name: http, containerPort: 8000}
          resources:
            requests: {cpu: "8", memory: 48Gi, nvidia.com/gpu: 1}
            limits: {memory: 64Gi, nvidia.com/gpu: 1}
          # The first start downloads and loads the weights: up to 30 minutes before /health.
          startupProbe:
            httpGet: {path: /health, port: http}
            periodSeconds: 10
            failureThreshold: 180
          readinessProbe:
            httpGet: {path: /health, port: http}
            periodSeconds: 10
            failureThreshold: 3
          livenessProbe:
            httpGet: {path: /health, port: http}
            periodSeconds: 30
            timeoutSeconds: 10
            failureThreshold: 4
          volumeMounts:
            - {name: model-cache, mountPath: /models}
            - {name: dshm, mountPath: /dev/shm}
      volumes:
        # PyTorch's worker processes share tensors through /dev/shm (64 MiB by default).
        - name: dshm
          emptyDir: {medium: Memory, sizeLimit: 8Gi}
  volumeClaimTemplates:
    - metadata:
        name: model-cache
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: {storage: 50Gi}
---
# Only the audit server and the audit Job's pods reach vLLM.
apiVersion: networking.k8s.io/v1
kind: NetworkPolicy
metadata:
  name: vllm-qwen3-vl
spec:
  podSelector:
    matchLabels: {app: vllm-qwen3-vl}
  policyTypes: [Ingress]
  ingress:
    - from:
        - podSelector:
            matchExpressions:
              - {key: app, operator: In, values: [visa-audit-server, visa-audit]}
      ports:
        - {protocol: TCP, port: 8000}

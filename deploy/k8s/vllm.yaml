# vLLM serving Qwen3-VL-8B-Instruct for the audit: one GPU per replica, image-only, ready when
# /health answers. Scale `replicas` to the endpoints the capacity plan asks for
# (docs/distributed.md); the audit server and the Job list the Service as their endpoint.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: vllm-qwen3-vl
  labels: {app: vllm-qwen3-vl}
spec:
  replicas: 4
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
            - --limit-mm-per-prompt.video=0
            - --max-model-len=8192
            - --mm-processor-cache-gb=0
            - --max-num-seqs=256
          ports:
            - {name: http, containerPort: 8000}
          resources:
            limits: {nvidia.com/gpu: 1}
          readinessProbe:
            httpGet: {path: /health, port: http}
            periodSeconds: 10
            failureThreshold: 3
          startupProbe:
            httpGet: {path: /health, port: http}
            periodSeconds: 10
            failureThreshold: 90
          volumeMounts:
            - {name: hf-cache, mountPath: /root/.cache/huggingface}
      volumes:
        - name: hf-cache
          emptyDir: {}
---
apiVersion: v1
kind: Service
metadata:
  name: vllm-qwen3-vl
spec:
  selector: {app: vllm-qwen3-vl}
  ports:
    - {name: http, port: 8000, targetPort: http}

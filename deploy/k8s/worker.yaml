apiVersion: apps/v1
kind: Deployment
metadata:
  name: lodsmith-worker
spec:
  replicas: 3
  selector:
    matchLabels: {app: lodsmith-worker}
  template:
    metadata:
      labels: {app: lodsmith-worker}
    spec:
      # SIGTERM drains: the running task finishes (or is reclaimed by another worker after the
      # idle timeout if it does not). Longer than the longest task you expect.
      terminationGracePeriodSeconds: 600
      securityContext: {runAsNonRoot: true, runAsUser: 10001}
      containers:
        - name: worker
          image: lodsmith:latest
          command: ["lodsmith-worker", "--queue", "redis://redis:6379", "--server", "lodsmith-server:50051",
                    "--concurrency", "1", "--cache", "/cache", "--claim-idle-ms", "30000",
                    "--task-memory-mb", "3072", "--task-cpu-seconds", "3600"]
          resources:
            requests: {cpu: "1", memory: 2Gi}   # one task per core
            limits: {cpu: "1", memory: 4Gi}
          volumeMounts:
            - {name: cache, mountPath: /cache}
      volumes:
        - name: cache
          emptyDir: {sizeLimit: 10Gi}
---
# Scale on the stream. Workers read one entry at a time, so the group's pending count (delivered,
# not yet acknowledged) is the number of busy workers: one replica per pending entry keeps them;
# the lag (entries not yet delivered) is the queue waiting for more. Older KEDA (< 2.12): drop
# the lag trigger.
apiVersion: keda.sh/v1alpha1
kind: ScaledObject
metadata:
  name: lodsmith-worker
spec:
  scaleTargetRef:
    name: lodsmith-worker
  minReplicaCount: 1
  maxReplicaCount: 32
  triggers:
    # The group's pending count (delivered, not yet acknowledged: the tasks in progress).
    - type: redis-streams
      metadata:
        address: redis:6379
        stream: lodsmith:tasks
        consumerGroup: lodsmith-workers
        pendingEntriesCount: "1"
    # The backlog not yet delivered (KEDA >= 2.12, Redis >= 7); KEDA scales to the larger.
    - type: redis-streams
      metadata:
        address: redis:6379
        stream: lodsmith:tasks
        consumerGroup: lodsmith-workers
        lagCount: "2"
        activationLagCount: "1"
---
# Without KEDA: CPU-based autoscaling (delete the ScaledObject above and apply this instead).
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: lodsmith-worker-cpu
  annotations:
    lodsmith/fallback-for: "keda ScaledObject lodsmith-worker"
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: lodsmith-worker
  minReplicas: 1
  maxReplicas: 32
  metrics:
    - type: Resource
      resource:
        name: cpu
        target: {type: Utilization, averageUtilization: 80}

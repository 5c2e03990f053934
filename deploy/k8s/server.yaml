apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: lodsmith-data
spec:
  accessModes: ["ReadWriteOnce"]
  resources:
    requests: {storage: 50Gi}
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: lodsmith-server
spec:
  replicas: 1               # one writer of the SQLite job store and the blob volume
  strategy: {type: Recreate}
  selector:
    matchLabels: {app: lodsmith-server}
  template:
    metadata:
      labels: {app: lodsmith-server}
    spec:
      terminationGracePeriodSeconds: 30   # --shutdown-grace 25 + the gRPC shutdown
      securityContext: {runAsNonRoot: true, runAsUser: 10001, fsGroup: 10001}
      containers:
        - name: server
          image: lodsmith:latest
          command: ["lodsmith-server", "--config", "/etc/lodsmith/server.toml", "--listen", "0.0.0.0:50051",
                    "--data", "/data", "--queue", "redis://redis:6379", "--metrics-listen", "0.0.0.0:9464"]
          ports:
            - {name: grpc, containerPort: 50051}
            - {name: metrics, containerPort: 9464}
          readinessProbe:
            grpc: {port: 50051}
            periodSeconds: 5
          livenessProbe:
            grpc: {port: 50051}
            periodSeconds: 10
            failureThreshold: 6
          resources:
            requests: {cpu: "2", memory: 4Gi}
            limits: {memory: 8Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
            - {name: config, mountPath: /etc/lodsmith}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: lodsmith-data}
        - name: config
          configMap: {name: lodsmith-config}
---
apiVersion: v1
kind: Service
metadata:
  name: lodsmith-server
spec:
  selector: {app: lodsmith-server}
  ports:
    - {name: grpc, port: 50051}
    - {name: metrics, port: 9464}

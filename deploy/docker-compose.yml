# redis + lodsmith-server + 3 lodsmith-workers. tests/integration/workers_test.cpp starts the same
# topology as plain processes on loopback; deploy/check_deploy.py checks this file.
#   docker compose -f deploy/docker-compose.yml up --build
#   LODSMITH_SERVER=127.0.0.1:50051 build/bin/lodsmith submit asset.glb -o out
services:
  redis:
    image: redis:7-bookworm
    command: ["redis-server", "--appendonly", "yes", "--appendfsync", "everysec"]
    volumes:
      - redis-data:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s

  server:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: lodsmith:latest
    command: ["lodsmith-server", "--listen", "0.0.0.0:50051", "--data", "/data",
              "--queue", "redis://redis:6379", "--metrics-listen", "0.0.0.0:9464",
              "--log-format", "json", "--shutdown-grace", "25"]
    ports:
      - "50051:50051"
      - "9464:9464"
    volumes:
      - server-data:/data
    depends_on:
      redis:
        condition: service_healthy
    stop_grace_period: 30s

  worker:
    image: lodsmith:latest
    command: ["lodsmith-worker", "--queue", "redis://redis:6379", "--server", "server:50051",
              "--concurrency", "1", "--cache", "/cache", "--task-memory-mb", "4096", "--task-cpu-seconds", "3600"]
    deploy:
      replicas: 3
    depends_on:
      - server
      - redis
    stop_grace_period: 60s

volumes:
  redis-data:
  server-data:

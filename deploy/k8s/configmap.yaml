apiVersion: v1
kind: ConfigMap
metadata:
  name: lodsmith-config
data:
  # lodsmith-server --config file (TOML; keys are the long flag names).
  server.toml: |
    queue-capacity = 1024
    max-upload-bytes = 536870912
    max-triangles = 20000000
    max-grid = 512
    max-jobs-per-client = 16
    log-format = "json"
    shutdown-grace = 25
    retention-hours = 168

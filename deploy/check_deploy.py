#!/usr/bin/env python3
"""Checks the deployment files with what runs here (no container engine on the build machine):
every YAML parses; every command a container runs is a binary the build makes (or redis) and
every flag it passes is one that binary accepts; the compose topology is the one the workers
integration test starts; grace periods match the drain; the ConfigMap's server config is
accepted by lodsmith-server itself.
Usage: check_deploy.py BIN_DIR"""
import os, re, signal, subprocess, sys, tempfile, time
import yaml

root = os.path.dirname(os.path.abspath(__file__))
bins = sys.argv[1]
errors = []
def check(cond, msg):
    if not cond:
        errors.append(msg)

help_cache = {}
def flags_of(binary):
    if binary not in help_cache:
        out = subprocess.run([os.path.join(bins, binary), "--help"], capture_output=True, text=True).stdout
        help_cache[binary] = set(re.findall(r"(--[a-z][a-z0-9-]*)", out))
    return help_cache[binary]

def check_command(where, cmd):
    check(isinstance(cmd, list) and cmd, f"{where}: command must be a list")
    binary = cmd[0]
    if binary == "redis-server":
        return
    check(binary in ("lodsmith", "lodsmith-server", "lodsmith-worker"), f"{where}: {binary} is not a binary the build makes")
    check(os.path.exists(os.path.join(bins, binary)), f"{where}: {binary} was not built")
    for arg in cmd[1:]:
        if arg.startswith("--"):
            check(arg in flags_of(binary), f"{where}: {binary} has no flag {arg}")

# docker-compose.yml
compose = yaml.safe_load(open(os.path.join(root, "docker-compose.yml")))
svc = compose["services"]
check(set(svc) == {"redis", "server", "worker"}, "compose: services must be redis, server, worker")
check(svc["worker"]["deploy"]["replicas"] == 3, "compose: 3 workers (the integration test's topology)")
check("--appendonly" in svc["redis"]["command"], "compose: redis persistence (AOF) on")
for name in ("server", "worker"):
    check_command(f"compose {name}", svc[name]["command"])
check("redis://redis:6379" in svc["server"]["command"], "compose: the server queues to redis")

# Dockerfile: the binaries it copies are the ones built; the default command is valid.
docker = open(os.path.join(root, "Dockerfile")).read()
for b in re.findall(r"/build/bin/([a-z][a-z0-9_.-]*)", docker):
    check(os.path.exists(os.path.join(bins, b)), f"Dockerfile copies {b}, which the build does not make")
check("USER lodsmith" in docker, "Dockerfile: runs as the non-root user")
cmd = re.search(r'^CMD (\[.*\])$', docker, re.M)
check(cmd is not None, "Dockerfile: CMD")
if cmd:
    check_command("Dockerfile CMD", yaml.safe_load(cmd.group(1)))

# Every Debian package the image installs exists (this machine is the image's Debian release).
import shutil
def apt_known(pkgs):  # the ones Debian has, from one apt-cache call (each call reads the lists: ~1 s)
    r = subprocess.run(["apt-cache", "show", "--no-all-versions", *pkgs], capture_output=True, text=True)
    return set(re.findall(r"^Package: (\S+)$", r.stdout, re.M))
if shutil.which("apt-cache") and apt_known(["ca-certificates"]):  # package lists present
    wanted = []
    for m in re.finditer(r"apt-get install", docker):
        words = docker[m.end():].split("&&", 1)[0].replace("\\", " ").split()
        wanted += [w for w in words if not w.startswith("-")]
    known = apt_known(wanted)
    for pkg in wanted:
        check(pkg in known, f"Dockerfile installs {pkg}, which Debian does not have")

# Kubernetes manifests.
kinds = {}
config_toml = None
for f in sorted(os.listdir(os.path.join(root, "k8s"))):
    for doc in yaml.safe_load_all(open(os.path.join(root, "k8s", f))):
        if not doc:
            continue
        kinds.setdefault(doc["kind"], []).append(doc["metadata"]["name"])
        if doc["kind"] == "ConfigMap":
            config_toml = doc["data"]["server.toml"]
        if doc["kind"] in ("Deployment", "StatefulSet"):
            spec = doc["spec"]["template"]["spec"]
            for c in spec["containers"]:
                where = f"k8s {f} {c['name']}"
                if "command" in c:
                    check_command(where, c["command"])
                check("resources" in c and "requests" in c["resources"] and "limits" in c["resources"], f"{where}: resources")
            if doc["metadata"]["name"] == "lodsmith-server":
                c = spec["containers"][0]
                check(c["readinessProbe"].get("grpc", {}).get("port") == 50051, "server: gRPC health readiness probe")
                grace = float(re.search(r"shutdown-grace = (\d+)", config_toml or "shutdown-grace = 25").group(1))
                check(spec["terminationGracePeriodSeconds"] > grace, "server: terminationGracePeriod must exceed --shutdown-grace")
for kind in ("Deployment", "Service", "PersistentVolumeClaim", "ConfigMap", "ScaledObject", "HorizontalPodAutoscaler", "StatefulSet"):
    check(kind in kinds, f"k8s: no {kind}")

# The ConfigMap's server.toml is accepted by the server (it starts, serves, drains on SIGTERM).
if config_toml:
    with tempfile.TemporaryDirectory() as d:
        cfg = os.path.join(d, "server.toml")
        open(cfg, "w").write(config_toml)
        port_file = os.path.join(d, "port")
        p = subprocess.Popen([os.path.join(bins, "lodsmith-server"), "--config", cfg, "--listen", "127.0.0.1:0", "--data",
                              os.path.join(d, "data"), "--port-file", port_file], stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        for _ in range(100):
            if os.path.exists(port_file) or p.poll() is not None:
                break
            time.sleep(0.1)
        ok = os.path.exists(port_file)
        p.send_signal(signal.SIGTERM)
        out = p.communicate(timeout=60)[0].decode()
        check(ok and p.returncode == 0, "the ConfigMap's server.toml is refused by lodsmith-server:\n" + out)

for e in errors:
    print("deploy check:", e)
print(f"deploy check: {len(errors)} problems")
sys.exit(1 if errors else 0)

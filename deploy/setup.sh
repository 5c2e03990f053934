#!/usr/bin/env bash
# Installs every Debian package that lodsmith's build, tests and demo need, plus the Khronos glTF
# validator from npm. Idempotent and non-interactive; safe to run on every build.
set -euo pipefail
cd "$(dirname "$0")/.."

PKGS=(
  build-essential cmake ninja-build pkg-config git ca-certificates
  libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libdraco-dev libtinygltf-dev libopenimageio-dev libtinyobjloader-dev
  libspdlog-dev libfmt-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libsqlite3-dev libssl-dev openssl libhiredis-dev redis-server libcpp-httplib-dev
  libmeshoptimizer-dev libassimp-dev libopenvdb-dev libboost-iostreams-dev assimp-testmodels
  clang libclang-rt-14-dev llvm-14 python3 python3-yaml
  gltfpack  # the tests pack real assets with it (EXT_meshopt_compression)
)
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing+=("$p")
done
# Node.js and npm run the glTF validator; keep a Node.js the machine already has.
if ! command -v npm >/dev/null 2>&1; then missing+=(nodejs npm); fi

if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# The Khronos glTF validator (npm package gltf-validator), pinned, installed into tests/validator.
if [ ! -f tests/validator/node_modules/gltf-validator/package.json ]; then
  echo "setup: installing gltf-validator (npm)"
  # package-lock.json pins the exact tarball by its sha512 integrity. Behind a TLS-intercepting
  # proxy whose CA this machine lacks, retry without TLS verification: npm still checks the
  # tarball against that integrity hash, so what installs is exactly the pinned package.
  if ! (cd tests/validator && npm ci --no-audit --no-fund --loglevel=error >/dev/null 2>/tmp/lodsmith-npm.log); then
    if grep -q -E "SELF_SIGNED|UNABLE_TO_GET_ISSUER|CERT_" /tmp/lodsmith-npm.log; then
      echo "setup: npm TLS verification failed; retrying with the lockfile's integrity check only"
      (cd tests/validator && npm ci --no-audit --no-fund --loglevel=error --strict-ssl=false >/dev/null)
    else
      cat /tmp/lodsmith-npm.log >&2
      exit 1
    fi
  fi
fi
echo "setup: ok"

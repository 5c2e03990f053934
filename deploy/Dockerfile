# lodsmith-server and lodsmith-worker, multi-stage on Debian bookworm, running as a non-root user.
#   docker build -f deploy/Dockerfile -t lodsmith .
#   docker run lodsmith lodsmith-server --listen 0.0.0.0:50051 --data /data
#   docker run lodsmith lodsmith-worker --queue redis://redis:6379 --server server:50051
FROM debian:bookworm AS build
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      build-essential cmake ninja-build pkg-config ca-certificates \
      libgrpc++-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler \
      libdraco-dev libtinygltf-dev libopenimageio-dev libtinyobjloader-dev \
      libspdlog-dev libfmt-dev libcli11-dev nlohmann-json3-dev \
      libsqlite3-dev libssl-dev libhiredis-dev libcpp-httplib-dev libmeshoptimizer-dev libassimp-dev \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cmake -S . -B /build -G Ninja -DCMAKE_BUILD_TYPE=Release -DLODSMITH_BUILD_TESTS=OFF \
    && cmake --build /build --target lodsmith lodsmith-server lodsmith-worker lodsmith_oiio lodsmith-assimp

FROM debian:bookworm-slim AS runtime
# The shared libraries the binaries link (runtime packages of the -dev ones above).
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      ca-certificates libgrpc++1.51 libprotobuf32 libdraco7 libopenimageio2.4 libtinyobjloader2rc10 \
      libspdlog1.10 libfmt9 libsqlite3-0 libssl3 libhiredis0.14 libcpp-httplib0.11 libmeshoptimizer2d libassimp5 \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin lodsmith \
    && mkdir -p /data /cache && chown lodsmith:lodsmith /data /cache
COPY --from=build /build/bin/lodsmith /build/bin/lodsmith-server /build/bin/lodsmith-worker /usr/local/bin/
# The OpenImageIO module, loaded on the first image, from ../lib/lodsmith/ beside the binaries.
COPY --from=build /build/bin/liblodsmith_oiio.so /usr/local/lib/lodsmith/
# The converter process for FBX, COLLADA, 3DS, ... (assimp), started per file, from the same folder.
COPY --from=build /build/bin/lodsmith-assimp /usr/local/lib/lodsmith/
USER lodsmith
VOLUME ["/data"]
EXPOSE 50051 9464
ENTRYPOINT []
CMD ["lodsmith-server", "--listen", "0.0.0.0:50051", "--data", "/data", "--metrics-listen", "0.0.0.0:9464"]

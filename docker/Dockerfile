# fcmi-server and the fcmi client on Debian 12 (bookworm). Build from the repository root:
#   docker/build.sh            (or: docker build -f docker/Dockerfile -t fcmi .)
FROM debian:bookworm-slim AS build
WORKDIR /src
COPY scripts/install-deps.sh scripts/install-deps.sh
RUN scripts/install-deps.sh
COPY . .
# The same CMake as the README, without the tests and benchmarks.
RUN cmake -S . -B build -G Ninja -DFCMI_BUILD_TESTS=OFF -DFCMI_BUILD_BENCH=OFF \
 && cmake --build build -j"$(nproc)" --target fcmi fcmi-server
# The Debian packages that own the shared libraries the binaries load: the runtime stage
# installs exactly those. ldd names a library by the path it was found at (/lib/...), while
# dpkg may have recorded it under /usr/lib or as the file the link points to, so each path
# is tried in all three forms; a library no package owns fails the build.
RUN set -e; : > /runtime-packages.txt; \
    for lib in $(ldd build/bin/fcmi build/bin/fcmi-server | awk '/=> \// {print $3}' | sort -u); do \
      owner=$(dpkg -S "$lib" 2>/dev/null || dpkg -S "/usr$lib" 2>/dev/null \
              || dpkg -S "$(readlink -f "$lib")" 2>/dev/null) \
        || { echo "no Debian package owns $lib" >&2; exit 1; }; \
      echo "${owner%%:*}" >> /runtime-packages.txt; \
    done; \
    sort -u -o /runtime-packages.txt /runtime-packages.txt; cat /runtime-packages.txt

FROM debian:bookworm-slim
COPY --from=build /runtime-packages.txt /tmp/runtime-packages.txt
RUN apt-get update -qq \
 && xargs -a /tmp/runtime-packages.txt env DEBIAN_FRONTEND=noninteractive \
      apt-get install -y -qq --no-install-recommends \
 && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages.txt \
 && useradd --system --uid 10001 --home-dir /data --shell /usr/sbin/nologin fcmi \
 && mkdir -p /data && chown fcmi:fcmi /data
COPY --from=build /src/build/bin/fcmi /src/build/bin/fcmi-server /usr/local/bin/
COPY data/maps /usr/share/fcmi/maps
USER fcmi
VOLUME /data
# Port 50052 serves only health checks, in plaintext: the check and Kubernetes probes keep
# working when the API itself takes TLS and tokens.
ENV FCMI_LISTEN=0.0.0.0:50051 FCMI_DATA_DIR=/data FCMI_METRICS=0.0.0.0:9090 \
    FCMI_HEALTH_LISTEN=0.0.0.0:50052 FCMI_SERVER=127.0.0.1:50051
EXPOSE 50051 50052 9090
HEALTHCHECK --interval=10s --timeout=5s --start-period=10s --retries=3 \
  CMD ["fcmi", "health", "--server", "127.0.0.1:50052", "--timeout", "4"]
ENTRYPOINT ["fcmi-server"]

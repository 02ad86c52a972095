# Builds fcmi on Debian 12 and runs the offline computation by default. The service image
# (fcmi-server) builds on the same stages.
FROM debian:12 AS build
WORKDIR /src
COPY scripts/install-deps.sh scripts/install-deps.sh
RUN scripts/install-deps.sh
COPY . .
RUN cmake -S . -B build -G Ninja -DFCMI_BUILD_TESTS=OFF -DFCMI_BUILD_BENCH=OFF \
 && cmake --build build -j"$(nproc)" --target fcmi

FROM debian:12-slim
RUN apt-get update -qq \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
      libhwy1 libyaml-cpp0.7 libstb0 libpng16-16 \
 && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/build/bin/fcmi /usr/local/bin/fcmi
COPY data/maps /usr/share/fcmi/maps
ENTRYPOINT ["fcmi"]
CMD ["compute", "/usr/share/fcmi/maps/classroom_incomplete.yaml", "--top", "5"]

#!/usr/bin/env bash
# The container smoke test: builds the image with docker/build.sh, starts the server container
# with its store on a fresh named volume, runs the image's client against it (health, create,
# update, viewpoints, and a request from the host through the published port), restarts the
# container and checks that the map came back from the volume at the same version and that
# the image's health check passes. Then it runs docker/compose.yaml (server and one-shot
# client) and checks the client's viewpoints.
#
# When no Docker daemon answers, it installs Debian's docker.io (and debootstrap, which
# docker/build.sh needs for a missing base image) and starts dockerd itself; it installs
# docker-compose when no compose command exists. It stops and removes only what it started.
# Run from anywhere:  scripts/container-test.sh [IMAGE_TAG]
set -euo pipefail
cd "$(dirname "$0")/.."
tag="${1:-fcmi:smoke}"
run_id="fcmi-smoke-$$"
sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi

# shellcheck source=scripts/docker-access.sh
source scripts/docker-access.sh

log() { echo "container-test: $*"; }
install_packages() {
  log "installing $*"
  # A fresh image or machine may have no package lists yet.
  "${sudo_cmd[@]}" apt-get update -qq >/dev/null
  "${sudo_cmd[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
    --no-install-recommends "$@" >/dev/null
}
fail() {
  echo "container-test: FAILED: $*" >&2
  exit 1
}

dockerd_pid=""
dockerd_log=""
compose=()
cleanup() {
  docker rm -f "$run_id" >/dev/null 2>&1 || true
  docker volume rm "$run_id" >/dev/null 2>&1 || true
  if [ ${#compose[@]} -gt 0 ]; then
    FCMI_IMAGE="$tag" "${compose[@]}" -p "$run_id" -f docker/compose.yaml down -v \
      >/dev/null 2>&1 || true
  fi
  if [ -n "$dockerd_pid" ]; then
    log "stopping the dockerd it started"
    "${sudo_cmd[@]}" kill "$dockerd_pid" 2>/dev/null || true
    for _ in $(seq 30); do
      "${sudo_cmd[@]}" kill -0 "$dockerd_pid" 2>/dev/null || break
      sleep 1
    done
    rm -f "$dockerd_log"
  fi
}
trap cleanup EXIT

start_dockerd() {
  if ! command -v dockerd >/dev/null || ! command -v debootstrap >/dev/null; then
    install_packages docker.io debootstrap
  fi
  dockerd_log=$(mktemp)
  log "no Docker daemon answers: starting dockerd (log: $dockerd_log)"
  "${sudo_cmd[@]}" dockerd >"$dockerd_log" 2>&1 &
  dockerd_pid=$!
  for _ in $(seq 60); do
    choose_docker_access  # the socket is there once the daemon is
    if docker info >/dev/null 2>&1; then return; fi
    "${sudo_cmd[@]}" kill -0 "$dockerd_pid" 2>/dev/null || break
    sleep 1
  done
  tail -n 20 "$dockerd_log" >&2
  fail "dockerd did not come up"
}

docker info >/dev/null 2>&1 || start_dockerd

log "building $tag"
docker/build.sh "$tag"

# The image's own client, in the server container's network namespace (FCMI_SERVER is
# 127.0.0.1:50051 there).
client() {
  docker run --rm --network "container:$run_id" --entrypoint fcmi "$tag" "$@"
}

wait_until_serving() {
  for _ in $(seq 60); do
    if docker exec "$run_id" fcmi health --timeout 2 >/dev/null 2>&1; then return; fi
    [ "$(docker inspect -f '{{.State.Running}}' "$run_id")" = "true" ] || break
    sleep 1
  done
  docker logs "$run_id" >&2 || true
  fail "the server in $run_id is not serving"
}

# One field of a JSON object on standard input.
json_field() {
  python3 -c 'import json, sys; print(json.load(sys.stdin)[sys.argv[1]])' "$1"
}

log "starting the server with the volume $run_id"
docker run -d --name "$run_id" -v "$run_id:/data" -p 127.0.0.1::50051 "$tag" >/dev/null
wait_until_serving

maps=/usr/share/fcmi/maps
client create lab "$maps/classroom_incomplete_small.yaml" --json >/dev/null
version=$(client update lab --cell 10,10,0.9 --cell 11,10,0.9 --json | json_field version)
[ "$version" = "1" ] || fail "the update gave version $version, not 1"
count=$(client viewpoints lab -k 3 --min-separation 1 --json |
  python3 -c 'import json, sys; print(len(json.load(sys.stdin)["viewpoints"]))')
[ "$count" = "3" ] || fail "asked for 3 viewpoints, got $count"
log "created lab, updated it to version $version, got $count viewpoints"

port=$(docker port "$run_id" 50051/tcp | head -n1 | sed 's/.*://')
if [ -x build/bin/fcmi ]; then
  build/bin/fcmi list --server "127.0.0.1:$port" | grep -q '^lab\b' ||
    fail "the host's client does not see lab through port $port"
  log "the host's client sees lab through 127.0.0.1:$port"
fi

log "restarting the container"
docker restart "$run_id" >/dev/null
wait_until_serving
kept=$(client get lab --json | json_field version)
[ "$kept" = "$version" ] || fail "after the restart lab is at version $kept, not $version"
log "lab came back from the volume at version $kept"

# The image's HEALTHCHECK (fcmi health) runs every 10 s.
health=""
for _ in $(seq 45); do
  health=$(docker inspect -f '{{.State.Health.Status}}' "$run_id")
  [ "$health" = "starting" ] || break
  sleep 1
done
[ "$health" = "healthy" ] || fail "the image's health check reports '$health'"
log "the image's health check reports healthy"
docker rm -f "$run_id" >/dev/null

if docker compose version >/dev/null 2>&1; then
  compose=(docker compose)
else
  command -v docker-compose >/dev/null || install_packages docker-compose
  # It talks to the daemon's socket itself: through sudo where plain docker needs it.
  if [ "${docker_cmd[0]}" = sudo ]; then compose=(sudo -E docker-compose); else compose=(docker-compose); fi
fi
log "running docker/compose.yaml with ${compose[*]}"
# Published on free loopback ports, so that a server already on 50051 or 9090 does not stop it.
free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}
export FCMI_GRPC_PORT="127.0.0.1:$(free_port)" FCMI_METRICS_PORT="127.0.0.1:$(free_port)"
demo=$(FCMI_IMAGE="$tag" timeout 300 "${compose[@]}" -p "$run_id" -f docker/compose.yaml up \
  --no-build --abort-on-container-exit --exit-code-from demo 2>&1) ||
  { echo "$demo" >&2; fail "docker/compose.yaml did not run to the end"; }
# Viewpoint rows of the demo's table, its colour codes removed.
rows=$(echo "$demo" | sed 's/\x1b\[[0-9;]*m//g' |
  grep -cE '^demo[^|]*\|\s+[1-5]\s+[0-9.]+\s+[0-9.]+\s' || true)
[ "$rows" = "5" ] || { echo "$demo" >&2; fail "the compose demo printed $rows viewpoints, not 5"; }
log "the compose demo printed 5 viewpoints"
log "passed"

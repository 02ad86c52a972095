#!/usr/bin/env bash
# Builds the fcmi image without an image registry: when debian:bookworm-slim is not already
# present, it is made locally with debootstrap (minbase) from the Debian mirror apt uses, and
# imported under that tag. The Dockerfile then builds unchanged.
#   docker/build.sh [TAG]      (default tag: fcmi:latest)
set -euo pipefail
cd "$(dirname "$0")/.."
tag="${1:-fcmi:latest}"
base="debian:bookworm-slim"

mirror() {
  # The first deb line of apt's sources, old or deb822 style.
  local uri
  uri=$(grep -hoE '^deb +(\[[^]]*\] +)?[a-z]+://[^ ]+' /etc/apt/sources.list 2>/dev/null \
          | awk '{print $NF}' | head -n1 || true)
  if [ -z "$uri" ]; then
    uri=$(grep -hE '^URIs:' /etc/apt/sources.list.d/*.sources 2>/dev/null \
            | awk '{print $2}' | head -n1 || true)
  fi
  echo "${uri:-http://deb.debian.org/debian}"
}

# shellcheck source=scripts/docker-access.sh
source scripts/docker-access.sh

if ! docker image inspect "$base" >/dev/null 2>&1; then
  echo "$base is not present: building it with debootstrap from $(mirror)"
  command -v debootstrap >/dev/null || { echo "debootstrap is needed (apt-get install debootstrap)"; exit 1; }
  root=$(mktemp -d)
  sudo_cmd=()
  if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi
  # debootstrap leaves the tree owned by root.
  trap '"${sudo_cmd[@]}" rm -rf "$root"' EXIT
  "${sudo_cmd[@]}" debootstrap --variant=minbase bookworm "$root" "$(mirror)"
  "${sudo_cmd[@]}" tar -C "$root" -c . | docker import - "$base"
fi
docker build -f docker/Dockerfile -t "$tag" .
echo "built $tag"

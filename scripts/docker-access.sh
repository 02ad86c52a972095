# Sourced by the scripts that drive Docker: `docker` runs through sudo when this user may not
# use the daemon's socket (not root, not in the docker group), as install-deps.sh serves such
# users too. Call choose_docker_access again once a daemon has been started.
docker_cmd=(command docker)
choose_docker_access() {
  docker_cmd=(command docker)
  local socket=/var/run/docker.sock
  if [ "$(id -u)" -ne 0 ] && [ -S "$socket" ] && [ ! -w "$socket" ]; then
    docker_cmd=(sudo -E docker)  # -E: compose reads FCMI_IMAGE and the ports from the environment
  fi
}
docker() { "${docker_cmd[@]}" "$@"; }
choose_docker_access

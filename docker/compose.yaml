# The server with its store on a named volume, and a one-shot client that loads a shipped
# map and prints the best viewpoints:  docker compose -f docker/compose.yaml up
# (on Debian 12: docker-compose -f docker/compose.yaml up). FCMI_IMAGE picks another image
# tag; FCMI_GRPC_PORT and FCMI_METRICS_PORT move the published ports. They are published on
# loopback only: the API has no TLS or tokens here, so publishing it on every interface
# ("0.0.0.0:50051") hands every map to anyone who can reach the host (see Security in the
# README for --tls-cert, --tls-key and --tokens).
services:
  fcmi:
    image: ${FCMI_IMAGE:-fcmi:latest}
    build:
      context: ..
      dockerfile: docker/Dockerfile
    volumes:
      - fcmi-data:/data
    ports:
      - "${FCMI_GRPC_PORT:-127.0.0.1:50051}:50051"
      - "${FCMI_METRICS_PORT:-127.0.0.1:9090}:9090"
    restart: unless-stopped

  demo:
    image: ${FCMI_IMAGE:-fcmi:latest}
    depends_on:
      fcmi:
        condition: service_healthy
    environment:
      FCMI_SERVER: fcmi:50051
    entrypoint: ["sh", "-c"]
    command:
      - >-
        (fcmi get classroom >/dev/null 2>&1 ||
         fcmi create classroom /usr/share/fcmi/maps/classroom_incomplete.yaml) &&
        fcmi viewpoints classroom -k 5 --min-separation 1 --conditioned
    restart: "no"

volumes:
  fcmi-data:

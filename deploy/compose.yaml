# granflow with docker compose: GRANFLOW_TOKEN=... docker compose -f deploy/compose.yaml up
# Ports are published on loopback only; the token guards the API either way.
services:
  granflow:
    build: {context: .., dockerfile: Dockerfile}
    image: granflow:0.1.0
    command: [serve, --http, "0.0.0.0:8080", --grpc, "0.0.0.0:50051", --data, /data]
    environment:
      GRANFLOW_TOKEN: ${GRANFLOW_TOKEN:?set GRANFLOW_TOKEN}
    ports:
      - "127.0.0.1:8080:8080"
      - "127.0.0.1:50051:50051"
    volumes:
      - granflow-data:/data
    stop_grace_period: 30s
    restart: unless-stopped
volumes:
  granflow-data:

# The shared store on one host: PostgreSQL, two granflow servers on it and a worker.
#   GRANFLOW_TOKEN=... docker compose -f deploy/compose-postgres.yaml up --scale worker=2
# Server A answers on 127.0.0.1:8080, server B on 127.0.0.1:8081; either shows every job.
x-granflow: &granflow
  build: {context: .., dockerfile: Dockerfile}
  image: granflow:0.1.0
  environment:
    GRANFLOW_STORE: postgres://granflow:granflow@postgres:5432/granflow
    GRANFLOW_TOKEN: ${GRANFLOW_TOKEN:?set GRANFLOW_TOKEN}
  depends_on:
    postgres: {condition: service_healthy}
  stop_grace_period: 30s
  restart: unless-stopped
  tmpfs: [/tmp]
services:
  postgres:
    image: postgres:15
    environment: {POSTGRES_USER: granflow, POSTGRES_PASSWORD: granflow, POSTGRES_DB: granflow}
    healthcheck:
      test: [CMD, pg_isready, -U, granflow, -d, granflow]
      interval: 2s
      retries: 30
    volumes:
      - postgres-data:/var/lib/postgresql/data
  server-a:
    <<: *granflow
    command: [serve, --http, "0.0.0.0:8080", --grpc, "0.0.0.0:50051"]
    ports: ["127.0.0.1:8080:8080", "127.0.0.1:50051:50051"]
  server-b:
    <<: *granflow
    command: [serve, --http, "0.0.0.0:8080", --grpc, "0.0.0.0:50051"]
    ports: ["127.0.0.1:8081:8080", "127.0.0.1:50052:50051"]
  worker:
    <<: *granflow
    command: [worker]
volumes:
  postgres-data:

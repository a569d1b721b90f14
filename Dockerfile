# granflow serve in a small image: built with the Rust toolchain, run on Debian slim
# as a non-root user with the job store on a volume.
#   docker build -t granflow .
#   docker run -p 8080:8080 -p 50051:50051 -e GRANFLOW_TOKEN=change-me -v granflow-data:/data granflow
# (it listens on all interfaces inside the container, so it needs a token)

FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked --bin granflow \
 && strip target/release/granflow

FROM debian:bookworm-slim
# the binary needs only glibc, libm and libgcc_s: SQLite and protoc are compiled in
RUN useradd --system --uid 10001 --user-group --home-dir /data --no-create-home granflow \
 && mkdir /data && chown granflow:granflow /data
COPY --from=build /src/target/release/granflow /usr/local/bin/granflow
USER 10001:10001
VOLUME /data
EXPOSE 8080 50051
HEALTHCHECK --interval=10s --timeout=4s --start-period=5s --retries=3 \
  CMD ["granflow", "health", "--http", "127.0.0.1:8080"]
ENTRYPOINT ["granflow"]
CMD ["serve", "--http", "0.0.0.0:8080", "--grpc", "0.0.0.0:50051", "--data", "/data"]

# BioGlove server image: one static-ish binary, SQLite on a volume, non-root.
# Build:  docker build -t bioglove .
# Run:    docker run -p 8080:8080 -v bioglove-data:/data bioglove
# PostgreSQL instead of SQLite: -e BIOGLOVE_DATABASE_URL=postgres://user:pass@host/db

FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
# build.rs compiles the evaluation page's WebAssembly module for this target.
RUN rustup target add wasm32-unknown-unknown \
    && cargo build --release --locked --bin bioglove \
    && cp target/release/bioglove /usr/local/bin/bioglove

FROM debian:bookworm-slim AS runtime
RUN apt-get update \
    && apt-get install -y --no-install-recommends ca-certificates \
    && rm -rf /var/lib/apt/lists/* \
    && useradd --system --uid 10001 --home-dir /data --create-home bioglove
COPY --from=build /usr/local/bin/bioglove /usr/local/bin/bioglove
USER bioglove
WORKDIR /data
VOLUME ["/data"]
ENV BIOGLOVE_BIND=0.0.0.0:8080 \
    BIOGLOVE_DATABASE_URL=sqlite:///data/bioglove.db \
    BIOGLOVE_LOG=info
EXPOSE 8080
CMD ["bioglove", "serve"]

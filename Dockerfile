# rotordiag: multi-stage build. The base images are build arguments so that the image also
# builds where no registry can be reached (docker/smoke-test.sh makes local ones).
ARG BUILDER_IMAGE=rust:1.95-slim-bookworm
ARG RUNTIME_IMAGE=debian:bookworm-slim

FROM ${BUILDER_IMAGE} AS builder
WORKDIR /build
# Dependencies first, in a layer of their own: a change to the sources does not rebuild them.
# Every [[bench]] of Cargo.toml, and the test binary, gets an empty stand-in, so that the
# manifest parses (the tests stay out of the image). The build flags (.cargo/config.toml) come
# with the manifest, so that the image's service runs the engine the benches measure.
COPY Cargo.toml Cargo.lock ./
COPY core/Cargo.toml ./core/
COPY .cargo ./.cargo
RUN mkdir -p src core/src benches tests/it \
    && echo 'fn main() {}' > src/main.rs \
    && echo 'fn main() {}' > tests/it/main.rs \
    && touch src/lib.rs core/src/lib.rs \
    && awk '/^\[\[bench\]\]/ { getline; gsub(/"/, "", $3); print "fn main() {}" > ("benches/" $3 ".rs") }' Cargo.toml \
    && cargo build --release --locked \
    && rm -rf src core/src benches
COPY core/src ./core/src
COPY src ./src
COPY benches ./benches
RUN touch src/main.rs src/lib.rs core/src/lib.rs && cargo build --release --locked

FROM ${RUNTIME_IMAGE}
RUN useradd --uid 10001 --user-group --home-dir /var/lib/rotordiag --create-home --shell /usr/sbin/nologin rotordiag
COPY --from=builder /build/target/release/rotordiag /usr/local/bin/rotordiag
# Inside the container the service listens on every interface; the database is on a volume.
ENV ROTORDIAG_LISTEN=0.0.0.0:8080 \
    ROTORDIAG_DATABASE=/var/lib/rotordiag/rotordiag.db
VOLUME ["/var/lib/rotordiag"]
USER 10001:10001
WORKDIR /var/lib/rotordiag
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=5s --start-period=5s --retries=3 \
    CMD ["rotordiag", "healthcheck", "--timeout", "3"]
ENTRYPOINT ["rotordiag"]
CMD ["serve"]

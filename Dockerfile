# Build: the release binary, with the locked dependency versions.
FROM rust:1.95-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p swatch --bin swatch

# Run: a slim Debian with the binary alone, as a non-root user.
FROM debian:bookworm-slim
RUN useradd --system --uid 10001 --no-create-home --shell /usr/sbin/nologin swatch
COPY --from=build /src/target/release/swatch /usr/local/bin/swatch
USER swatch
# MALLOC_ARENA_MAX=2: glibc otherwise keeps up to 8 heaps per core for the
# render threads, and a long run's RSS steps up as new ones fill (a 10-minute
# soak: 74 -> 90 MiB, +21 %); with two it stayed at 41-53 MiB, same req/s.
ENV SWATCH_ADDR=0.0.0.0:8080 \
    RUST_LOG=info \
    MALLOC_ARENA_MAX=2
EXPOSE 8080
# The runtime image has no curl: the binary checks itself (on SWATCH_ADMIN_ADDR
# when that is set: health and metrics then live on their own port).
HEALTHCHECK --interval=10s --timeout=3s --start-period=2s --retries=3 \
    CMD ["/usr/local/bin/swatch", "healthcheck"]
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/swatch"]
CMD ["serve"]

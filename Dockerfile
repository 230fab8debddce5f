# The image examples/k8s/campaign-indexed-job.yaml runs: the dfsim binary on a slim Debian.
#
#   docker build -t dfsim:0.1.0 .
#   docker run --rm -v "$PWD/results:/results" dfsim:0.1.0 run /opt/dfsim/campaigns/smoke.toml --out /results/smoke
#
# The binary picks its SIMD path at run time (AVX2/AVX-512 when the CPU has them), so one
# image serves every x86-64 node of a cluster.
FROM rust:1.89-slim-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked && cp target/release/dfsim /usr/local/bin/dfsim

FROM debian:bookworm-slim
COPY --from=build /usr/local/bin/dfsim /usr/local/bin/dfsim
# The shipped campaigns, for a first run without a ConfigMap.
COPY campaigns /opt/dfsim/campaigns
# No root needed: dfsim writes only into --out.
USER 65532:65532
ENTRYPOINT ["dfsim"]
CMD ["--help"]

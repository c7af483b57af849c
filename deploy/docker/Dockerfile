# The `visa` binary in a small image: built by the same deploy/setup.sh that CI proves, then
# copied into debian:bookworm-slim with only the runtime libraries it links, as a non-root user.
#
#   docker build -f deploy/docker/Dockerfile -t visa:latest .
#   docker run --rm visa:latest version
#
# Not built here (no Docker engine on the development machines); every step below is a step
# deploy/setup.sh and deploy/run-tests.sh already run in CI, plus the ldd -> dpkg lookup.

FROM debian:bookworm-slim AS build
WORKDIR /src
COPY deploy/setup.sh deploy/setup.sh
RUN bash deploy/setup.sh && rm -rf /var/lib/apt/lists/*
COPY . .
RUN cmake --preset default -DVISA_BUILD_TESTS=OFF -DVISA_BUILD_BENCH=OFF \
 && cmake --build --preset default --target visa \
 && bash deploy/docker/runtime-packages.sh build/bin/visa > /runtime-packages.txt

FROM debian:bookworm-slim
COPY --from=build /runtime-packages.txt /tmp/runtime-packages.txt
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      ca-certificates $(cat /tmp/runtime-packages.txt) \
 && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages.txt \
 && useradd --system --uid 10001 --home-dir /var/lib/visa --create-home visa
COPY --from=build /src/build/bin/visa /usr/local/bin/visa
USER 10001:10001
WORKDIR /var/lib/visa
ENTRYPOINT ["/usr/local/bin/visa"]
CMD ["--help"]

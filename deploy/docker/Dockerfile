# The `visa` image: visa, visa_vlm_sim, visa_gen_dataset, visa_noisy_detections, visa_train_demo
# and visa-publish-bank
# on Debian 12, as the non-root user 10001. The build stage installs only what compiling needs
# (`deploy/setup.sh build`), the final stage only what running needs (`deploy/setup.sh runtime`).
#
#   bash deploy/docker/test-image.sh        # the base from the apt mirror, this image, a demo run
#   podman build -f deploy/docker/Dockerfile --build-arg BASE=debian:bookworm-slim -t visa:0.1.0 .
#
# BASE is any Debian 12 image: test-image.sh makes one with mmdebstrap from Debian's packages
# (no image registry needed); where a registry is reachable debian:bookworm-slim does as well.
ARG BASE=localhost/visa-base:bookworm

FROM ${BASE} AS build
# Under /work, as the development trees: a compiler cache mounted at /ccache (test-image.sh
# mounts the host's) then finds the objects those trees compiled (ccache's base_dir).
WORKDIR /work/visa
COPY deploy/setup.sh deploy/setup.sh
RUN bash deploy/setup.sh build && rm -rf /var/lib/apt/lists/*
COPY . .
ARG VISA_GIT_REVISION=unknown
RUN export VISA_GIT_REVISION CCACHE_DIR=/ccache CCACHE_BASEDIR=/work \
 && if [ ! -w /ccache ]; then export CCACHE_DISABLE=1; fi \
 && cmake --preset default -DVISA_BUILD_TESTS=OFF -DVISA_BUILD_BENCH=OFF \
 && cmake --build --preset default \
      --target visa visa_vlm_sim_bin visa_gen_dataset visa_noisy_detections visa_train_demo \
 && cmake --install build --prefix /opt/visa --component tools \
 && strip /opt/visa/bin/visa /opt/visa/bin/visa_vlm_sim /opt/visa/bin/visa_gen_dataset \
      /opt/visa/bin/visa_noisy_detections /opt/visa/bin/visa_train_demo

FROM ${BASE}
COPY deploy/setup.sh /tmp/setup.sh
RUN bash /tmp/setup.sh runtime \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/archives/*.deb /tmp/setup.sh \
 && useradd --system --uid 10001 --user-group --home-dir /var/lib/visa --create-home visa
COPY --from=build /opt/visa/bin/ /usr/local/bin/
USER 10001:10001
WORKDIR /var/lib/visa
ENTRYPOINT ["/usr/local/bin/visa"]
CMD ["--help"]

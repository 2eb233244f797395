# syntax=docker/dockerfile:1
# e2eaff container image: one image for e2eaff-server, sim_worker and
# e2eaffctl (deploy/README.md, "Container image"). Build from the repository
# root (the build context is the whole tree; Dockerfile.dockerignore next to
# this file trims it):
#   docker build -f deploy/docker/Dockerfile -t e2eaff:0.1.0 .
# Run:
#   docker run --rm e2eaff:0.1.0 e2eaff-server --config /opt/e2eaff/share/e2eaff/configs/<preset>.json \
#     --run-dir /var/lib/e2eaff/run --listen 0.0.0.0:50051 --token-file /run/secrets/token
#   docker run --rm e2eaff:0.1.0 sim_worker --server HOST:50051 --token-file /run/secrets/token
#
# Stage 1 builds with exactly the packages of scripts/install-deps.sh (by
# running it) and installs into /opt/e2eaff; stage 2 is debian:12 with only
# the runtime libraries of runtime-packages.txt, the installed tree, and a
# non-root user. Debian's libtorch is CPU-only; a GPU image needs a CUDA
# LibTorch (README, "GPU learner").

ARG DEBIAN_IMAGE=debian:12

FROM ${DEBIAN_IMAGE} AS build
ENV DEBIAN_FRONTEND=noninteractive
# The dependency layer depends only on the package list, so it stays cached
# across source changes.
COPY scripts/install-deps.sh /src/scripts/install-deps.sh
RUN bash /src/scripts/install-deps.sh
COPY . /src
WORKDIR /src
ARG E2EAFF_JOBS=
# (install-deps.sh again, now with dashboard/package-lock.json: npm ci of the
# page's vendored libraries, which the build compiles into the server.)
RUN bash scripts/install-deps.sh \
 && E2EAFF_BUILD_DIR=/src/build E2EAFF_JOBS="${E2EAFF_JOBS:-$(nproc)}" \
      bash scripts/build.sh -DCMAKE_BUILD_TYPE=Release \
        -DE2EAFF_BUILD_TESTS=OFF -DE2EAFF_BUILD_BENCH=OFF \
 && cmake --install build --prefix /opt/e2eaff --strip \
 && test -x /opt/e2eaff/bin/e2eaff-server \
 && test -x /opt/e2eaff/bin/sim_worker \
 && test -x /opt/e2eaff/bin/e2eaffctl
# Fails the build when a binary needs a library whose package the final
# stage would not install.
RUN bash deploy/docker/check-runtime-deps.sh /opt/e2eaff deploy/docker/runtime-packages.txt

FROM ${DEBIAN_IMAGE} AS runtime
ENV DEBIAN_FRONTEND=noninteractive
COPY deploy/docker/runtime-packages.txt /tmp/runtime-packages.txt
RUN apt-get update -qq \
 && sed -e 's/#.*//' /tmp/runtime-packages.txt | xargs apt-get install -y -qq --no-install-recommends \
 && rm -rf /var/lib/apt/lists/* /tmp/runtime-packages.txt
# The same numeric user and group as the Kubernetes manifests
# (runAsUser/runAsGroup/fsGroup 10001).
RUN groupadd --system --gid 10001 e2eaff \
 && useradd --system --uid 10001 --gid 10001 --home-dir /var/lib/e2eaff \
      --no-create-home --shell /usr/sbin/nologin e2eaff \
 && install -d -o 10001 -g 10001 -m 0750 /var/lib/e2eaff /var/lib/e2eaff/run /var/cache/e2eaff
COPY --from=build /opt/e2eaff /opt/e2eaff
COPY --from=build /src/deploy/docker/check-runtime-deps.sh /opt/e2eaff/share/e2eaff/check-runtime-deps.sh
# The slim image must resolve every library of every binary, and start them.
RUN E2EAFF_CHECK_LDD=1 bash /opt/e2eaff/share/e2eaff/check-runtime-deps.sh /opt/e2eaff /dev/null \
 && /opt/e2eaff/bin/e2eaffctl --version \
 && /opt/e2eaff/bin/e2eaff-server --help >/dev/null \
 && /opt/e2eaff/bin/sim_worker --help >/dev/null

ENV PATH=/opt/e2eaff/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
USER 10001:10001
WORKDIR /var/lib/e2eaff
# The learner's run directory (checkpoints): mount a volume here.
VOLUME ["/var/lib/e2eaff/run"]
EXPOSE 50051
ENTRYPOINT ["/usr/bin/tini", "--"]
CMD ["e2eaff-server", "--help"]

# macmappo image: Debian 12, built from this repository in a build stage; the runtime stage has
# only the binaries, the configs and the libraries they load (no compilers, no ccache cache),
# and runs as an unprivileged user. Keys and run directories are mounted, never baked in
# (.dockerignore keeps deploy/keys/ and every *.key file out of the build context).
FROM debian:12 AS build
COPY scripts/install_deps.sh /tmp/install_deps.sh
RUN bash /tmp/install_deps.sh --build && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . /src
RUN cmake -S . -B build -DCMAKE_BUILD_TYPE=Release && cmake --build build -j"$(nproc)" --target macmappo

FROM debian:12
COPY scripts/install_deps.sh /tmp/install_deps.sh
RUN bash /tmp/install_deps.sh --runtime && rm -rf /var/lib/apt/lists/* /tmp/install_deps.sh
RUN useradd --create-home --uid 10001 macmappo
COPY --from=build /src/build/bin/macmappo /src/build/bin/macmappo-worker /usr/local/bin/
COPY --from=build /src/configs /src/configs
RUN install -d -o macmappo /runs
USER macmappo
WORKDIR /home/macmappo
ENTRYPOINT ["/usr/local/bin/macmappo"]

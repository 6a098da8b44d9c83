# macmappo image: Debian 12 with the same packages as scripts/install_deps.sh, built from this
# repository, running as an unprivileged user. Keys and configs are mounted, never baked in.
FROM debian:12
COPY scripts/install_deps.sh /tmp/install_deps.sh
RUN bash /tmp/install_deps.sh && rm -rf /var/lib/apt/lists/* /tmp/install_deps.sh
RUN useradd --create-home --uid 10001 macmappo
WORKDIR /src
COPY . /src
RUN cmake -S . -B build -DCMAKE_BUILD_TYPE=Release && cmake --build build -j"$(nproc)" --target macmappo \
    && install -m 0755 build/bin/macmappo build/bin/macmappo-worker /usr/local/bin/ \
    && install -d -o macmappo /src/configs /runs \
    && rm -rf build
USER macmappo
WORKDIR /home/macmappo
ENTRYPOINT ["/usr/local/bin/macmappo"]

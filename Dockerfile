# dmask's image: Debian 12 with the packages scripts/setup.sh installs (it is
# run here, so the list has one owner), a Release build of dmask (with
# dmask-net beside it) and dmask-client on PATH, the shipped models, and a
# non-root user. Build from the repository root:
#   podman build -t dmask:latest .        (or docker build; docs/deploy.md)
FROM debian:12

# The build tree stays in the image: dmask-net finds the shipped models
# (models/) by the source path compiled into it, and dmask finds dmask-net
# and the image codec module beside its own binary.
COPY . /opt/dmask
WORKDIR /opt/dmask
RUN rm -rf build out bench/out \
 && bash scripts/setup.sh dmask dmask-client \
 && ln -s /opt/dmask/build/cli/dmask /usr/local/bin/dmask \
 && ln -s /opt/dmask/build/client/dmask-client /usr/local/bin/dmask-client \
 && find build -name CMakeFiles -type d -prune -exec rm -rf {} + \
 && find build -name '*.a' -delete \
 && rm -rf /var/lib/apt/lists/* \
 && useradd --create-home --uid 10001 --shell /usr/sbin/nologin dmask

USER dmask
WORKDIR /home/dmask
# 50051: dmask serve --listen 0.0.0.0:50051 (gRPC, grpc.health.v1 included).
EXPOSE 50051
ENTRYPOINT ["dmask"]
CMD ["--help"]

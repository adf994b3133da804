# One image for every node of the rig (emulated or real devices).
#   docker build -f docker/Dockerfile -t cdf-teleop .                  (base python:3.11-slim)
#   docker build --build-arg BASE=cdf-base:bookworm -f docker/Dockerfile -t cdf-teleop .
#                                           (no registry: docker/base-offline.sh builds that base)
#   docker build --build-arg EXTRAS=arm -f docker/Dockerfile -t cdf-teleop-arm .
#                                           (+ the optional extras named, pinned in constraints-<extra>.txt)
# Stage 1 installs the package and its pinned dependencies (docker/constraints.txt) into a
# venv; stage 2 is the base plus that venv, a non-root user and the rig files. Nothing of
# the source tree is left in the image: nodes run the installed package.
ARG BASE=python:3.11-slim
ARG EXTRAS=""

FROM ${BASE} AS build
ARG EXTRAS
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_CONSTRAINT=/tmp/constraints.txt
COPY docker/constraints.txt /tmp/constraints.txt
# dependencies first, in their own layer: a source change does not download them again
RUN python -m venv /opt/cdf && /opt/cdf/bin/pip install -q -r /tmp/constraints.txt
COPY docker/constraints-*.txt /tmp/
RUN for extra in $(echo "$EXTRAS" | tr ',' ' '); do \
      /opt/cdf/bin/pip install -q -r "/tmp/constraints-$extra.txt" || exit 1; done
COPY . /src
RUN /opt/cdf/bin/pip install -q --no-deps /src && /opt/cdf/bin/pip check \
 # rerun's native viewer (280 MB) needs a display; containers serve the web viewer instead
 && rm -f /opt/cdf/lib/python3*/site-packages/rerun_cli/rerun \
 && find /opt/cdf -name __pycache__ -prune -exec rm -rf {} +

FROM ${BASE}
ENV PATH=/opt/cdf/bin:$PATH PYTHONUNBUFFERED=1 PYTHONDONTWRITEBYTECODE=1 \
    CDF_HEARTBEAT_DIR=/tmp/cdf-heartbeat
COPY --from=build /opt/cdf /opt/cdf
COPY rigs /etc/cdf/rigs
RUN useradd --create-home --uid 1000 cdf && mkdir -p /data && chown cdf /data
USER cdf
WORKDIR /home/cdf
ENTRYPOINT ["cdf"]
CMD ["--help"]

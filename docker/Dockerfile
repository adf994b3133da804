# One image for every node of the rig (emulated or real devices).
FROM python:3.11-slim
ENV PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /app
COPY pyproject.toml README.md keyexprs.md ./
COPY cdf_fabric cdf_fabric
COPY cdf_cli cdf_cli
COPY glove_bridge glove_bridge
COPY hand_bridges hand_bridges
COPY arm_tracker arm_tracker
COPY haptics haptics
COPY episode_recorder episode_recorder
COPY rig_monitor rig_monitor
COPY rigs rigs
RUN pip install . && useradd --create-home --uid 1000 cdf && mkdir -p /data && chown cdf /data
USER cdf
ENTRYPOINT ["cdf"]
CMD ["--help"]

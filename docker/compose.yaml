# The emulated bimanual rig: every node in its own container, one image.
# Validate without a Docker engine: docker-compose -f docker/compose.yaml config -q
# Each service runs its host's share of rigs/compose.toml; tests/test_deploy.py runs the very
# same commands (and the same health checks) without Docker, and, where an engine can be
# started, runs this file for real.
#
# The two arms (emulated backend: IK with mink on MuJoCo) run in the "arms" profile, from an
# image with the `arm` extra (cdf-teleop-arm, about 200 MB more):
#   docker-compose -f docker/compose.yaml --profile arms up -d
#
# Environment (all optional):
#   CDF_BASE_IMAGE   base of the image build (default python:3.11-slim; docker/base-offline.sh
#                    builds cdf-base:bookworm for machines without a registry)
#   CDF_ROUTER_BIND  host address the router port is published on (default 127.0.0.1: only
#                    this machine; any other address needs the TLS router of `cdf certs`,
#                    see docs/deploy.md)
#   CDF_VIEWER_BIND  host address the web viewer's two ports are published on (default 0.0.0.0)
#   CDF_WEB_HOST     the address browsers use to reach this machine, printed in the viewer URL
#   CDF_ROUTER_PORT, CDF_WEB_PORT, CDF_GRPC_PORT   host ports (defaults 7447, 9090, 9876)

x-node: &node
  image: cdf-teleop:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      BASE: ${CDF_BASE_IMAGE:-python:3.11-slim}
  restart: unless-stopped
  stop_grace_period: 20s

x-arm-node: &arm-node
  <<: *node
  image: cdf-teleop-arm:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      BASE: ${CDF_BASE_IMAGE:-python:3.11-slim}
      EXTRAS: arm
  profiles: ["arms"]

# Liveness = the heartbeat file the node's loop rewrites (cdf_fabric/heartbeat.py), read
# by the shell: no Python, no Zenoh session per check. Unhealthy after 3 s without a beat.
x-health: &health
  interval: 10s
  timeout: 3s
  retries: 3
  start_period: 30s

services:
  router:
    <<: *node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "router"]
    ports:
      - "${CDF_ROUTER_BIND:-127.0.0.1}:${CDF_ROUTER_PORT:-7447}:7447"
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/router.both.hb) )) -lt 3000000000"]
  glove-left:
    <<: *node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "glove-left"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/glove.left.hb) )) -lt 3000000000"]
  glove-right:
    <<: *node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "glove-right"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/glove.right.hb) )) -lt 3000000000"]
  hand-left:
    <<: *node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "hand-left"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/hand.left.hb) )) -lt 3000000000"]
  hand-right:
    <<: *node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "hand-right"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/hand.right.hb) )) -lt 3000000000"]
  tracker:
    <<: *node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "tracker"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/tracker.both.hb) )) -lt 3000000000"]
  haptics:
    <<: *node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "haptics"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/haptics.both.hb) )) -lt 3000000000"]
  cameras:
    <<: *node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "cameras"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/camera.head.hb) )) -lt 3000000000"]
  monitor:
    <<: *node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "monitor"]
    depends_on:
      router:
        condition: service_healthy
    environment:
      CDF_WEB_HOST: ${CDF_WEB_HOST:-localhost}
    ports:
      - "${CDF_VIEWER_BIND:-0.0.0.0}:${CDF_WEB_PORT:-9090}:9090"     # the viewer page
      - "${CDF_VIEWER_BIND:-0.0.0.0}:${CDF_GRPC_PORT:-9876}:9876"    # the data it reads
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/monitor.both.hb) )) -lt 15000000000"]   # niced: cdf_cli/launch/rig.py HANG_TIMEOUT_S
  recorder:
    <<: *node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "recorder"]
    depends_on:
      router:
        condition: service_healthy
    working_dir: /data          # the rig file's relative --out lands in the volume
    stop_grace_period: 60s      # a stop mid-episode writes that episode before exiting
    volumes:
      - episodes:/data
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/recorder.both.hb) )) -lt 3000000000"]
  arm-left:
    <<: *arm-node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "arm-left"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/arm_teleop.left.hb) )) -lt 3000000000"]
  arm-right:
    <<: *arm-node
    command: ["launch", "/etc/cdf/rigs/compose.toml", "--host", "arm-right"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      <<: *health
      test: ["CMD-SHELL", "test $$(( $$(date +%s%N) - $$(cat $$CDF_HEARTBEAT_DIR/arm_teleop.right.hb) )) -lt 3000000000"]

volumes:
  episodes: {}

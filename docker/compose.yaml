# The emulated bimanual rig: every node in its own container, one image.
# Validate without a Docker engine: docker-compose -f docker/compose.yaml config -q
# Each service runs its host's share of rigs/compose.toml; tests/test_deploy.py runs the very
# same commands without Docker, so this file cannot drift from the CLI.

x-node: &node
  image: cdf-teleop:latest
  build:
    context: ..
    dockerfile: docker/Dockerfile
  restart: unless-stopped

services:
  router:
    <<: *node
    command: ["launch", "/app/rigs/compose.toml", "--host", "router"]
    healthcheck:
      test: ["CMD", "cdf", "doctor", "--connect", "tcp/127.0.0.1:7447", "--duration", "2", "--expect", "router/both"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 10s
  glove-left:
    <<: *node
    command: ["launch", "/app/rigs/compose.toml", "--host", "glove-left"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "cdf", "doctor", "--connect", "tcp/router:7447", "--duration", "2", "--expect", "glove/left"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 10s
  glove-right:
    <<: *node
    command: ["launch", "/app/rigs/compose.toml", "--host", "glove-right"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "cdf", "doctor", "--connect", "tcp/router:7447", "--duration", "2", "--expect", "glove/right"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 10s
  hand-left:
    <<: *node
    command: ["launch", "/app/rigs/compose.toml", "--host", "hand-left"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "cdf", "doctor", "--connect", "tcp/router:7447", "--duration", "2", "--expect", "hand/left"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 10s
  hand-right:
    <<: *node
    command: ["launch", "/app/rigs/compose.toml", "--host", "hand-right"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "cdf", "doctor", "--connect", "tcp/router:7447", "--duration", "2", "--expect", "hand/right"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 10s
  tracker:
    <<: *node
    command: ["launch", "/app/rigs/compose.toml", "--host", "tracker"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "cdf", "doctor", "--connect", "tcp/router:7447", "--duration", "2", "--expect", "tracker/both"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 10s
  haptics:
    <<: *node
    command: ["launch", "/app/rigs/compose.toml", "--host", "haptics"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "cdf", "doctor", "--connect", "tcp/router:7447", "--duration", "2", "--expect", "haptics/both"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 10s
  cameras:
    <<: *node
    command: ["launch", "/app/rigs/compose.toml", "--host", "cameras"]
    depends_on:
      router:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "cdf", "doctor", "--connect", "tcp/router:7447", "--duration", "2", "--expect", "camera/head"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 10s
  monitor:
    <<: *node
    command: ["launch", "/app/rigs/compose.toml", "--host", "monitor"]
    depends_on:
      router:
        condition: service_healthy
    ports:
      - "9090:9090"
    healthcheck:
      test: ["CMD", "cdf", "doctor", "--connect", "tcp/router:7447", "--duration", "2", "--expect", "monitor/both"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 10s
  recorder:
    <<: *node
    command: ["launch", "/app/rigs/compose.toml", "--host", "recorder"]
    depends_on:
      router:
        condition: service_healthy
    volumes:
      - episodes:/data
    healthcheck:
      test: ["CMD", "cdf", "doctor", "--connect", "tcp/router:7447", "--duration", "2", "--expect", "recorder/both"]
      interval: 10s
      timeout: 8s
      retries: 3
      start_period: 10s

volumes:
  episodes: {}

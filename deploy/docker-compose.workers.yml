# Workers only, for a second docker host, against a learner elsewhere (a compose learner or
# `macmappo learner`):
#   LEARNER_HOST=10.0.0.5 MACMAPPO_WORKERS=8 docker-compose -f deploy/docker-compose.workers.yml up --build
# LEARNER_HOST (required) is the learner machine's address; MACMAPPO_PORT, MACMAPPO_KEYS,
# MACMAPPO_WORKER_KEY, MACMAPPO_LEARNER_PUB as in docker-compose.yml (the keys directory needs
# workers/compose.key and learner.pub; its public half must be in the learner's allow list).
# Without keys: --env-file deploy/insecure.env (the learner must run with --insecure).
# MACMAPPO_WORKERS: worker processes (0: one per core of this host).
version: "3.8"

services:
  worker:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: macmappo:latest
    environment:
      MACMAPPO_LEARNER: tcp://${LEARNER_HOST:?set LEARNER_HOST to the learner machine's address}:${MACMAPPO_PORT:-5555}
      MACMAPPO_CURVE_SECRET: ${MACMAPPO_WORKER_KEY-/keys/workers/compose.key}
      MACMAPPO_CURVE_SERVER: ${MACMAPPO_LEARNER_PUB-/keys/learner.pub}
    volumes:
      - ${MACMAPPO_KEYS:-./keys}:/keys:ro
    command:
      - worker
      - --processes
      - "${MACMAPPO_WORKERS:-0}"
    restart: on-failure
    healthcheck:
      test: ["CMD", "bash", "-c", "grep -qs macmappo-worker /proc/[0-9]*/cmdline"]
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 30s
    stop_signal: SIGINT
    stop_grace_period: 30s

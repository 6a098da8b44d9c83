# One learner and its workers on one docker host:
#   docker-compose -f deploy/docker-compose.yml up --build                                  (CURVE keys)
#   docker-compose --env-file deploy/insecure.env -f deploy/docker-compose.yml up --build   (no keys)
# Workers on a second docker host: deploy/docker-compose.workers.yml. Settings come from
# environment variables (or an --env-file):
#   MACMAPPO_CONFIG   config file inside the image (default configs/simple_spread_macro.conf)
#   MACMAPPO_RUN      run directory name under the runs volume (default run)
#   MACMAPPO_PORT     learner port P; P+1 and P+2 are used as well (default 5555)
#   MACMAPPO_WORKERS  worker processes the worker service runs (its host launcher), and so the
#                     learner's --expected-workers (default 2)
#   MACMAPPO_KEYS     host directory with the CURVE keys, mounted read-only at /keys (default
#                     ./keys next to this file): learner.key + learner.pub for the learner, and
#                     workers/*.pub (allowed) plus workers/compose.key, the key the workers share.
#                     Make them with `macmappo keygen --out deploy/keys/learner` and
#                     `macmappo keygen --out deploy/keys/workers/compose`, readable by uid 10001.
#                     Without keys: --env-file deploy/insecure.env (every key variable empty and
#                     MACMAPPO_INSECURE=1; the learner then warns: anyone who reaches the ports
#                     can send data).
# The learner restarts after a crash and resumes its run (--auto-resume); both services have
# healthchecks (the learner's port accepts connections; the launcher has live workers).
version: "3.8"

services:
  learner:
    build:
      context: ..
      dockerfile: deploy/Dockerfile
    image: macmappo:latest
    command:
      - learner
      - --bind
      - tcp://0.0.0.0:${MACMAPPO_PORT:-5555}
      - --run-dir
      - /runs/${MACMAPPO_RUN:-run}
      - --auto-resume
      - --config
      - /src/${MACMAPPO_CONFIG:-configs/simple_spread_macro.conf}
      - --expected-workers
      - "${MACMAPPO_WORKERS:-2}"
    environment:
      MACMAPPO_CURVE_SECRET: ${MACMAPPO_CURVE_SECRET-/keys/learner.key}
      MACMAPPO_CURVE_ALLOW: ${MACMAPPO_CURVE_ALLOW-/keys/workers}
      MACMAPPO_INSECURE: ${MACMAPPO_INSECURE:-0}
    volumes:
      - runs:/runs
      - ${MACMAPPO_KEYS:-./keys}:/keys:ro
    ports:
      - "${MACMAPPO_PORT:-5555}-${MACMAPPO_PORT_LAST:-5557}:${MACMAPPO_PORT:-5555}-${MACMAPPO_PORT_LAST:-5557}"
    restart: on-failure
    healthcheck:
      test: ["CMD", "bash", "-c", "exec 3<> /dev/tcp/127.0.0.1/${MACMAPPO_PORT:-5555}"]
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 30s
    stop_signal: SIGINT
    stop_grace_period: 60s

  worker:
    image: macmappo:latest
    depends_on:
      - learner
    environment:
      MACMAPPO_LEARNER: tcp://learner:${MACMAPPO_PORT:-5555}
      MACMAPPO_CURVE_SECRET: ${MACMAPPO_WORKER_KEY-/keys/workers/compose.key}
      MACMAPPO_CURVE_SERVER: ${MACMAPPO_LEARNER_PUB-/keys/learner.pub}
    volumes:
      - ${MACMAPPO_KEYS:-./keys}:/keys:ro
    command:
      - worker
      - --processes
      - "${MACMAPPO_WORKERS:-2}"
    restart: on-failure
    healthcheck:
      test: ["CMD", "bash", "-c", "grep -qs macmappo-worker /proc/[0-9]*/cmdline"]
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 30s
    stop_signal: SIGINT
    stop_grace_period: 30s

volumes:
  runs:

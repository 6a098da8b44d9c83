# One learner and N workers: `docker compose -f deploy/docker-compose.yml up --scale worker=N`.
# Settings come from environment variables (a .env file next to this one works too):
#   MACMAPPO_CONFIG   config file inside the image (default configs/simple_spread_macro.conf)
#   MACMAPPO_RUN      run directory name under the runs volume (default run)
#   MACMAPPO_PORT     learner port P; P+1 and P+2 are used as well (default 5555)
#   MACMAPPO_WORKERS  expected number of workers, for pacing and evaluation (default 2)
#   MACMAPPO_KEYS     host directory with the CURVE keys, mounted read-only at /keys (default
#                     ./keys next to this file): learner.key + learner.pub for the learner, and
#                     workers/*.pub (allowed) plus workers/compose.key, the key the scaled workers
#                     share. Make them with `macmappo keygen --out deploy/keys/learner` and
#                     `macmappo keygen --out deploy/keys/workers/compose`, readable by uid 10001.
#                     Without keys: MACMAPPO_CURVE_SECRET= MACMAPPO_WORKER_KEY= MACMAPPO_INSECURE=1
#                     (the learner then warns: anyone who reaches the ports can send data).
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
    stop_signal: SIGINT
    restart: on-failure

volumes:
  runs:

# One learner and SIMS simulators on one host, talking over an ipc:// socket in a shared volume,
# so nothing listens on a network interface (tether binds loopback or ipc only). docs/docker.md.
#   docker compose -f docker/compose.yaml up --build               # runs/compose, 2 simulators
#   SIMS=4 RUN=ddqn-a docker compose -f docker/compose.yaml up     # runs/ddqn-a, 4 simulators
#   docker compose -f docker/compose.yaml run --rm study           # configs/studies/paper.yaml
# Variables: CONFIG (configs/default.yaml), RUN (compose), SIMS (2), ENVS (2), STUDY (paper).
x-tether: &tether
  build: {context: .., dockerfile: docker/Dockerfile, target: full}  # the sim service: target sim
  init: true  # a small init as PID 1: signals reach tether, exited children are reaped
  volumes:
    - sockets:/run/tether
    - ../runs:/tether/runs
    - ../configs:/tether/configs:ro  # edit a config without rebuilding the image

services:
  learner:
    <<: *tether
    # Starts runs/$RUN, or continues it from its last resume point when it holds an unfinished
    # run (this container restarted); after a finished run it moves on to runs/$RUN-2, -3, ...
    entrypoint: [/bin/sh, docker/learner-entrypoint.sh]
    command: [learn, --config, "${CONFIG:-configs/default.yaml}", --run-dir, "runs/${RUN:-compose}",
              --set, "endpoint=ipc:///run/tether/learner.sock", --set, "sims.processes=${SIMS:-2}"]
    restart: on-failure  # exit 0 is a finished run; anything else resumes

  sim:
    <<: *tether
    build: {context: .., dockerfile: docker/Dockerfile, target: sim}  # no torch: a simulator needs none
    # Each replica is named sim-HOST-PID, HOST being its container: distinct per replica, and
    # the same after a restart, so a restarted simulator takes its old place in the run at once.
    command: [sim, --endpoint, "ipc:///run/tether/learner.sock", --envs, "${ENVS:-2}"]
    deploy: {replicas: "${SIMS:-2}"}  # `--scale sim=N` overrides it; keep SIMS=N beside it
    depends_on: [learner]
    restart: on-failure  # a crash, or a learner lost past the 60 s rejoin budget

  study:
    <<: *tether
    profiles: [study]  # only when asked for: `docker compose run study`
    volumes:
      - ../studies:/tether/studies
      - ../configs:/tether/configs:ro
    command: [study, "configs/studies/${STUDY:-paper}.yaml", --out, "/tether/studies/${STUDY:-paper}"]
    shm_size: 2gb  # Ray keeps its object store in /dev/shm (64 MB by default in a container)
    restart: "no"

volumes:
  sockets: {}

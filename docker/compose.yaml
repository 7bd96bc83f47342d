# One learner and two simulators on one host. They talk over an ipc:// socket in a shared
# volume, so nothing listens on a network interface (tether binds loopback or ipc only).
#   docker compose -f docker/compose.yaml up --build
x-tether: &tether
  build: {context: .., dockerfile: docker/Dockerfile}
  volumes: [sockets:/run/tether, ../runs:/tether/runs]

services:
  learner:
    <<: *tether
    command: [learn, --config, configs/default.yaml, --run-dir, runs/compose,
              --set, "endpoint=ipc:///run/tether/learner.sock", --set, sims.processes=2]
  sim-0:
    <<: *tether
    command: [sim, --endpoint, "ipc:///run/tether/learner.sock", --envs, "2", --name, sim-0]
  sim-1:
    <<: *tether
    command: [sim, --endpoint, "ipc:///run/tether/learner.sock", --envs, "2", --name, sim-1]

volumes:
  sockets: {}

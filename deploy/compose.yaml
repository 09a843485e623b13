# One service per role, all through the router, multicast off (deploy/zenoh/*.json5).
#   docker compose -f deploy/compose.yaml up --build
# The world waits (--wait-agents) for every robot's agent and the recorder before its first
# tick, then runs the scenario to its end; `docker compose down` stops the rest.
name: pursuit

x-client: &client
  image: pursuit:latest
  depends_on: [router]
  init: true            # forwards SIGINT/SIGTERM and reaps
  stop_signal: SIGINT   # every process closes its zenoh session on SIGINT

services:
  router:
    build: {context: .., dockerfile: deploy/Dockerfile}
    image: pursuit:latest
    command: ["router", "--zenoh-config", "deploy/zenoh/router.json5"]
    init: true
    stop_signal: SIGINT
    # Publish the router's port only to reach it from other machines:
    # ports: ["7447:7447"]

  world:
    <<: *client
    command: ["world", "scenarios/paper-s2.yaml", "--zenoh-config", "deploy/zenoh/client.json5",
              "--expect", "recorder", "--wait-agents", "60", "--summary", "/data/summary.json"]
    volumes: ["data:/data"]

  agents:
    <<: *client
    command: ["agents", "--all", "--zenoh-config", "deploy/zenoh/client.json5"]

  recorder:
    <<: *client
    command: ["record", "--out", "/data/run.mcap", "--zenoh-config", "deploy/zenoh/client.json5"]
    volumes: ["data:/data"]

volumes:
  data:

# The same processes `troublemaker up` starts, one container each, on a real Postgres and a
# real Mosquitto with the accounts and ACL `up` gives its own (mqtt_bridge/access.py): no
# anonymous client, a participant may publish only its own state and read only its own commands.
# Checked by tests/test_compose.py (`docker-compose config -q`).
version: "3.8"

x-env: &env
  DATABASE_URL: postgresql://troublemaker:${POSTGRES_PASSWORD:-troublemaker}@postgres:5432/troublemaker
  MQTT_URL: mqtt://mosquitto:1883
  # Each process takes its own account from here (written by the mqtt-credentials service).
  TM_MQTT_CREDENTIALS: /mqtt/credentials.json
  TM_FIELD_ID: ${TM_FIELD_ID:-field1}
  TM_ENV: ${TM_ENV:-development}
  TM_SECRET_KEY: ${TM_SECRET_KEY:-development-only-secret-change-me}
  TM_ADMIN_PASSWORD: ${TM_ADMIN_PASSWORD:-admin}

x-app: &app
  build: .
  image: troublemaker:latest
  environment: *env
  volumes:
    - mqtt:/mqtt:ro
  depends_on:
    postgres:
      condition: service_healthy
    mosquitto:
      condition: service_started
  restart: unless-stopped

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: troublemaker
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-troublemaker}
      POSTGRES_DB: troublemaker
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U troublemaker"]
      interval: 2s
      retries: 30

  # One shot, before the broker: accounts, password file and ACL into the shared volume.
  mqtt-credentials:
    build: .
    image: troublemaker:latest
    entrypoint: ["/deploy/mqtt-credentials.sh"]
    environment:
      TM_PARTICIPANTS: ${TM_PARTICIPANTS:-vut,t1,t2}
      TM_FIELD_ID: ${TM_FIELD_ID:-field1}
    volumes:
      - mqtt:/mqtt
      - ./deploy/mqtt-credentials.sh:/deploy/mqtt-credentials.sh:ro
    restart: "no"

  # Reached by the app containers on the compose network only (no port on the host); field
  # devices get their entry of credentials.json and a route to it.
  mosquitto:
    image: eclipse-mosquitto:2
    command: ["mosquitto", "-c", "/mqtt/mosquitto.conf"]
    volumes:
      - mqtt:/mqtt:ro
    depends_on:
      mqtt-credentials:
        condition: service_completed_successfully
    restart: unless-stopped

  api:
    <<: *app
    command: ["troublemaker", "api"]
    environment:
      <<: *env
      TM_API_HOST: 0.0.0.0
    ports:
      - "127.0.0.1:8000:8000"

  # Scales: `docker-compose up --scale worker=8`. Every replica takes real-time runs and the
  # draws of simulated (lockstep) campaigns from the one queue in Postgres; a replica killed
  # mid-draw has its draw retried by another (backend/worker/tasks.py). Keep it free of
  # container_name and host ports, or the replicas would clash.
  worker:
    <<: *app
    command: ["troublemaker", "worker"]

  bridge:
    <<: *app
    command: ["troublemaker", "bridge"]

  sim:
    <<: *app
    command: ["troublemaker", "sim", "--vut", "nominal"]

volumes:
  pgdata:
  mqtt:

# The same processes `troublemaker up` starts, one container each, on a real Postgres and a
# real Mosquitto.  Checked by tests/test_compose.py (`docker-compose config -q`).
version: "3.8"

x-env: &env
  DATABASE_URL: postgresql://troublemaker:${POSTGRES_PASSWORD:-troublemaker}@postgres:5432/troublemaker
  MQTT_URL: mqtt://mosquitto:1883
  TM_ENV: ${TM_ENV:-development}
  TM_SECRET_KEY: ${TM_SECRET_KEY:-development-only-secret-change-me}
  TM_ADMIN_PASSWORD: ${TM_ADMIN_PASSWORD:-admin}

x-app: &app
  build: .
  image: troublemaker:latest
  environment: *env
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

  mosquitto:
    image: eclipse-mosquitto:2
    volumes:
      - ./deploy/mosquitto.conf:/mosquitto/config/mosquitto.conf:ro

  api:
    <<: *app
    command: ["troublemaker", "api"]
    environment:
      <<: *env
      TM_API_HOST: 0.0.0.0
    ports:
      - "127.0.0.1:8000:8000"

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

# NavHealth on several machines' worth of parts: PostgreSQL, Redis, a one-shot migration,
# the API, and Celery workers (`docker compose up --scale worker=N`) sharing the raw-log volume.
x-navhealth: &navhealth
  build: .
  image: navhealth:latest
  environment:
    NAVHEALTH_DATABASE_URL: postgresql+psycopg://navhealth:navhealth@postgres:5432/navhealth
    NAVHEALTH_DATA_DIR: /data
    NAVHEALTH_QUEUE: celery
    NAVHEALTH_BROKER_URL: redis://redis:6379/0
    NAVHEALTH_SECRET_KEY: ${NAVHEALTH_SECRET_KEY:-change-me}
  volumes:
    - rawlogs:/data

services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: navhealth
      POSTGRES_PASSWORD: navhealth
      POSTGRES_DB: navhealth
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U navhealth -d navhealth"]
      interval: 5s
      timeout: 3s
      retries: 20

  redis:
    image: redis:7
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 3s
      retries: 20

  migrate:
    <<: *navhealth
    command: ["navhealth", "migrate"]
    restart: "no"
    depends_on:
      postgres:
        condition: service_healthy

  api:
    <<: *navhealth
    command: ["navhealth", "serve", "--host", "0.0.0.0", "--port", "8000"]
    ports:
      - "8000:8000"
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/healthz')"]
      interval: 10s
      timeout: 5s
      retries: 10

  worker:
    <<: *navhealth
    command: ["navhealth", "worker"]
    depends_on:
      migrate:
        condition: service_completed_successfully
      redis:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import redis; redis.Redis.from_url('redis://redis:6379/0').ping()"]
      interval: 15s
      timeout: 5s
      retries: 5

volumes:
  rawlogs:
  pgdata:

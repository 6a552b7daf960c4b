# Scale-out: PostgreSQL for data, Redis as Celery broker, one API, N workers.
#   docker compose up --build --scale worker=4
# The API prints the one-time admin login link on first start (docker compose logs api).
x-env: &env
  TIPOVER_DATABASE_URL: postgresql+psycopg://tipover:tipover@postgres:5432/tipover
  TIPOVER_WORKER: celery
  TIPOVER_BROKER_URL: redis://redis:6379/0

services:
  postgres:
    image: postgres:16
    environment: {POSTGRES_USER: tipover, POSTGRES_PASSWORD: tipover, POSTGRES_DB: tipover}
    volumes: [pgdata:/var/lib/postgresql/data]
    healthcheck: {test: ["CMD", "pg_isready", "-U", "tipover"], interval: 5s, retries: 10}
  redis:
    image: redis:7
    healthcheck: {test: ["CMD", "redis-cli", "ping"], interval: 5s, retries: 10}
  api:
    build: .
    environment: {<<: *env, TIPOVER_WORKERS: "0"}
    command: ["tipover", "serve", "--host", "0.0.0.0", "--port", "8000"]
    ports: ["8000:8000"]
    depends_on: {postgres: {condition: service_healthy}, redis: {condition: service_healthy}}
  worker:
    build: .
    environment: *env
    command: ["tipover", "worker", "--concurrency", "2"]
    depends_on: {api: {condition: service_healthy}}
    healthcheck: {disable: true}
volumes:
  pgdata:

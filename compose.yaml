# Scale-out: PostgreSQL for data, Redis as Celery broker, one API, N workers.
#   docker compose up --build --scale worker=4
# The API prints the one-time admin login link on first start (docker compose logs api), at
# TIPOVER_PUBLIC_URL: the address browsers open (default http://localhost:8000, the port
# published below; e.g. TIPOVER_PUBLIC_URL=https://tipover.example.org docker compose up).
# Every service restarts after a crash or a reboot of the host, unless stopped by hand.
x-env: &env
  TIPOVER_DATABASE_URL: postgresql+psycopg://tipover:tipover@postgres:5432/tipover
  TIPOVER_WORKER: celery
  TIPOVER_BROKER_URL: redis://redis:6379/0
  TIPOVER_PUBLIC_URL: ${TIPOVER_PUBLIC_URL:-http://localhost:8000}

services:
  postgres:
    image: postgres:16
    restart: unless-stopped
    environment: {POSTGRES_USER: tipover, POSTGRES_PASSWORD: tipover, POSTGRES_DB: tipover}
    volumes: [pgdata:/var/lib/postgresql/data]
    healthcheck: {test: ["CMD", "pg_isready", "-U", "tipover"], interval: 5s, retries: 10}
  redis:
    image: redis:7
    restart: unless-stopped
    healthcheck: {test: ["CMD", "redis-cli", "ping"], interval: 5s, retries: 10}
  api:
    build: .
    restart: unless-stopped
    environment: {<<: *env, TIPOVER_WORKERS: "0"}
    command: ["tipover", "serve", "--host", "0.0.0.0", "--port", "8000"]
    ports: ["8000:8000"]
    depends_on: {postgres: {condition: service_healthy}, redis: {condition: service_healthy}}
  worker:
    build: .
    restart: unless-stopped
    environment: *env
    command: ["tipover", "worker", "--concurrency", "2"]
    depends_on: {api: {condition: service_healthy}}
    healthcheck: {disable: true}
volumes:
  pgdata:

# The service with PostgreSQL; tiles and uploads on a named volume.
#   docker compose -f docker/compose.yml up --build
# then open http://127.0.0.1:8000
name: isohypse

services:
  db:
    image: postgres:15-bookworm
    environment:
      POSTGRES_USER: isohypse
      POSTGRES_PASSWORD: isohypse
      POSTGRES_DB: isohypse
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U isohypse -d isohypse"]
      interval: 5s
      timeout: 5s
      retries: 10
    restart: unless-stopped

  server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    environment:
      ISOHYPSE_DATABASE_URL: postgresql+psycopg://isohypse:isohypse@db:5432/isohypse
      ISOHYPSE_DATA_DIR: /data
      ISOHYPSE_WORKERS: "2"
      ISOHYPSE_MAX_UPLOAD_MB: "4096"
      # The names people type to reach it (README, "Before exposing the port"):
      # ISOHYPSE_ALLOWED_HOSTS: maps.example.org
    ports:
      - "127.0.0.1:8000:8000"
    volumes:
      - data:/data
    depends_on:
      db:
        condition: service_healthy
    restart: unless-stopped

volumes:
  pgdata:
  data:

# syntax=docker/dockerfile:1
# Isohypse service image. Build from the repository root:
#   docker build -f docker/Dockerfile -t isohypse .
# Stage 1 builds the web app with Node; stage 2 is a slim Python with Mesa's
# EGL (llvmpipe) for server-side thumbnails, running `isohypse serve`.

FROM node:22-bookworm-slim AS web
WORKDIR /src
COPY package.json package-lock.json ./
RUN npm ci --no-audit --no-fund --loglevel=error
COPY vite.config.ts tsconfig.json ./
COPY shaders ./shaders
COPY web ./web
RUN npm run build

FROM python:3.11-slim-bookworm AS app
# Mesa EGL + llvmpipe: the headless renderer works without a GPU. Versions are
# not pinned: Debian stable rotates patch versions and a pin would break builds.
# hadolint ignore=DL3008
RUN apt-get update \
 && apt-get install -y --no-install-recommends libegl1 libgl1-mesa-dri libegl-mesa0 libgles2 \
 && rm -rf /var/lib/apt/lists/*
COPY --from=ghcr.io/astral-sh/uv:0.13 /uv /usr/local/bin/uv
ENV UV_PYTHON_DOWNLOADS=never \
    UV_COMPILE_BYTECODE=1 \
    UV_LINK_MODE=copy \
    UV_PROJECT_ENVIRONMENT=/app/.venv
WORKDIR /app
# Dependencies first (cached while only the code changes), then the project.
COPY pyproject.toml uv.lock README.md ./
RUN uv sync --frozen --no-dev --no-install-project
COPY server ./server
COPY shaders ./shaders
RUN uv sync --frozen --no-dev
COPY --from=web /src/web/dist ./web/dist
RUN useradd --system --uid 10001 --home-dir /data isohypse \
 && mkdir -p /data && chown isohypse /data
ENV PATH=/app/.venv/bin:$PATH \
    ISOHYPSE_HOST=0.0.0.0 \
    ISOHYPSE_PORT=8000 \
    ISOHYPSE_DATA_DIR=/data \
    ISOHYPSE_WEB_DIR=/app/web/dist
USER 10001
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s \
  CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4)"]
CMD ["isohypse", "serve"]

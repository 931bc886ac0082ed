FROM node:20-bookworm-slim AS frontend
WORKDIR /src/frontend
COPY frontend/package.json frontend/package-lock.json ./
RUN npm ci --no-audit --no-fund
COPY frontend/ ./
RUN npm run build

FROM python:3.11-slim-bookworm
WORKDIR /app
COPY pyproject.toml README.md ./
COPY config config
COPY solver solver
COPY sim sim
COPY gateways gateways
COPY mqtt_bridge mqtt_bridge
COPY engine engine
COPY exchange exchange
COPY recorder recorder
COPY viewers viewers
COPY db db
COPY backend backend
COPY troublemaker troublemaker
COPY benchmarks benchmarks
RUN pip install --no-cache-dir .
COPY --from=frontend /src/frontend/dist /app/frontend/dist
ENV TM_FRONTEND_DIST=/app/frontend/dist
CMD ["troublemaker", "api"]

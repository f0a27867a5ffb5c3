# The ident service on a Dask cluster: a scheduler, two workers and the service, all from the
# project's image (the Dockerfile at the top). From the repository's folder, with the API key
# the clients will send (X-API-Key) in the environment:
#
#   export IDENT_API_KEY=...   # required: compose refuses to start without it
#   docker compose -f deploy/compose.yaml up --build
#
# then http://localhost:8000 (the API, docs at /docs) and http://localhost:8787 (the Dask
# dashboard). Estimation jobs run on the workers (IDENT_DASK_SCHEDULER); the service and the
# workers share the data volume, where the uploaded logs and the report figures live. Each
# container restarts unless stopped; each waits until what it depends on passes its health check.
name: ident

x-ident: &ident
  image: ident:latest
  build:
    context: ..
    dockerfile: Dockerfile
  restart: unless-stopped

services:
  scheduler:
    <<: *ident
    command: ["dask", "scheduler", "--host", "0.0.0.0", "--port", "8786",
              "--dashboard-address", ":8787"]
    ports:
      - "8787:8787"
    healthcheck:
      test: ["CMD", "python", "-c",
             "import socket; socket.create_connection(('127.0.0.1', 8786), 2)"]
      interval: 10s
      timeout: 5s
      retries: 6
      start_period: 10s

  worker:
    <<: *ident
    # the worker's HTTP server (--dashboard-address) answers /health: its health check
    command: ["dask", "worker", "tcp://scheduler:8786", "--nthreads", "1",
              "--dashboard-address", ":8789"]
    environment:
      # the nanny's MALLOC_TRIM_THRESHOLD_ turns off glibc's adaptive mmap threshold, and
      # every chunk-sized temporary of the rows is then mmapped: about 2x slower without this
      MALLOC_MMAP_THRESHOLD_: "33554432"
    deploy:
      replicas: 2
    volumes:
      - ident-data:/data
    depends_on:
      scheduler:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c",
             "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8789/health', timeout=4)"]
      interval: 10s
      timeout: 5s
      retries: 6
      start_period: 10s

  service:
    <<: *ident
    # the image's command: ident serve --host 0.0.0.0 --port $IDENT_PORT (8000)
    environment:
      IDENT_DASK_SCHEDULER: tcp://scheduler:8786
      IDENT_API_KEY: ${IDENT_API_KEY:?set IDENT_API_KEY, the key clients send as X-API-Key}
    ports:
      - "8000:8000"
    volumes:
      - ident-data:/data
    depends_on:
      scheduler:
        condition: service_healthy
      worker:
        condition: service_healthy
    healthcheck:
      # the image's: GET /health on IDENT_PORT, with IDENT_API_KEY as X-API-Key
      test: ["CMD", "python", "-m", "ident_service.healthcheck"]
      interval: 30s
      timeout: 5s
      retries: 3
      start_period: 30s

volumes:
  ident-data:

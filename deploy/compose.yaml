# The ident service on a Dask cluster: a scheduler, two workers and the service, all from the
# project's image (the Dockerfile at the top). From the repository's folder:
#
#   docker compose -f deploy/compose.yaml up --build
#
# then http://localhost:8000 (the API, docs at /docs) and http://localhost:8787 (the Dask
# dashboard). Estimation jobs run on the workers (IDENT_DASK_SCHEDULER); the service and the
# workers share the data volume, where the uploaded logs and the report figures live.
name: ident

x-ident-image: &ident-image
  image: ident:latest
  build:
    context: ..
    dockerfile: Dockerfile

services:
  scheduler:
    <<: *ident-image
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

  worker:
    <<: *ident-image
    command: ["dask", "worker", "tcp://scheduler:8786", "--nthreads", "1"]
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
      disable: true

  service:
    <<: *ident-image
    command: ["ident", "serve", "--host", "0.0.0.0"]
    environment:
      IDENT_DASK_SCHEDULER: tcp://scheduler:8786
    ports:
      - "8000:8000"
    volumes:
      - ident-data:/data
    depends_on:
      scheduler:
        condition: service_healthy
      worker:
        condition: service_started

volumes:
  ident-data:

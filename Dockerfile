# The ident service:
#
#   docker build -t ident . && docker run -p 8000:8000 -v ident-data:/data -e IDENT_API_KEY ident
#
# Two stages from one pinned base. `build` has a C compiler (`ident compile` links the kernels'
# extension with it): it installs the dependencies into the venv /opt/venv from pyproject.toml
# and constraints.txt alone (so an edit of the sources does not rebuild that layer), then the
# project without dependencies, then compiles the kernels as the runtime user into its home. The
# runtime stage copies the venv (owned by root: read-only for the service) and that home, and has
# no compiler. The tests (tests/service/test_service_docker.py) check these properties.

FROM python:3.11.11-slim-bookworm AS base

# Every cache is in the runtime user's home (writable by it; the extension `ident compile`
# builds, the parsed robots, numba's JIT cache of the kernels it falls back to, matplotlib's font
# cache). The service reads IDENT_PORT nowhere itself: the CMD below passes it to `--port`, and
# the health check (python -m ident_service.healthcheck) asks the same port.
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    VIRTUAL_ENV=/opt/venv \
    PATH=/opt/venv/bin:$PATH \
    HOME=/home/ident \
    IDENT_CACHE_DIR=/home/ident/.cache/ident \
    NUMBA_CACHE_DIR=/home/ident/.cache/numba \
    MPLCONFIGDIR=/home/ident/.config/matplotlib \
    MPLBACKEND=Agg \
    IDENT_DATA_DIR=/data \
    IDENT_PORT=8000

RUN groupadd --gid 10001 ident \
    && useradd --uid 10001 --gid 10001 --home-dir /home/ident --create-home \
        --shell /usr/sbin/nologin ident \
    && mkdir /data \
    && chown 10001:10001 /data


FROM base AS build

# DL3008 (pin apt package versions) is ignored: bookworm's archive keeps only the current
# version of a package, so a pinned `gcc=12.2.0-14` stops installing at the next point release;
# the pinned base image fixes the distribution, and this compiler never reaches the runtime stage.
# hadolint ignore=DL3008
RUN apt-get update \
    && apt-get install -y --no-install-recommends gcc libc6-dev \
    && rm -rf /var/lib/apt/lists/* \
    && python -m venv /opt/venv

# The dependency layer: the build backend, the dependencies and the cluster extra, read from
# pyproject.toml and installed within constraints.txt. Nothing of the sources is copied yet.
WORKDIR /src
COPY pyproject.toml constraints.txt ./
RUN python -c "import tomllib; p = tomllib.load(open('pyproject.toml', 'rb')); \
print(*p['build-system']['requires'], *p['project']['dependencies'], \
*p['project']['optional-dependencies']['cluster'], sep='\n')" > /tmp/requirements.txt \
    && pip install --no-cache-dir -c constraints.txt -r /tmp/requirements.txt

# The sources, then the project alone (its dependencies are all there: pip check says so).
COPY setup.py README.md LICENSE ./
COPY ident ./ident
COPY service ./service
COPY datasets ./datasets
RUN pip install --no-cache-dir --no-deps --no-build-isolation . \
    && pip check

# Compiled and warmed as the runtime user, into its home: the kernels ahead of time, the parsed
# bundled robots and their base parameters, matplotlib's font cache.
WORKDIR /home/ident
USER 10001:10001
RUN ident compile \
    && ident baseparams --robot planar3 > /dev/null \
    && ident baseparams --robot panda --model combined > /dev/null \
    && python -c "import matplotlib.pyplot"


FROM base

COPY --from=build /opt/venv /opt/venv
COPY --from=build --chown=10001:10001 /home/ident /home/ident
WORKDIR /home/ident
USER 10001:10001

# The compiled kernels were built for this venv's path and this interpreter: fail the build if
# the copied extension does not load here (the service would run the numba JIT instead).
RUN python -c "import sys; from ident._kernels import aot; \
sys.exit(aot.extension() is None and 'the kernels of ident compile do not load')"

VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-m", "ident_service.healthcheck"]
# `exec`: uvicorn is PID 1 and gets the stop signal
CMD ["sh", "-c", "exec ident serve --host 0.0.0.0 --port \"$IDENT_PORT\""]

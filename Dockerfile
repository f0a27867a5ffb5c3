# The ident service: `docker build -t ident . && docker run -p 8000:8000 -v ident-data:/data ident`
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1 \
    IDENT_DATA_DIR=/data \
    IDENT_DATASETS=/app/datasets \
    MPLBACKEND=Agg

WORKDIR /app
COPY pyproject.toml README.md ./
COPY ident ./ident
COPY service ./service
COPY datasets ./datasets

# Install, then compile the numba kernels once at build time (cached in site-packages, read-only
# for the service user) so the first request does not pay for it.

RUN pip install --no-cache-dir "./.[cluster]" \
    && ident baseparams --robot planar3 > /dev/null \
    && ident baseparams --robot panda --model combined > /dev/null \
    && groupadd --gid 10001 ident \
    && useradd --create-home --uid 10001 --gid 10001 --shell /usr/sbin/nologin ident \
    && mkdir -p /data \
    && chown ident:ident /data

USER 10001:10001
VOLUME ["/data"]
EXPOSE 8000
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-m", "ident_service.healthcheck"]
CMD ["ident", "serve", "--host", "0.0.0.0"]

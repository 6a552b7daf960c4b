# Tipover Review: API + workers. Multi-stage, slim, non-root, with a health check.
# The image holds no source tree: the wheel (the package `tipover` with its dashboard, npm
# libraries and migrations inside) installed, not editable, into /opt/venv.
FROM node:20-slim AS dashboard
WORKDIR /static
COPY static/package.json static/package-lock.json ./
RUN npm ci --ignore-scripts --no-audit --no-fund

FROM python:3.11-slim AS build
# a C compiler for the engine's kernels (core/native/, compiled into the wheel by setup.py)
RUN apt-get update && apt-get install -y --no-install-recommends gcc libc6-dev \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY pyproject.toml setup.py MANIFEST.in README.md ./
COPY alembic ./alembic
COPY core ./core
COPY app ./app
COPY static ./static
# the npm libraries from the node stage; the stamp tells setup.py they are installed (no npm here)
COPY --from=dashboard /static/node_modules ./static/node_modules
RUN touch static/node_modules/.installed \
 && pip wheel --no-cache-dir --no-deps --wheel-dir /wheels . \
 && python -m venv /opt/venv \
 && /opt/venv/bin/pip install --no-cache-dir /wheels/*.whl

FROM python:3.11-slim
RUN useradd --create-home --uid 10001 tipover
COPY --from=build /opt/venv /opt/venv
# numba's compiled kernels are cached in NUMBA_CACHE_DIR (site-packages is read-only for the
# user): a directory of the image, not /tmp (a tmpfs there starts empty), writable by the user
ENV PATH=/opt/venv/bin:$PATH \
    TIPOVER_DATA_DIR=/data \
    NUMBA_CACHE_DIR=/opt/tipover/numba-cache
RUN mkdir /data && chown tipover /data \
 && mkdir -p /opt/tipover/numba-cache && chown tipover /opt/tipover/numba-cache
USER tipover
WORKDIR /home/tipover
# Warm that cache here, in the final stage, as the runtime user, after the venv is in place:
# numba keys an entry on the kernel source's path and content (/opt/venv/..., as copied above),
# the argument types and the CPU, so the API's first analysis and each worker load the kernels
# (~1 s) instead of compiling them (~12 s on 2 cores: the numba kernels left, the criteria and
# the band; the engine itself is C, compiled into the wheel). The CPU: the entries are for the build
# machine's; on a host with another CPU model each process compiles on first use (and caches
# it in the same directory). For an image that loads on any x86-64 host, add
# NUMBA_CPU_NAME=generic to the ENV above (built and run alike; kernels without AVX, slower).
RUN tipover warm-up
EXPOSE 8000
HEALTHCHECK --interval=15s --timeout=3s --retries=3 \
    CMD python -c "import urllib.request,sys; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health').status != 200)"
CMD ["tipover", "serve", "--host", "0.0.0.0", "--port", "8000"]

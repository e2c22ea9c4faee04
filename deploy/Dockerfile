# One image for every humanfollow service and the Zenoh router (docker-compose.yml picks the
# service by its command: the console entry point named like the service, e.g. `tracker`).
#
#   docker build -f deploy/Dockerfile -t humanfollow:0.1.0 .          # from the repository root
#   docker build -f deploy/Dockerfile --build-arg EXTRAS=realsense .  # with the RealSense driver
#   docker build -f deploy/Dockerfile --build-arg BASE=humanfollow-base:bookworm .  # a local base
#
# The build context is the repository root; deploy/Dockerfile.dockerignore keeps the virtual
# environment, git data and local recordings out of it. It needs BuildKit (the default of
# `docker build` since Docker 23 and of Compose v2; DOCKER_BUILDKIT=1 before that) for the
# optional build secret below. `./run docker-test` builds it the way a machine without an image
# registry must (docs/deploy.md).

# Any image with Python 3.11+ as `python` (and its pip) on PATH: the official slim image, or a
# base built locally where no registry is reachable (deploy/docker_test.py builds one from
# Debian 12 with debootstrap).
ARG BASE=python:3.11-slim
FROM ${BASE}

ENV PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

# Optional dependency groups of pyproject.toml to install, comma separated (e.g. "realsense").
ARG EXTRAS=""

# System libraries an extra's wheels need: pyrealsense2 links against libusb.
RUN case ",${EXTRAS}," in \
        *,realsense,*) apt-get update \
            && apt-get install -y --no-install-recommends libusb-1.0-0 \
            && rm -rf /var/lib/apt/lists/* ;; \
    esac

WORKDIR /opt/humanfollow

# pip's CA bundle, only where a proxy re-signs TLS: given as the build secret `pip_cert`
# (`--secret id=pip_cert,src=/etc/ssl/certs/ca-certificates.crt`), mounted for the RUN steps
# that call pip and never written to a layer. Without the secret pip uses its own bundle.
#
# Dependencies first, pinned by constraints.txt, so that editing the code does not reinstall
# them: this layer only changes with pyproject.toml or constraints.txt.
COPY pyproject.toml constraints.txt deploy/image_requirements.py ./
RUN --mount=type=secret,id=pip_cert \
    if [ -s /run/secrets/pip_cert ]; then export PIP_CERT=/run/secrets/pip_cert; fi \
    && python image_requirements.py pyproject.toml "$EXTRAS" > /tmp/requirements.txt \
    && rm image_requirements.py \
    && pip install --constraint constraints.txt --requirement /tmp/requirements.txt

# The project itself, editable so package data (configs, profiles, assets) is used in place.
COPY README.md ./
COPY shared ./shared
COPY services ./services
COPY deploy ./deploy
RUN --mount=type=secret,id=pip_cert \
    if [ -s /run/secrets/pip_cert ]; then export PIP_CERT=/run/secrets/pip_cert; fi \
    && pip install --no-deps --constraint constraints.txt --editable . \
    && python -c "import shared, services, deploy.router, deploy.healthcheck"

# Run as an unprivileged user; /data is where recordings are written and read.
RUN useradd --create-home --uid 10001 --user-group humanfollow \
    && mkdir -p /data && chown humanfollow:humanfollow /data
USER humanfollow
# Matplotlib's font cache once here, not in every container at start.
RUN python -c "import matplotlib.pyplot"
WORKDIR /data
VOLUME ["/data"]

CMD ["humanfollow", "--help"]

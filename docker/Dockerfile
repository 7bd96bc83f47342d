# One image for every service: `tether learn`, `tether sim` and `tether study` pick the role
# (docker/compose.yaml, docs/docker.md).
FROM python:3.11-slim
WORKDIR /tether
# The CPU build of torch first, so the open `torch>=2.4` requirement is already met.
RUN pip install --no-cache-dir torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
COPY pyproject.toml README.md ./
COPY protocol protocol
COPY sim_server sim_server
COPY learner learner
COPY tether tether
# The `study` extra (Ray) for `tether study`; the learner and simulators do not need it.
RUN pip install --no-cache-dir '.[study]'
COPY configs configs
COPY docker/learner-entrypoint.sh docker/
ENTRYPOINT ["tether"]

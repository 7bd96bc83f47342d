# One image for both processes: `tether learn` and `tether sim` pick the role.
FROM python:3.11-slim
WORKDIR /tether
# The CPU build of torch first, so the open `torch>=2.4` requirement is already met.
RUN pip install --no-cache-dir torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu
COPY pyproject.toml README.md ./
COPY protocol protocol
COPY sim_server sim_server
COPY learner learner
COPY tether tether
COPY configs configs
RUN pip install --no-cache-dir .
ENTRYPOINT ["tether"]

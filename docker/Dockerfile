# Two images from one file (docker/compose.yaml, docs/docker.md); `tether learn`, `tether sim`
# and `tether study` pick the role, as the entrypoint is `tether`.
#   sim:  tether without extras (`pip install .`): a simulator, and no torch.
#   full: everything else on top of it: the learner extra (torch, CPU build) and study (Ray).
FROM python:3.11-slim AS sim
WORKDIR /tether
COPY pyproject.toml README.md ./
COPY protocol protocol
COPY sim_server sim_server
COPY learner learner
COPY tether tether
RUN pip install --no-cache-dir .
ENTRYPOINT ["tether"]

FROM sim AS full
# torch as pinned in pyproject.toml's learner extra: the PyTorch CPU index's 2.13.0+cpu meets
# the pin and sorts above the public index's CUDA 2.13.0, so pip takes the CPU build.
RUN pip install --no-cache-dir --extra-index-url https://download.pytorch.org/whl/cpu '.[study]'
COPY configs configs
COPY docker/learner-entrypoint.sh docker/

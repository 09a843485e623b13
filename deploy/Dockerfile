# One image for every role; the compose file picks the command.
FROM python:3.11-slim
WORKDIR /opt/pursuit
COPY pyproject.toml README.md ./
COPY pursuit_msgs pursuit_msgs
COPY sim_world sim_world
COPY services services
COPY scenarios scenarios
COPY deploy deploy
RUN pip install --no-cache-dir . && useradd --system --create-home pursuit \
    && mkdir /data && chown pursuit /data
USER pursuit
ENTRYPOINT ["pursuit"]

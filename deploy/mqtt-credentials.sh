#!/bin/sh
# docker-compose's one-shot `mqtt-credentials` service: accounts for every participant and cloud
# service, with Mosquitto's config, password file and ACL, into the shared volume /mqtt, made
# once (delete the volume to make new ones).  The broker's files go to the uid the
# eclipse-mosquitto image runs as (1883); credentials.json stays root's, for the app containers.
set -eu
if [ ! -s /mqtt/credentials.json ]; then
  troublemaker mqtt-credentials --out /mqtt --participants "${TM_PARTICIPANTS}" \
    --field "${TM_FIELD_ID}" --host 0.0.0.0 --port 1883
fi
chown 1883:1883 /mqtt/mosquitto.conf /mqtt/passwd /mqtt/acl

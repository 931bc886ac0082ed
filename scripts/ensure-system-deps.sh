#!/usr/bin/env bash
# Install the Debian packages Troublemaker needs, if they are missing: mosquitto (the broker
# `make run` starts, and the tests), chromium (browser tests; a test tool cannot download its own
# browser here) and docker-compose (the compose file check).  With arguments, only those of them:
# `make run` asks for mosquitto alone.  As root, or through sudo.
set -euo pipefail
wanted=("$@")
[ ${#wanted[@]} -gt 0 ] || wanted=(chromium mosquitto docker-compose)
missing=()
for package in "${wanted[@]}"; do
  case "$package" in
    chromium) [ -x /usr/bin/chromium ] || missing+=(chromium) ;;
    mosquitto) [ -x /usr/sbin/mosquitto ] || missing+=(mosquitto) ;;
    docker-compose) command -v docker-compose >/dev/null 2>&1 || missing+=(docker-compose) ;;
    *) echo "unknown system dependency: $package" >&2; exit 2 ;;
  esac
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "installing Debian packages: ${missing[*]}"
if [ "$(id -u)" -eq 0 ]; then
  SUDO=""
elif command -v sudo >/dev/null 2>&1; then
  SUDO="sudo"
else
  echo "need root (or sudo) to install: ${missing[*]}" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null

#!/bin/sh
# Build a python:3.11-slim-compatible base image from Debian packages, for machines
# that cannot reach an image registry (air-gapped robot networks, CI without one).
#
#   docker/base-offline.sh [--tag cdf-base:bookworm] [--ca EXTRA.pem] [--mirror URL]
#                          [--cache DIR] [--docker "docker -H unix:///path"]
#
# Then build the rig's image on it:
#   docker build --build-arg BASE=cdf-base:bookworm -f docker/Dockerfile -t cdf-teleop .
#   (compose: CDF_BASE_IMAGE=cdf-base:bookworm docker-compose -f docker/compose.yaml build)
#
# What you get: Debian bookworm (python3 3.11), a venv at /opt/python on PATH with
# `python`, `python3` and `pip` also in /usr/local/bin (Debian's own python3 is marked
# externally managed, so pip must work in a venv), and a CA bundle that pip uses. With
# --ca the bundle also trusts EXTRA.pem (labs behind a TLS-intercepting proxy).
# Needs root (debootstrap) and a Debian mirror (or a local apt mirror given by --mirror).
# The debootstrap tarball is cached in --cache (default /var/cache/cdf-base), so a
# second run only re-imports it; --rootfs-only makes that tarball and stops (no Docker
# needed: CI makes it while it installs the project). Runs share the cache under a lock.
set -eu

TAG=cdf-base:bookworm
CA=""
MIRROR=http://deb.debian.org/debian
CACHE=/var/cache/cdf-base
DOCKER=docker
ROOTFS_ONLY=0
while [ $# -gt 0 ]; do
  case "$1" in
    --tag) TAG=$2; shift 2 ;;
    --ca) CA=$2; shift 2 ;;
    --mirror) MIRROR=$2; shift 2 ;;
    --cache) CACHE=$2; shift 2 ;;
    --docker) DOCKER=$2; shift 2 ;;
    --rootfs-only) ROOTFS_ONLY=1; shift ;;
    -h|--help) sed -n '2,20p' "$0"; exit 0 ;;
    *) echo "base-offline.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done

command -v debootstrap >/dev/null || { echo "base-offline.sh: needs debootstrap (apt-get install debootstrap)" >&2; exit 1; }
mkdir -p "$CACHE"
TARBALL="$CACHE/bookworm-python3.tar"
if ( : >>"$CACHE/.lock" ) 2>/dev/null; then
  exec 9>>"$CACHE/.lock"
  flock 9      # another run making the tarball: wait for it, then use it
fi
if [ ! -s "$TARBALL" ]; then
  ROOT=$(mktemp -d "$CACHE/root.XXXXXX")
  trap 'rm -rf "$ROOT"' EXIT
  debootstrap --variant=minbase --include=python3,python3-venv,ca-certificates \
    bookworm "$ROOT" "$MIRROR" >"$CACHE/debootstrap.log" 2>&1 \
    || { tail -20 "$CACHE/debootstrap.log" >&2; exit 1; }
  # what a container never needs: apt lists, docs, man pages, locales
  rm -rf "$ROOT"/var/lib/apt/lists/* "$ROOT"/var/cache/apt/*.bin "$ROOT"/usr/share/doc/* \
    "$ROOT"/usr/share/man/* "$ROOT"/usr/share/locale/*
  tar -C "$ROOT" -cf "$TARBALL.tmp" . && mv "$TARBALL.tmp" "$TARBALL"
  rm -rf "$ROOT"
fi
[ -e /proc/self/fd/9 ] && flock -u 9
if [ "$ROOTFS_ONLY" = 1 ]; then echo "base-offline.sh: root file system in $TARBALL"; exit 0; fi

$DOCKER import "$TARBALL" cdf-base-rootfs:bookworm >/dev/null

CTX=$(mktemp -d)
trap 'rm -rf "$CTX"' EXIT
if [ -n "$CA" ]; then cp "$CA" "$CTX/extra-ca.crt"; else : >"$CTX/extra-ca.crt"; fi
cat >"$CTX/Dockerfile" <<'EOF'
FROM cdf-base-rootfs:bookworm
COPY extra-ca.crt /usr/local/share/ca-certificates/extra-ca.crt
RUN (test -s /usr/local/share/ca-certificates/extra-ca.crt || rm /usr/local/share/ca-certificates/extra-ca.crt) \
 && update-ca-certificates >/dev/null \
 && python3 -m venv /opt/python \
 && ln -s /opt/python/bin/python /usr/local/bin/python \
 && ln -s /opt/python/bin/python /usr/local/bin/python3 \
 && ln -s /opt/python/bin/pip /usr/local/bin/pip
ENV PATH=/opt/python/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    LANG=C.UTF-8 \
    PIP_CERT=/etc/ssl/certs/ca-certificates.crt \
    SSL_CERT_FILE=/etc/ssl/certs/ca-certificates.crt
CMD ["python3"]
EOF
$DOCKER build -q -t "$TAG" "$CTX" >/dev/null
echo "base-offline.sh: built $TAG"

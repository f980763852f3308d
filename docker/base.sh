#!/bin/sh
# Build a local base image from Debian packages, for machines that reach Debian's mirror but no
# container registry: mmdebstrap makes a minimal root file system and `docker import` turns it
# into an image. Usage: docker/base.sh NAME [DOCKER]. Needs root (or fakeroot) and mmdebstrap.
# The suite is the host's (its apt answers for it); the mirror and apt options are the host's, so
# a proxy or an offline snapshot set up in /etc/apt reaches the build too. usrmerge (which
# mmdebstrap installs to merge /usr, and which brings perl, 50 MB) is purged once it has run
# (perl-base, which dpkg needs, stays).
set -eu
name=${1:?usage: base.sh NAME [DOCKER]}
docker=${2:-docker}
command -v mmdebstrap >/dev/null 2>&1 || {
  echo "base.sh: mmdebstrap is missing (apt-get install mmdebstrap)" >&2
  exit 1
}
# The root file system goes to a file first: piped into `docker import`, a failed mmdebstrap
# (sh has no pipefail) would leave an empty image under NAME that later builds then reuse.
tar=$(mktemp "${TMPDIR:-/tmp}/multigrasp-base.XXXXXX.tar")
trap 'rm -f "$tar"' EXIT
. /etc/os-release
suite=${VERSION_CODENAME:?no VERSION_CODENAME in /etc/os-release}
# The runtime's Debian packages: the interpreter, venv, tini (PID 1), and the shared libraries
# Open3D's wheel links against but a minimal system lacks. libGL/libEGL come later, in the
# Dockerfile, without the Mesa drivers (the service never renders; see there).
pkgs=python3,python3-venv,tini,libusb-1.0-0,libgomp1,ca-certificates
# Host apt settings (proxy, Check-Valid-Until for snapshots) pass through as --aptopt files.
opts=""
for f in /etc/apt/apt.conf /etc/apt/apt.conf.d/*; do
  [ -f "$f" ] && grep -qiE 'proxy|Check-Valid-Until|Check-Date' "$f" && opts="$opts --aptopt=$f"
done
mirror=${DEBIAN_MIRROR:-http://deb.debian.org/debian}
security=${DEBIAN_SECURITY_MIRROR:-http://deb.debian.org/debian-security}
# shellcheck disable=SC2086
mmdebstrap --variant=minbase --include="$pkgs" $opts \
  --customize-hook='chroot "$1" apt-get purge -y -qq --autoremove usrmerge libfile-find-rule-perl libnumber-compare-perl libtext-glob-perl perl perl-modules-5.36 libperl5.36' \
  --customize-hook='chroot "$1" sh -c "rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /usr/share/doc/* /usr/share/man/* /usr/share/locale/*"' \
  "$suite" "$tar" \
  "deb $mirror $suite main" "deb $mirror $suite-updates main" "deb $security $suite-security main"
"$docker" import \
  --change 'ENV PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin' \
  --change 'ENV LANG=C.UTF-8' \
  --change 'CMD ["python3"]' \
  "$tar" "$name"
echo "built base image $name ($suite)"

#!/bin/sh
# Installs gentrack from a release build (`cargo build --release`): the binaries, the
# configuration (kept if already there), the systemd units, the tmpfiles.d entry for
# /tmp/iceoryx2 and the shared `gentrack` user.
#
# usage: deploy/install.sh [--root DIR] [--bin DIR]
#   --root DIR  install under DIR instead of / (a scratch root, an image): no user is made and
#               systemd is not told; the files inside still name their run-time paths.
#   --bin DIR   where the binaries are (default: target/release beside this script's repo).
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=/
bin=$here/../target/release
while [ $# -gt 0 ]; do
  case $1 in
    --root) root=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    *) echo "install.sh: unknown argument $1 (see the usage at the top of the script)" >&2; exit 2 ;;
  esac
done
for b in gentrackd gentrack gentrack-monitor; do
  [ -x "$bin/$b" ] || { echo "install.sh: $bin/$b is missing: run cargo build --release first" >&2; exit 1; }
done
r=${root%/}
install -d "$r/usr/local/bin" "$r/etc/gentrack/zenoh" "$r/etc/systemd/system" "$r/usr/lib/tmpfiles.d"
install -m 0755 "$bin/gentrackd" "$bin/gentrack" "$bin/gentrack-monitor" "$r/usr/local/bin/"
# Configuration: never overwrite what a site has edited.
keep() { [ -e "$2" ] && echo "kept $2" || install -m "$3" "$1" "$2"; }
keep "$here/gentrackd.toml" "$r/etc/gentrack/gentrackd.toml" 0644
keep "$here/iceoryx2.toml" "$r/etc/gentrack/iceoryx2.toml" 0644
keep "$here/barn-zones.toml" "$r/etc/gentrack/barn-zones.toml" 0644
for f in bridge.json5 consumer.json5 users.txt; do
  keep "$here/zenoh/$f" "$r/etc/gentrack/zenoh/$f" 0600
done
install -m 0644 "$here"/*.service "$r/etc/systemd/system/"
install -m 0644 "$here/tmpfiles.d/gentrack.conf" "$r/usr/lib/tmpfiles.d/gentrack.conf"
if [ "$r" = "" ]; then
  id gentrack >/dev/null 2>&1 || useradd --system --no-create-home --shell /usr/sbin/nologin gentrack
  chown -R gentrack:gentrack /etc/gentrack/zenoh
  systemd-tmpfiles --create /usr/lib/tmpfiles.d/gentrack.conf
  systemctl daemon-reload
  echo "installed; start with: systemctl enable --now gentrackd gentrack-detector@cam0"
else
  echo "installed under $root"
fi

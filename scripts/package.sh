#!/usr/bin/env bash
# Packaging checks, run by scripts/test.sh after both builds (and on their build trees):
#   1. the .deb packages for the host (amd64) and the i.MX6Q (armhf) with CPack;
#   2. the armhf package holds the ARM daemon, the unit, the config and the models; the armhf
#      binaries' sizes and shared-library dependencies are printed;
#   3. an outside project (test/install_consumer) is built against the *installed* CMake
#      package (a DESTDIR staging install of the host build) and run on a recording;
#   4. as root: dpkg -i of the amd64 package, rackdetd --check-config of the installed
#      /etc/rackdet/rackdetd.toml, the installed rackdet replaying with the installed models,
#      the unit enabled but not started, then dpkg --purge, after which /etc, /usr, /var/lib
#      and the user database must be exactly as before.
# Usage: scripts/package.sh [--host-build DIR] [--armhf-build DIR] [--no-dpkg]
set -euo pipefail
cd "$(dirname "$0")/.."
src=$PWD
host=build/host-release
arm=build/armhf
dpkg_test=1
while [[ $# -gt 0 ]]; do
  case "$1" in
    --host-build) host=$2; shift 2 ;;
    --armhf-build) arm=$2; shift 2 ;;
    --no-dpkg) dpkg_test=0; shift ;;
    *) echo "package.sh: unknown argument $1" >&2; exit 2 ;;
  esac
done
fail() { echo "package.sh: FAIL: $*" >&2; exit 1; }

version=$(sed -n 's/^project(rackdet VERSION \([0-9.]*\).*/\1/p' CMakeLists.txt)
[[ -n "$version" ]] || fail "no version in CMakeLists.txt's project() line"

echo "--- packages"
for b in "$host" "$arm"; do
  rm -rf "$b/packages"
  cpack --config "$b/CPackConfig.cmake" -B "$b/packages" >"$b/cpack.log" 2>&1 || { cat "$b/cpack.log"; fail "cpack in $b"; }
  ls -l "$b"/packages/*.deb
done
host_arch=$(dpkg --print-architecture)
host_deb="$host/packages/rackdet_${version}_${host_arch}.deb"
arm_deb="$arm/packages/rackdet_${version}_armhf.deb"
[[ -f "$host_deb" && -f "$arm_deb" ]] || fail "expected $host_deb and $arm_deb"

echo "--- dpkg-deb -I / -c $arm_deb"
dpkg-deb -I "$arm_deb" | grep -E '^ (Package|Version|Architecture|Depends):'
listing=$(dpkg-deb -c "$arm_deb")
echo "$listing"
for f in ./usr/bin/rackdetd ./usr/bin/rackdet ./usr/lib/systemd/system/rackdetd.service \
         ./etc/rackdet/rackdetd.toml ./usr/share/rackdet/models/rack-a.cascade \
         ./usr/share/rackdet/models/rack-a.refs ./usr/share/rackdet/models/rack-a.rack \
         ./usr/share/rackdet/models/rack-b.cascade ./usr/share/doc/rackdet/protocol.md; do
  grep -q " $f\$" <<<"$listing" || fail "$arm_deb lacks $f"
done
[[ "$(dpkg-deb -f "$arm_deb" Architecture)" == armhf ]] || fail "$arm_deb is not Architecture: armhf"
dpkg-deb --ctrl-tarfile "$arm_deb" | tar -xO ./conffiles | grep -qx /etc/rackdet/rackdetd.toml \
  || fail "/etc/rackdet/rackdetd.toml is not a conffile"

echo "--- armhf binaries (as packaged: stripped)"
x=$(mktemp -d); trap 'rm -rf "$x"' EXIT
dpkg-deb -x "$arm_deb" "$x/arm"
for b in rackdetd rackdet; do
  file "$x/arm/usr/bin/$b" | grep -q 'ARM, EABI5' || fail "packaged $b is not an ARM EABI5 ELF"
  printf '%-9s %8d bytes  NEEDED: %s\n' "$b" "$(stat -c %s "$x/arm/usr/bin/$b")" \
    "$(arm-linux-gnueabihf-readelf -d "$x/arm/usr/bin/$b" | sed -n 's/.*Shared library: \[\(.*\)\]/\1/p' | tr '\n' ' ')"
done
qemu-arm-static "$x/arm/usr/bin/rackdetd" --version

echo "--- outside project against the installed CMake package"
rm -rf "$x/stage"
DESTDIR="$x/stage" cmake --install "$host" --component dev >/dev/null
DESTDIR="$x/stage" cmake --install "$host" --component runtime >/dev/null
cmake -S test/install_consumer -B "$x/consumer" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$x/stage/usr" >/dev/null
cmake --build "$x/consumer" -j"$(nproc)" >/dev/null
"$x/consumer/dock_check" "$x/stage/usr/share/rackdet/models" \
  data/scans/dock-approach-rack-a-ust10lx.log.gz 300

if [[ $dpkg_test -eq 0 ]]; then echo "--- dpkg install/purge skipped (--no-dpkg)"; exit 0; fi
if [[ $(id -u) -ne 0 ]]; then echo "--- dpkg install/purge skipped: needs root"; exit 0; fi

echo "--- dpkg -i $host_deb, check, dpkg --purge"
status=$(dpkg-query -W -f='${Status}' rackdet 2>/dev/null || true)
if [[ -n "$status" && "$status" != *not-installed* ]]; then
  fail "the rackdet package is here already ($status); dpkg --purge rackdet first"
fi
# A configuration left in /etc/rackdet by hand (no package owns it) would make dpkg ask
# whether to keep it, which a CI run cannot answer. Move it aside for the test and put it back
# afterwards, whatever the outcome.
# A check failing between install and purge purges too, so the next run starts clean.
aside=""
installed=0
clean_up() {
  if [[ $installed -eq 1 ]]; then dpkg --purge rackdet >/dev/null 2>&1 || true; fi
  if [[ -n "$aside" ]]; then rm -rf /etc/rackdet; mv "$aside" /etc/rackdet; fi
  rm -rf "$x"
}
trap clean_up EXIT
if [[ -e /etc/rackdet ]]; then
  aside="$x/etc-rackdet"
  mv /etc/rackdet "$aside"
  echo "note: /etc/rackdet was here without a package; moved aside for the test, restored after"
fi
snapshot() {
  find /etc /usr /var/lib -xdev \( -path /var/lib/dpkg -o -path /var/lib/apt -o -path /var/lib/ucf \) -prune \
    -o -printf '%p %y %m %u %g\n' 2>/dev/null | sort
  grep -E '^rackdet:' /etc/passwd /etc/group /etc/shadow /etc/gshadow 2>/dev/null || true
}
snapshot >"$x/before"
installed=1
dpkg --force-confnew -i "$host_deb" </dev/null
getent passwd rackdet >/dev/null || fail "the rackdet system user was not created"
[[ -L /etc/systemd/system/multi-user.target.wants/rackdetd.service ]] || fail "rackdetd.service is not enabled"
if [[ -d /run/systemd/system ]] && systemctl is-active --quiet rackdetd; then fail "rackdetd was started on install"; fi
/usr/bin/rackdetd --check-config /etc/rackdet/rackdetd.toml
/usr/bin/rackdetd --version
/usr/bin/rackdet --version
# Run from / with nothing of the checkout on the path: it must use /usr/share/rackdet/models.
(cd / && /usr/bin/rackdet replay "$src/data/scans/dock-approach-rack-a-ust10lx.log.gz") >"$x/installed.jsonl"
"$host/rackdet" replay data/scans/dock-approach-rack-a-ust10lx.log.gz >"$x/build.jsonl"
cmp -s <(sed 's/"source":"[^"]*",//' "$x/installed.jsonl") <(sed 's/"source":"[^"]*",//' "$x/build.jsonl") \
  || fail "the installed rackdet replays differently from the build's"
echo "installed rackdet replay: $(wc -l <"$x/installed.jsonl") scans, identical to the build's"
dpkg --purge rackdet
installed=0
snapshot >"$x/after"
if ! diff -u "$x/before" "$x/after"; then fail "dpkg --purge left the differences above"; fi
echo "dpkg --purge: /etc, /usr, /var/lib and the user database are as before the install"

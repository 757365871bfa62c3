#!/bin/sh
# SPDX-License-Identifier: Apache-2.0
# install_package_test.sh PACKAGE_DIR SYSTEMD_ANALYZE SOURCE_DIR CMAKE
#
# The .debs of package.build installed into a scratch root with the host's dpkg:
#   dpkg --root=R --force-script-chrootless --force-depends -i ...
# Chosen over a debootstrap/mmdebstrap chroot for cost (seconds, nothing downloaded): the root
# has only the four packages, so their dependencies are not installed there (--force-depends;
# the libraries are the host's, which built them, and tests/systemd-vm installs the packages
# with apt into a real Debian root, dependencies and all). Without a chroot the maintainer
# scripts run on the host with DPKG_ROOT=R, the way dpkg runs them for a root being built:
# debhelper's snippets then act on R (systemd-sysusers --root, deb-systemd-helper), and the
# test checks that they did and that the host was left alone.
#
# Checks: every executable runs with --version (exit 0, its name and the package version) and
# has its man page; pkmd --check passes on the installed configs; systemd-analyze verify on the
# installed units (--root=R); the conffiles registered; user pkmd created; pkmd.service enabled,
# not started, the rig units and pkm-web.service neither (the links in R, the maintainer
# scripts); an edited conffile survives reinstalling the same version and upgrading to a newer
# one whose default changed (repacked from the built .deb with dpkg-deb: no second build),
# where an unedited one takes the new default; pkmd-dev's CMake package builds
# tests/install/consumer; purge removes the config and the links.
# Exit 77 (skip): no package built, not root (dpkg gives the files their owners).
set -u
pkgdir=$1 sa=$2 src=$3 cmake=$4

say() { echo "package.install: $*"; }
if [ ! -f "$pkgdir/build.ok" ]; then
  say "skip: no package in $pkgdir (package.build did not finish)"
  exit 77
fi
if [ "$(id -u)" != 0 ]; then
  say "skip: not root (dpkg --root unpacks with the files' owners; run as root, as CI does)"
  exit 77
fi
version=$(cat "$pkgdir/build.ok")
arch=$(dpkg --print-architecture)
packages="pkmd pkmd-tools pkm-web pkmd-dev"
debs=
for p in $packages; do debs="$debs $pkgdir/${p}_${version}_${arch}.deb"; done

tmp=$(mktemp -d "${TMPDIR:-/tmp}/pkmd-package-test.XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
root=$tmp/root
mkdir -p "$root/var/lib/dpkg/info" "$root/var/lib/dpkg/updates" "$root/var/lib/dpkg/triggers" || exit 1
: >"$root/var/lib/dpkg/status"
: >"$root/var/lib/dpkg/available"
fails=0
fail() {
  echo "FAIL $*"
  fails=$((fails + 1))
}
ok() { echo "ok   $*"; }
start=$(date +%s)
# dpkg on the scratch root; no terminal, so a conffile question would fail rather than wait.
dpkg_root() { # dpkg_root LOG ARGS...
  log=$1
  shift
  if ! dpkg --root="$root" --force-script-chrootless --force-depends --log="$tmp/dpkg.log" "$@" \
    </dev/null >"$log" 2>&1; then
    cat "$log"
    fail "dpkg $*"
    return 1
  fi
}
query() { dpkg-query --admindir="$root/var/lib/dpkg" "$@"; }

# What the maintainer scripts would touch on the host if they ignored DPKG_ROOT.
host_state() {
  for p in /etc/pkmd /usr/bin/pkmd /lib/systemd/system/pkmd.service /usr/lib/sysusers.d/pkmd.conf \
    /etc/systemd/system/multi-user.target.wants/pkmd.service \
    /var/lib/systemd/deb-systemd-helper-enabled/pkmd.service.dsh-also \
    /var/lib/systemd/deb-systemd-helper-enabled/multi-user.target.wants/pkmd.service; do
    if [ -e "$p" ] || [ -L "$p" ]; then echo "$p exists"; else echo "$p absent"; fi
  done
  getent passwd pkmd >/dev/null && echo "user pkmd exists" || echo "user pkmd absent"
}
host_state >"$tmp/host.before"

# --- install -----------------------------------------------------------------------------------
# shellcheck disable=SC2086 # the .deb paths: no blanks (ours)
dpkg_root "$tmp/install1.log" -i $debs || exit 1
status=$(query -W -f='${Package} ${Version} ${db:Status-Abbrev}\n' $packages)
echo "$status" | sed 's/^/     /'
for p in $packages; do
  echo "$status" | grep -qxE "$p $version ii *" || fail "$p is not installed ($version, ii)"
done

# --- executables: --version, man page --------------------------------------------------------
pkgdir_roff=$(printf '%s' "$pkgdir" | sed 's/-/\\-/g') # help2man writes a "-" as "\-"
for exe in pkmd pkmctl pkm-plant pkm-sim pkm-model pkm-report pkm-identify pkm-web; do
  bin=$root/usr/bin/$exe
  if [ ! -x "$bin" ]; then
    fail "/usr/bin/$exe not installed"
    continue
  fi
  out=$("$bin" --version 2>&1)
  rc=$?
  first=$(printf '%s\n' "$out" | head -n 1)
  case $first in
    "$exe $version" | "$exe $version "*) [ "$rc" -eq 0 ] && ok "$exe --version: $first" || fail "$exe --version exits $rc" ;;
    *) fail "$exe --version (exit $rc) says '$first', not '$exe $version ...'" ;;
  esac
  page=$root/usr/share/man/man1/$exe.1.gz
  if [ ! -f "$page" ]; then
    fail "no man page /usr/share/man/man1/$exe.1.gz"
  elif ! gzip -dc "$page" | grep -q "^$exe \\\\- "; then
    fail "man page of $exe: no NAME line '$exe \\- ...'"
  elif gzip -dc "$page" | grep -qF -e "$pkgdir" -e "$pkgdir_roff"; then
    fail "man page of $exe names the build directory $pkgdir"
  else
    ok "man page $exe(1): $(gzip -dc "$page" | grep -m1 "^$exe \\\\- ")"
  fi
done
# The shipped configs pass pkmd's own check where they are installed (EDS files found beside them).
for c in pkmd.yaml pkmd-rig.yaml; do
  if out=$("$root/usr/bin/pkmd" --check --config "$root/etc/pkmd/$c" 2>&1); then
    ok "pkmd --check --config /etc/pkmd/$c"
  else
    printf '%s\n' "$out" | tail -n 5
    fail "pkmd --check on the installed /etc/pkmd/$c"
  fi
done

# --- units ---------------------------------------------------------------------------------------
units=$root/lib/systemd/system
for u in pkmd.service pkmd-rig.service pkmd-rig.target pkm-plant.service pkmd-vcan.service pkm-web.service; do
  [ -f "$units/$u" ] || fail "unit /lib/systemd/system/$u not installed"
done
grep -qx 'ExecStart=/usr/bin/pkmd --config /etc/pkmd/pkmd.yaml .*' "$units/pkmd.service" ||
  fail "pkmd.service does not run /usr/bin/pkmd on /etc/pkmd/pkmd.yaml"
if [ -z "$sa" ] || [ ! -x "$sa" ]; then
  say "note: systemd-analyze not found: units not verified (apt-get install systemd)"
else
  # --root: the executables the units name are looked for in the scratch root. The units
  # they depend on (sysinit.target, network.target, ...) come with systemd, which is not in the
  # root: the host's, copied into the root's other unit directory for the check (the package's
  # are in /lib/systemd/system), removed after.
  hostunits=$root/usr/lib/systemd/system
  mkdir -p "$hostunits"
  for f in /lib/systemd/system/*; do
    case ${f##*/} in pkmd* | pkm-*) continue ;; esac
    cp -P "$f" "$hostunits/" 2>/dev/null
  done
  out=$("$sa" verify --man=no --root="$root" "$units"/pkmd.service "$units"/pkmd-rig.service "$units"/pkmd-rig.target \
    "$units"/pkm-plant.service "$units"/pkmd-vcan.service "$units"/pkm-web.service 2>&1)
  rc=$?
  if [ "$rc" -ne 0 ] || printf '%s\n' "$out" | grep -q 'pkm'; then
    printf '%s\n' "$out"
    fail "systemd-analyze verify --root on the installed units (exit $rc)"
  else
    ok "systemd-analyze verify --root: the six installed units"
  fi
  rm -rf "$hostunits"
fi

# --- conffiles, user, enabled-not-started -----------------------------------------------------------
conffiles=$(query -W -f='${Conffiles}\n' pkmd | awk 'NF {print $1}')
for c in /etc/pkmd/pkmd.yaml /etc/pkmd/pkmd-rig.yaml /etc/pkmd/eds/pkmd-emulated-drive.eds \
  /etc/pkmd/eds/pkmd-emulated-drive-b.eds; do
  echo "$conffiles" | grep -qxF "$c" && ok "conffile $c" || fail "$c is not a conffile of pkmd"
done
grep -q '^pkmd:' "$root/etc/passwd" 2>/dev/null && grep -q '^pkmd:' "$root/etc/group" 2>/dev/null &&
  ok "user and group pkmd (systemd-sysusers --root from the postinst)" ||
  fail "no user/group pkmd in the root's /etc/passwd, /etc/group"
wants=$root/etc/systemd/system/multi-user.target.wants/pkmd.service
if [ -L "$wants" ] && [ "$(readlink "$wants")" = /lib/systemd/system/pkmd.service ]; then
  ok "pkmd.service enabled: $(readlink "$wants")"
else
  fail "pkmd.service is not enabled (no multi-user.target.wants/pkmd.service -> /lib/systemd/system/pkmd.service)"
fi
links=$(cd "$root/etc/systemd/system" 2>/dev/null && find . -type l | sort)
if [ "$links" = ./multi-user.target.wants/pkmd.service ]; then
  ok "no other unit enabled (rig units, pkm-web.service)"
else
  fail "enabled units other than pkmd.service: $links"
fi
# The maintainer scripts as debian/rules asks (the links above are what they did):
#  - pkmd.service: enabled at the first installation (debhelper's enable snippet), the rig's
#    units only re-enabled if an administrator had enabled them (the "debian-installed" form);
#  - nothing of pkmd is ever started, restarted or stopped by an installation or upgrade (no
#    deb-systemd-invoke in its postinst or preinst; its prerm stops the units on removal only);
#  - pkm-web.service is not started; a running one is restarted after an upgrade (try-restart).
info=$root/var/lib/dpkg/info
grep -q "deb-systemd-helper enable 'pkmd.service'" "$info/pkmd.postinst" &&
  ! grep -q "deb-systemd-helper debian-installed 'pkmd.service'" "$info/pkmd.postinst" &&
  ok "pkmd.postinst enables pkmd.service" || fail "pkmd.postinst does not enable pkmd.service"
for u in pkmd-rig.target pkmd-rig.service pkm-plant.service pkmd-vcan.service; do
  grep -q "deb-systemd-helper debian-installed '$u'" "$info/pkmd.postinst" ||
    fail "pkmd.postinst: $u not in the form that leaves it disabled"
done
for s in postinst preinst; do
  if [ -f "$info/pkmd.$s" ] && grep -n 'deb-systemd-invoke\|systemctl [^#]*\(start\|stop\)' "$info/pkmd.$s"; then
    fail "pkmd.$s starts, restarts or stops a unit (above)"
  fi
done
if grep -n 'deb-systemd-invoke' "$info/pkmd.prerm" | grep -v 'stop pkmd.service' ||
  ! grep -B2 'deb-systemd-invoke stop pkmd.service' "$info/pkmd.prerm" | grep -q '"$1" = remove'; then
  fail "pkmd.prerm: the units are not stopped on removal only"
else
  ok "pkmd's scripts start nothing, never stop it on upgrade, stop it on removal"
fi
if grep -n 'deb-systemd-invoke' "$info/pkm-web.postinst" | grep -v "try-restart 'pkm-web.service'"; then
  fail "pkm-web.postinst starts pkm-web.service (above)"
else
  ok "pkm-web.postinst starts nothing (try-restart after an upgrade only)"
fi

# --- pkmd-dev: a program built against the installed CMake package ----------------------------
# find_package(pkmd) from the root's /usr only (tests/install/consumer, as install_consumer
# does against `cmake --install`).
if "$cmake" -S "$src/tests/install/consumer" -B "$tmp/consumer" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$root/usr" -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF >"$tmp/consumer.log" 2>&1 &&
  "$cmake" --build "$tmp/consumer" >>"$tmp/consumer.log" 2>&1 && "$tmp/consumer/consumer" >>"$tmp/consumer.log" 2>&1; then
  grep -q "$root/usr/lib/[^/]*/cmake/pkmd" "$tmp/consumer/CMakeCache.txt" &&
    ok "pkmd-dev: tests/install/consumer builds against /usr/lib/*/cmake/pkmd and runs" ||
    fail "the consumer did not find pkmd in the root (CMakeCache.txt: $(grep pkmd_DIR "$tmp/consumer/CMakeCache.txt"))"
else
  tail -n 30 "$tmp/consumer.log"
  fail "pkmd-dev: tests/install/consumer does not configure, build or run against the package"
fi

# --- an edited conffile survives reinstalling ---------------------------------------------------
echo "# edited by the package test" >>"$root/etc/pkmd/pkmd.yaml"
cp "$root/etc/pkmd/pkmd.yaml" "$tmp/edited.yaml"
if dpkg_root "$tmp/install2.log" -i $debs; then
  cmp -s "$tmp/edited.yaml" "$root/etc/pkmd/pkmd.yaml" && ok "reinstall: the edited pkmd.yaml is kept, no question asked" ||
    fail "reinstall replaced the edited /etc/pkmd/pkmd.yaml"
  left=$(ls "$root/etc/pkmd" | grep 'dpkg-' || true)
  [ -z "$left" ] || fail "reinstall left $left"
fi

# --- ... and upgrading to a newer version whose default changed ---------------------------------
new=$version+pkgtest1
rp=$tmp/repack
dpkg-deb -R "$pkgdir/pkmd_${version}_${arch}.deb" "$rp" || exit 1
sed -i "s/^Version: .*/Version: $new/" "$rp/DEBIAN/control"
for c in pkmd.yaml pkmd-rig.yaml; do echo "# the default of version $new" >>"$rp/etc/pkmd/$c"; done
cp "$rp/etc/pkmd/pkmd.yaml" "$tmp/new-default.yaml"
cp "$rp/etc/pkmd/pkmd-rig.yaml" "$tmp/new-rig.yaml"
dpkg-deb -Zgzip -z1 -b "$rp" "$tmp/pkmd_${new}_${arch}.deb" >/dev/null || exit 1
# Edited here and changed in the package: the question dpkg asks; --force-confold is the
# answer "keep mine" that an unattended upgrade (apt -o Dpkg::Options::=--force-confold) gives.
if dpkg_root "$tmp/install3.log" --force-confold -i "$tmp/pkmd_${new}_${arch}.deb"; then
  v=$(query -W -f='${Version}' pkmd)
  [ "$v" = "$new" ] && ok "upgraded to $new" || fail "pkmd is $v after the upgrade, not $new"
  cmp -s "$tmp/edited.yaml" "$root/etc/pkmd/pkmd.yaml" && ok "upgrade: the edited pkmd.yaml is kept" ||
    fail "the upgrade replaced the edited /etc/pkmd/pkmd.yaml"
  cmp -s "$tmp/new-default.yaml" "$root/etc/pkmd/pkmd.yaml.dpkg-dist" &&
    ok "upgrade: the new default beside it as pkmd.yaml.dpkg-dist" || fail "no pkmd.yaml.dpkg-dist with the new default"
  cmp -s "$tmp/new-rig.yaml" "$root/etc/pkmd/pkmd-rig.yaml" && ok "upgrade: the unedited pkmd-rig.yaml takes the new default" ||
    fail "the unedited pkmd-rig.yaml did not take the new default"
  [ -L "$wants" ] && ok "upgrade: pkmd.service still enabled" || fail "the upgrade disabled pkmd.service"
fi

# --- purge --------------------------------------------------------------------------------------
if dpkg_root "$tmp/purge.log" --purge $packages; then
  [ ! -e "$root/etc/pkmd" ] && ok "purge: /etc/pkmd removed" || fail "purge left $(ls -A "$root/etc/pkmd")"
  [ ! -e "$wants" ] && [ ! -L "$wants" ] && ok "purge: the enable link removed" || fail "purge left $wants"
  [ ! -e "$root/usr/bin/pkmd" ] || fail "purge left /usr/bin/pkmd"
fi

host_state >"$tmp/host.after"
if cmp -s "$tmp/host.before" "$tmp/host.after"; then
  ok "the host is untouched ($(wc -l <"$tmp/host.after") places checked)"
else
  diff "$tmp/host.before" "$tmp/host.after"
  fail "the scratch-root install changed the host (above)"
fi
say "$(($(date +%s) - start)) s"
[ "$fails" -eq 0 ] || exit 1
echo "package installs, upgrades and purges as it should"

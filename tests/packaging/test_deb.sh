#!/bin/sh
# test_deb.sh BUILD_DIR CPACK VERSION SOURCE_DIR: builds calbench's .deb (cpack -G DEB, no rebuild: the
# install step does not depend on `all`), unpacks it into a scratch root (dpkg-deb -x, as
# dpkg --root would, without the maintainer scripts) and checks what an installed system has.
set -eu
build=$1
cpack=$2
version=$3
source=$4
scratch=$(mktemp -d "${TMPDIR:-/tmp}/calbench-deb.XXXXXX")
pids=""
trap 'for p in $pids; do kill "$p" 2>/dev/null; done; rm -rf "$scratch"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

start=$(date +%s)
(cd "$build" && "$cpack" -G DEB -B "$scratch/out" >"$scratch/cpack.log" 2>&1) ||
  { cat "$scratch/cpack.log"; fail "cpack -G DEB failed"; }
deb=$(ls "$scratch"/out/calbench_*.deb 2>/dev/null | head -1)
[ -n "$deb" ] || { cat "$scratch/cpack.log"; fail "cpack made no calbench_*.deb"; }
echo "built $(basename "$deb") ($(du -k "$deb" | cut -f1) KiB) in $(( $(date +%s) - start )) s"

dpkg-deb -f "$deb" Package | grep -qx calbench || fail "Package is not calbench"
dpkg-deb -f "$deb" Version | grep -qx "$version" || fail "Version is not $version"
depends=$(dpkg-deb -f "$deb" Depends)
echo "Depends: $depends"

root="$scratch/root"
dpkg-deb -x "$deb" "$root"

# The executables run from the scratch root.
out=$("$root/usr/bin/calbenchd" --version) || fail "calbenchd --version exited $?"
[ "$out" = "calbenchd $version" ] || fail "calbenchd --version said: $out"
"$root/usr/bin/calbench" --help >"$scratch/help.txt" || fail "calbench --help exited $?"
grep -q "calbench: multiposition (tumble) calibration" "$scratch/help.txt" || fail "calbench --help: $(head -3 "$scratch/help.txt")"
for sub in run runs bench status; do
  "$root/usr/bin/calbench" "$sub" --help >/dev/null || fail "calbench $sub --help exited $?"
done
"$root/usr/bin/calbench-sim" --help >/dev/null || fail "calbench-sim --help exited $?"

# The record store's PostgreSQL module: shipped where the executables look for it, which load it
# (and libpq) only when they open a postgresql: location. The packaged calbench on a location
# whose server is not there gets as far as libpq's connection attempt.
module="$root/usr/lib/calbench/calbench_store_postgresql.so"
[ -f "$module" ] || fail "/usr/lib/calbench/calbench_store_postgresql.so is not in the package"
objdump -p "$module" | awk '$1 == "NEEDED" { print $2 }' | grep -q '^libpq\.so' ||
  fail "the PostgreSQL module does not need libpq"
for bin in "$root"/usr/bin/*; do
  if objdump -p "$bin" | awk '$1 == "NEEDED" { print $2 }' | grep -q '^libpq\.so'; then
    fail "$(basename "$bin") needs libpq at start-up (the PostgreSQL module should)"
  fi
done
mkdir "$scratch/no-runs"
status=0
"$root/usr/bin/calbench" records rebuild "$scratch/no-runs" \
  --store "postgresql:host=$scratch/no-server dbname=records" >"$scratch/rebuild.out" \
  2>"$scratch/rebuild.err" || status=$?
[ "$status" = 1 ] || { cat "$scratch/rebuild.err"; fail "records rebuild on a missing server exited $status, not 1"; }
grep -q "cannot connect to the record store postgresql:host=$scratch/no-server dbname=records" \
  "$scratch/rebuild.err" || { cat "$scratch/rebuild.err"; fail "records rebuild did not reach libpq"; }
echo "the packaged calbench loads the PostgreSQL module: $(head -1 "$scratch/rebuild.err" | cut -c1-120)"

# The shipped files.
for f in usr/share/calbench/sequences/paper-3axis.json usr/share/calbench/sequences/quick-check.json \
         usr/share/calbench/sequences/noise-dwell.json usr/share/calbench/schemas/sequence.schema.json \
         usr/share/calbench/schemas/bench.schema.json usr/share/calbench/examples/bench-example.json \
         usr/share/calbench/examples/sim-bench.json usr/share/doc/calbench/README.md \
         usr/lib/systemd/system/calbenchd.service; do
  [ -f "$root/$f" ] || fail "/$f is not in the package"
done
# Every bench config of config/ is an example in the package.
for f in "$source"/config/*.json; do
  [ -f "$root/usr/share/calbench/examples/$(basename "$f")" ] ||
    fail "/usr/share/calbench/examples/$(basename "$f") (config/$(basename "$f")) is not in the package"
done

# The sequences the installed daemon offers (GET /api/v1/sequences, the dashboard's start form)
# are the sequences the package installs: the packaged calbench-sim on the packaged multisensor
# example, the packaged calbenchd on it, both stopped by their pids.
"$root/usr/bin/calbench-sim" --config "$root/usr/share/calbench/examples/sim-multisensor.json" \
  --time-scale 0 --ready-file "$scratch/sim.json" 2>"$scratch/sim.log" &
pids="$pids $!"
wait_file() {
  n=0
  while [ ! -s "$1" ]; do
    n=$((n + 1))
    [ $n -le 200 ] || { cat "$2"; fail "no $1 within 20 s"; }
    sleep 0.1
  done
}
wait_file "$scratch/sim.json" "$scratch/sim.log"
"$root/usr/bin/calbenchd" --config "$scratch/sim.json" --data-dir "$scratch/data" \
  --listen 127.0.0.1:0 --ready-file "$scratch/daemon.json" 2>"$scratch/daemon.log" &
pids="$pids $!"
wait_file "$scratch/daemon.json" "$scratch/daemon.log"
offered=$(python3 - "$scratch/daemon.json" <<'PY'
import json, sys, urllib.request
ready = json.load(open(sys.argv[1]))
token = open(ready["token_file"]).read().strip()
request = urllib.request.Request(ready["url"] + "/api/v1/sequences",
                                 headers={"Authorization": "Bearer " + token})
for s in json.load(urllib.request.urlopen(request, timeout=10))["sequences"]:
    print(s["name"])
PY
) || fail "GET /api/v1/sequences of the packaged calbenchd failed"
offered=$(echo "$offered" | sort)
installed=$(ls "$root/usr/share/calbench/sequences" | sort)
[ -n "$offered" ] || fail "the packaged calbenchd offers no sequence"
[ "$offered" = "$installed" ] ||
  fail "calbenchd offers: $(echo $offered); the package installs: $(echo $installed)"
echo "the package installs the sequences calbenchd offers: $(echo $installed)"
for p in $pids; do kill "$p" 2>/dev/null || true; done
pids=""


# The unit names what is installed: ExecStart's program, and the config the postinst makes
# from the example shipped.
unit="$root/usr/lib/systemd/system/calbenchd.service"
exec_line=$(sed -n 's/^ExecStart=//p' "$unit")
program=${exec_line%% *}
[ "$program" = /usr/bin/calbenchd ] || fail "ExecStart runs $program, not /usr/bin/calbenchd"
[ -x "$root$program" ] || fail "ExecStart's $program is not in the package"
case "$exec_line" in *"--config /etc/calbench/bench.json"*) ;; *) fail "ExecStart: $exec_line" ;; esac
grep -q "^WatchdogSec=" "$unit" || fail "the unit has no WatchdogSec="
grep -q "^MemoryMax=" "$unit" || fail "the unit has no MemoryMax="
# The sweeps' calibrations go nicer and come back to the daemon's own nice value: RLIMIT_NICE
# must allow that value, and the syscall filter the calls.
# LimitNICE= is read as a nice value only with its sign (systemd.exec(5)).
nice=$(sed -n 's/^Nice=//p' "$unit")
limit=$(sed -n 's/^LimitNICE=//p' "$unit")
case "$nice" in -*) signed="$nice" ;; +*) signed="$nice" ;; *) signed="+$nice" ;; esac
[ -n "$nice" ] && [ "$limit" = "$signed" ] || fail "LimitNICE=$limit is not the unit's Nice=$nice"
# After the line that refuses @resources, which an allow line before it would not undo.
refused=$(grep -n "^SystemCallFilter=~.*@resources" "$unit" | cut -d: -f1)
allowed=$(grep -n "^SystemCallFilter=setpriority sched_setscheduler$" "$unit" | cut -d: -f1)
[ -n "$refused" ] && [ -n "$allowed" ] && [ "$allowed" -gt "$refused" ] ||
  fail "the unit's syscall filter refuses setpriority or sched_setscheduler"
dpkg-deb -e "$deb" "$scratch/control"
for s in postinst prerm postrm; do
  [ -x "$scratch/control/$s" ] || fail "no executable $s in the package"
  sh -n "$scratch/control/$s" || fail "$s is not valid sh"
done
grep -q "/usr/share/calbench/examples/bench-example.json" "$scratch/control/postinst" ||
  fail "postinst does not install the shipped example as /etc/calbench/bench.json"
grep -q "/etc/calbench/bench.json" "$scratch/control/postinst" || fail "postinst: no /etc/calbench/bench.json"

# Every shared library an executable needs comes from a package in Depends. One dpkg -S for
# all of them (each call reads the whole database); a library is looked up under /lib and
# /usr/lib both, as merged /usr has it under either name.
needed="$scratch/needed.txt"
: >"$needed"
for bin in "$root"/usr/bin/* "$module"; do
  for soname in $(objdump -p "$bin" | awk '$1 == "NEEDED" { print $2 }'); do
    # "soname => path", or the dynamic loader's own line "/lib64/ld-linux-x86-64.so.2 (...)"
    # (a shared library that uses thread-local storage needs the loader by name).
    path=$(ldd "$bin" | awk -v s="$soname" '$1 == s { print $3; exit }
      substr($1, length($1) - length(s)) == "/" s { print $1; exit }')
    [ -n "$path" ] || fail "$(basename "$bin"): $soname is not found"
    echo "$(basename "$bin") $soname $(readlink -f "$path")" >>"$needed"
  done
done
paths=$(awk '{ p = $3; sub(/^\/usr/, "", p); print p; print "/usr" p }' "$needed" | sort -u)
# shellcheck disable=SC2086
dpkg -S $paths 2>/dev/null | sed 's/^\([^:]*\):[^ ]* \(.*\)$/\2 \1/' >"$scratch/owners.txt" || true
while read -r bin soname real; do
  base=${real#/usr}
  pkg=$(awk -v a="$base" -v b="/usr$base" '$1 == a || $1 == b { print $2; exit }' "$scratch/owners.txt")
  [ -n "$pkg" ] || fail "$bin: no package owns $real ($soname)"
  echo "$depends" | tr ',' '\n' | sed 's/^ *//; s/ .*//' | grep -qx "$pkg" ||
    fail "$bin needs $soname from $pkg, which Depends does not name"
done <"$needed"
echo "every NEEDED library of $(ls "$root"/usr/bin | tr '\n' ' ')and of the PostgreSQL module comes from Depends"
echo "ok: the package installs its executables, sequences, schemas, examples and unit"

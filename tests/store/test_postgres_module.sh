#!/bin/sh
# test_postgres_module.sh CALBENCH CALBENCHD MODULE: the record store's PostgreSQL backend is a
# module (store/src/postgres_module.hpp) that the executables load only to open a postgresql:
# location. Checked: neither executable needs libpq at start-up, the module does; calbench with
# the module beside it (bin/../lib/calbench) reaches libpq's connection attempt; a calbench with
# no module there, or with a library there that is not the module, says so, naming the path,
# exit 2 (the store location cannot be used), without any of the location's text.
set -eu
calbench=$1
calbenchd=$2
module=$3
scratch=$(mktemp -d "${TMPDIR:-/tmp}/calbench-pgmodule.XXXXXX")
trap 'rm -rf "$scratch"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
needed() { objdump -p "$1" | awk '$1 == "NEEDED" { print $2 }'; }

for program in "$calbench" "$calbenchd"; do
  if needed "$program" | grep -q '^libpq\.so'; then
    fail "$(basename "$program") needs libpq at start-up: $(needed "$program" | tr '\n' ' ')"
  fi
done
needed "$module" | grep -q '^libpq\.so' || fail "$module does not need libpq"
echo "calbench and calbenchd start without libpq; the module needs it"

mkdir "$scratch/runs"
location="postgresql:host=$scratch/no-server dbname=records"
rebuild() {  # rebuild CALBENCH: exit status in $status, stderr in $scratch/err
  status=0
  "$1" records rebuild "$scratch/runs" --store "$location" >"$scratch/out" 2>"$scratch/err" ||
    status=$?
}

rebuild "$calbench"
[ "$status" = 1 ] || { cat "$scratch/err"; fail "with the module: exit $status, not 1"; }
grep -q "cannot connect to the record store postgresql:host=$scratch/no-server dbname=records" \
  "$scratch/err" || { cat "$scratch/err"; fail "with the module: libpq was not reached"; }
echo "with the module: $(head -1 "$scratch/err" | cut -c1-160)"

mkdir -p "$scratch/alone/bin"
cp "$calbench" "$scratch/alone/bin/calbench"
rebuild "$scratch/alone/bin/calbench"
expected_path="$scratch/alone/lib/calbench/calbench_store_postgresql.so"
[ "$status" = 2 ] || { cat "$scratch/err"; fail "without the module: exit $status, not 2"; }
grep -q "needs calbench's PostgreSQL module $expected_path, which cannot be used" "$scratch/err" ||
  { cat "$scratch/err"; fail "without the module: the error does not name $expected_path"; }
echo "without the module: $(head -1 "$scratch/err" | cut -c1-200)"
# Unread by libpq, a location is named by its kind alone: nothing of its text, where a secret
# may hide that only libpq would find (a percent-escaped keyword of a URI's query).
status=0
"$scratch/alone/bin/calbench" records rebuild "$scratch/runs" \
  --store "postgresql://lab@$scratch/records?pass%77ord=hunter2" >"$scratch/out" 2>"$scratch/err" ||
  status=$?
[ "$status" = 2 ] || { cat "$scratch/err"; fail "without the module, a URI: exit $status, not 2"; }
grep -q "the record store postgresql: needs calbench's PostgreSQL module" "$scratch/err" ||
  { cat "$scratch/err"; fail "without the module, a URI: not named as a postgresql: location"; }
# Nor calbench's own words before it, which name the --store argument with its secrets masked.
if grep -q "hunter2" "$scratch/err"; then
  cat "$scratch/err"
  fail "without the module, the error shows the location's password"
fi

# Another library in the module's place (libpq itself): loaded, and refused as not the module.
libpq=$(ldd "$module" | awk '$1 ~ /^libpq\.so/ { print $3 }')
[ -n "$libpq" ] || fail "ldd finds no libpq for $module"
mkdir -p "$scratch/alone/lib/calbench"
cp "$libpq" "$expected_path"
rebuild "$scratch/alone/bin/calbench"
[ "$status" = 2 ] || { cat "$scratch/err"; fail "another library as the module: exit $status, not 2"; }
grep -q "$expected_path, which cannot be used: it is not calbench's PostgreSQL module" \
  "$scratch/err" || { cat "$scratch/err"; fail "another library as the module was not refused"; }
echo "another library as the module: $(head -1 "$scratch/err" | cut -c1-200)"

# The module of this build beside the copy: used.
cp "$module" "$expected_path"
rebuild "$scratch/alone/bin/calbench"
[ "$status" = 1 ] && grep -q "cannot connect to the record store" "$scratch/err" ||
  { cat "$scratch/err"; fail "the module beside a copy of calbench was not used (exit $status)"; }
echo "ok"

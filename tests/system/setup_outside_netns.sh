#!/usr/bin/env bash
# Set-up (apt) never runs inside a private network namespace, whatever entry point a user takes
# first (issue 23). A fake apt-get / dpkg-query / sudo first on PATH records every apt call with
# the network namespace it ran in; a fake unshare records when the namespace is entered, then
# runs the real one. Checks:
#   - scripts/netns, scripts/smoke (through netns), scripts/test (fake ctest) and scripts/bench
#     install the packages outside the namespace, before unshare;
#   - scripts/lane train inside a namespace with packages missing stops with one line saying
#     to run scripts/setup outside, and calls no apt;
#   - apt is retried on transient failures, and a lasting failure names the packages.
set -uo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp" "$root/runs/setup-test-$$"' EXIT
fake=$tmp/bin
mkdir -p "$fake"
host_ns=$(readlink /proc/self/ns/net)
export FAKE_LOG=$tmp/calls FAKE_STATE=$tmp/installed FAKE_FAILS=$tmp/fails

cat >"$fake/apt-get" <<'EOF'
#!/usr/bin/env bash
echo "apt-get $(readlink /proc/self/ns/net) $*" >>"$FAKE_LOG"
n=$(cat "$FAKE_FAILS" 2>/dev/null || echo 0)
if [ "$n" -gt 0 ]; then echo $((n - 1)) >"$FAKE_FAILS"; echo "E: Temporary failure resolving 'deb.debian.org'" >&2; exit 100; fi
if [ "$1" = install ]; then for p in "$@"; do case "$p" in -*|install) ;; *) echo "$p" >>"$FAKE_STATE" ;; esac; done; fi
exit 0
EOF
cat >"$fake/dpkg-query" <<'EOF'
#!/usr/bin/env bash
p=${*: -1}
grep -qx "$p" "$FAKE_STATE" 2>/dev/null && { printf 'install ok installed'; exit 0; }
exit 1
EOF
cat >"$fake/sudo" <<'EOF'
#!/usr/bin/env bash
exec "$@"
EOF
cat >"$fake/unshare" <<EOF
#!/usr/bin/env bash
echo "unshare \$(readlink /proc/self/ns/net)" >>"\$FAKE_LOG"
exec $(command -v unshare) "\$@"
EOF
cat >"$fake/ctest" <<'EOF'
#!/usr/bin/env bash
echo "ctest $(readlink /proc/self/ns/net)" >>"$FAKE_LOG"
EOF
chmod +x "$fake"/*
# LANE_SETUP_NO_BUILD: the packages step only (no ninja on the build tree the suite runs from).
export PATH=$fake:$PATH LANE_SETUP_BACKOFF_S=0.1 LANE_SETUP_NO_BUILD=1
unset LANE_SETUP_DONE LANE_IN_NETNS

fail=0
bad() { echo "FAIL: $*"; sed 's/^/  calls: /' "$FAKE_LOG" 2>/dev/null; fail=1; }
fresh() { rm -f "$FAKE_LOG" "$FAKE_STATE"; echo "${1:-0}" >"$FAKE_FAILS"; }
# apt ran, every time in the host's namespace, and before the first unshare.
apt_outside_first() {  # what
  grep -q '^apt-get .* install' "$FAKE_LOG" 2>/dev/null || { bad "$1: no apt-get install"; return; }
  if grep "^apt-get" "$FAKE_LOG" | grep -vqF "apt-get $host_ns "; then bad "$1: apt-get ran inside a namespace"; fi
  local first_unshare last_apt
  first_unshare=$(grep -n '^unshare' "$FAKE_LOG" | head -1 | cut -d: -f1)
  last_apt=$(grep -n '^apt-get' "$FAKE_LOG" | tail -1 | cut -d: -f1)
  if [ -n "$first_unshare" ] && [ "$last_apt" -gt "$first_unshare" ]; then bad "$1: apt-get after unshare"; fi
}

fresh; "$root/scripts/netns" true >/dev/null 2>"$tmp/err" || bad "scripts/netns true: $(tail -1 "$tmp/err")"
apt_outside_first "scripts/netns"
grep -q '^unshare' "$FAKE_LOG" || bad "scripts/netns did not unshare"

fresh; "$root/scripts/smoke" --help >/dev/null 2>"$tmp/err" || bad "scripts/smoke --help: $(tail -1 "$tmp/err")"
apt_outside_first "scripts/smoke"

fresh; "$root/scripts/test" -R no-such-test >/dev/null 2>"$tmp/err" || bad "scripts/test: $(tail -1 "$tmp/err")"
apt_outside_first "scripts/test"
[ "$(grep -n '^ctest' "$FAKE_LOG" | cut -d: -f1)" -gt "$(grep -n '^apt-get' "$FAKE_LOG" | tail -1 | cut -d: -f1)" ] ||
  bad "scripts/test ran ctest before set-up"

fresh; LANE_BIN=$tmp/nobin "$root/scripts/bench" no-such-bench >/dev/null 2>"$tmp/err"
apt_outside_first "scripts/bench"

# The README's first command on a machine without the packages: set-up outside, then the
# run inside (here it stops at once: LANE_BIN has no binaries; what matters is where apt ran).
fresh; LANE_BIN=$tmp/nobin "$root/scripts/netns" "$root/scripts/lane" train --task reach --steps 10 \
  --name setup-test-$$ >/dev/null 2>"$tmp/err"
apt_outside_first "scripts/netns scripts/lane train"

# Inside a namespace with packages missing: one line saying what to run, no apt call.
fresh; LANE_SETUP_DONE=1 LANE_BIN=$tmp/nobin "$root/scripts/netns" "$root/scripts/lane" train --task reach --steps 10 \
  --name setup-test-$$ >/dev/null 2>"$tmp/err" && bad "lane train inside a namespace without packages succeeded"
grep -q '^apt-get' "$FAKE_LOG" && bad "lane train inside a namespace called apt-get"
grep -q 'run scripts/setup outside' "$tmp/err" || bad "no 'run scripts/setup outside' line: $(cat "$tmp/err")"
[ "$(grep -c . "$tmp/err")" = 1 ] || bad "inside a namespace: $(grep -c . "$tmp/err") lines on stderr, want 1: $(cat "$tmp/err")"

# Transient apt failures are retried ...
fresh 2; "$root/scripts/setup" --no-build >/dev/null 2>"$tmp/err" || bad "setup did not survive 2 transient failures: $(tail -1 "$tmp/err")"
[ "$(grep -c '^apt-get' "$FAKE_LOG")" -ge 3 ] || bad "setup did not retry apt-get"
# ... and a lasting failure names what could not be installed.
fresh 1000; "$root/scripts/setup" --no-build >/dev/null 2>"$tmp/err" && bad "setup succeeded with apt failing"
grep -q '^setup: could not install: .*libsqlite3-dev' "$tmp/err" || bad "no 'could not install' line naming the packages: $(tail -2 "$tmp/err")"

[ $fail = 0 ] && echo "setup outside the namespace: ok"
exit $fail

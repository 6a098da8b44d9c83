#!/usr/bin/env bash
# Proves the README's set-up on a machine that has nothing installed: makes a minimal Debian 12
# root with debootstrap (minbase plus git, ca-certificates and sudo, nothing else), clones this
# checkout's HEAD into it, and runs there, as root, the README's two commands:
#   bash scripts/test.sh                 (installs every package, builds, runs the tests)
#   bash scripts/train.sh env_steps=N    (the main command, a short budget)
# then reports each step's time, the test summary and the tests that skipped (with their reason).
# A package that scripts/install_deps.sh forgets makes a step fail here even when the developer's
# machine has it.
#
#   sudo bash scripts/fresh_check.sh            the whole test command in the fresh root
#   sudo bash scripts/fresh_check.sh --subset   the tests labelled `setup` (see below) only
#
# --subset (what .ci/run uses, to stay within CI's time) still installs everything and builds
# every target, the fuzzers included, so a missing package, header or library fails the build;
# of the tests it runs those labelled `setup`: one per outside tool the product drives (gnuplot,
# Chromium, docker-compose's YAML, Slurm and munge, ip netns, the CLI and a learner with its
# workers over ZeroMQ), which fail when a tool is missing at run time rather than at build time.
#
# Needs root (debootstrap, chroot, mounts) and the Debian archive this machine's apt uses.
# Environment: FRESH_ROOT (default: a new folder under /var/tmp), FRESH_KEEP=1 keeps the root
# afterwards, FRESH_TRAIN_STEPS (default 20000). The report goes to stdout and to FRESH_ROOT.log,
# the commands' whole output to FRESH_ROOT.test.log and FRESH_ROOT.train.log.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$(pwd)"

subset=0
case "${1:-}" in
  "") ;;
  --subset) subset=1 ;;
  *) echo "fresh_check: unknown argument '$1' (allowed: --subset, or nothing for the whole test command)" >&2; exit 2 ;;
esac
if [ "$(id -u)" -ne 0 ]; then
  echo "fresh_check: needs root (debootstrap, chroot and mounts); run it with sudo" >&2
  exit 2
fi
if ! command -v debootstrap > /dev/null 2>&1; then
  echo "fresh_check: debootstrap is not installed (scripts/install_deps.sh installs it)" >&2
  exit 2
fi

# the Debian archive this machine's apt uses (deb822 sources first, then the one-line format)
mirror=""
if [ -f /etc/apt/sources.list.d/debian.sources ]; then
  mirror="$(awk '/^URIs:/ {print $2; exit}' /etc/apt/sources.list.d/debian.sources)"
fi
if [ -z "$mirror" ] && [ -f /etc/apt/sources.list ]; then
  mirror="$(awk '$1 == "deb" && $3 == "bookworm" {print $2; exit}' /etc/apt/sources.list)"
fi
mirror="${mirror:-http://deb.debian.org/debian}"

root="${FRESH_ROOT:-$(mktemp -d /var/tmp/macmappo-fresh.XXXXXX)}"
report="${root}.log"
train_steps="${FRESH_TRAIN_STEPS:-20000}"
: > "$report"
say() { echo "fresh_check: $*" | tee -a "$report"; }

# every mount under the root, deepest first
mounts_under_root() { awk -v r="$root/" 'index($2 "/", r) == 1 {print $2}' /proc/mounts | sort -r; }
cleanup() {
  local m
  for m in $(mounts_under_root); do umount -l "$m" 2> /dev/null || true; done
  if [ -n "$(mounts_under_root)" ]; then
    say "left $root in place: something is still mounted under it"
  elif [ "${FRESH_KEEP:-0}" != 1 ]; then
    rm -rf "$root"
  fi
}
trap cleanup EXIT

step_start=0
begin() { step_start=$(date +%s); say "$1 ..."; }
end() { say "$1: $(( $(date +%s) - step_start )) s"; }

# 1. a minimal Debian 12 root, as a new user's machine (apt's download cache shared with this
#    machine's, so repeated checks fetch each package once; what is installed is the root's own)
begin "debootstrap bookworm (minbase + git, ca-certificates, sudo) from $mirror into $root"
debootstrap --variant=minbase --include=git,ca-certificates,sudo --cache-dir=/var/cache/apt/archives \
  bookworm "$root" "$mirror" > "$root.debootstrap.log" 2>&1 || { say "debootstrap failed:"; tail -20 "$root.debootstrap.log" | tee -a "$report"; exit 1; }
end "debootstrap"
# apt's sources as a fresh Debian 12 install has them: the release, its updates and security
if [ -f /etc/apt/sources.list.d/debian.sources ]; then
  cp /etc/apt/sources.list.d/debian.sources "$root/etc/apt/sources.list.d/debian.sources"
  rm -f "$root/etc/apt/sources.list"
fi
cp /etc/resolv.conf "$root/etc/resolv.conf" 2> /dev/null || true
cp /etc/hosts "$root/etc/hosts" 2> /dev/null || true
echo "$(hostname)" > "$root/etc/hostname"
# what a real machine has mounted: /proc, /sys (cgroups for slurmd), /dev, /dev/pts, /dev/shm
mount -t proc proc "$root/proc"
mount --rbind /sys "$root/sys"
mount --make-rslave "$root/sys"
mount --rbind /dev "$root/dev"
mount --make-rslave "$root/dev"
mkdir -p "$root/run" "$root/tmp"
mount -t tmpfs tmpfs "$root/run"
chmod 1777 "$root/tmp"
mount --bind /var/cache/apt/archives "$root/var/cache/apt/archives"

# 2. the checkout as a user gets it: a clone of HEAD
begin "clone $(git rev-parse --short HEAD)"
git clone -q "file://$repo" "$root/root/macmappo"
end "clone"

in_root() {
  chroot "$root" /usr/bin/env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    LANG=C.UTF-8 TERM=dumb CI="${CI:-}" FUZZ_SECONDS="${FUZZ_SECONDS:-30}" MACMAPPO_CTEST_ARGS="${1}" \
    bash -c "cd /root/macmappo && ${2}"
}

# 3. the README's test command
status=0
begin "bash scripts/test.sh$([ $subset = 1 ] && echo ' (tests labelled setup)')"
ctest_args=""
[ $subset = 1 ] && ctest_args="-L setup"
if in_root "$ctest_args" "bash scripts/test.sh" > "$root.test.log" 2>&1; then end "test command passed"; else
  status=1
  end "test command FAILED"
  tail -60 "$root.test.log" | tee -a "$report"
fi
grep -E "tests passed|tests failed out of|passed, [0-9]+ failed" "$root.test.log" | tee -a "$report" || true
# each skipped test with the reason it gave (ctest's log holds every test's output)
last_test_log="$root/root/macmappo/build/Testing/Temporary/LastTest.log"
if [ -f "$last_test_log" ]; then
  awk '/^[0-9]+\/[0-9]+ Testing: / {name = $3} /: Skipped$/ {getline why; print "  skipped: " name ": " why}' \
    "$last_test_log" | tee -a "$report"
fi

# 4. the README's main command, a short run
if [ $status = 0 ]; then
  begin "bash scripts/train.sh env_steps=$train_steps"
  if in_root "" "bash scripts/train.sh env_steps=$train_steps eval_every_episodes=0 --run-dir runs/fresh-check" \
      > "$root.train.log" 2>&1 && [ -s "$root/root/macmappo/runs/fresh-check/metrics.csv" ]; then
    end "train command passed"
    grep -E "learner: stopping|learner: accounting" "$root.train.log" | tee -a "$report" || true
  else
    status=1
    end "train command FAILED"
    tail -40 "$root.train.log" | tee -a "$report"
  fi
fi

say "report in $report (logs: $root.test.log, $root.train.log)"
if [ $status = 0 ]; then say "passed"; else say "FAILED"; fi
exit $status

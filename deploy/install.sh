#!/usr/bin/env bash
# Installs circum on a vehicle's backseat computer: the `circum` system user, the binary in
# /usr/local/bin, the mission file and its vehicle id in /etc/circum, the fleet key (mode 0600,
# owned by circum), and the systemd unit circum@NAME.service, enabled (not started: run the
# preflight first, see deploy/README.md). Run it again to update: every step is idempotent.
#
#   sudo deploy/install.sh --config MISSION.toml --vehicle ID [--key-file KEY] [--name NAME]
#                          [--binary PATH] [--dry-run] [--prefix DIR]
#
# --dry-run prints each step instead of doing it (no root needed); --prefix DIR puts every path
# under DIR, for a dry run or to look at what would be written.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(dirname "$here")"

config=""
vehicle=""
key_file=""
name=""
binary="$repo/target/release/circum"
dry_run=0
prefix=""

usage() {
    sed -n '7,8p' "$0" | sed 's/^# \{0,1\}//' >&2
    exit 2
}

while [ $# -gt 0 ]; do
    case "$1" in
    --config) config="${2:?--config needs a file}"; shift 2 ;;
    --vehicle) vehicle="${2:?--vehicle needs an id}"; shift 2 ;;
    --key-file) key_file="${2:?--key-file needs a file}"; shift 2 ;;
    --name) name="${2:?--name needs a name}"; shift 2 ;;
    --binary) binary="${2:?--binary needs a path}"; shift 2 ;;
    --prefix) prefix="${2:?--prefix needs a directory}"; shift 2 ;;
    --dry-run) dry_run=1; shift ;;
    -h | --help) usage ;;
    *) echo "install.sh: unknown argument $1" >&2; usage ;;
    esac
done

fail() {
    echo "install.sh: $*" >&2
    exit 1
}

[ -n "$config" ] || fail "--config MISSION.toml is required"
[ -n "$vehicle" ] || fail "--vehicle ID is required"
case "$vehicle" in *[!0-9]* | "") fail "--vehicle $vehicle is not a vehicle id (digits)" ;; esac
[ -f "$config" ] || fail "--config $config: no such file"
[ -n "$name" ] || name="$(basename "$config" .toml)"
case "$name" in *[!A-Za-z0-9_.-]* | "") fail "--name $name: letters, digits, '_', '.', '-' only (it names the unit)" ;; esac
if [ -n "$key_file" ] && [ ! -f "$key_file" ]; then fail "--key-file $key_file: no such file"; fi
if [ "$dry_run" -eq 0 ]; then
    [ -x "$binary" ] || fail "--binary $binary is not an executable (build it: cargo build --release)"
    [ "$(id -u)" -eq 0 ] || fail "run it as root (sudo), or with --dry-run to see the steps"
    [ -z "$prefix" ] || fail "--prefix is for --dry-run: the user and the unit go on this machine"
fi

bin_dir="$prefix/usr/local/bin"
etc_dir="$prefix/etc/circum"
unit_dir="$prefix/etc/systemd/system"
unit="circum@$name.service"

# One step: printed, then done unless --dry-run.
step() {
    echo "+ $*"
    if [ "$dry_run" -eq 0 ]; then
        "$@"
    fi
}

echo "== user: circum (system user, no login, home /var/lib/circum)"
if id circum >/dev/null 2>&1; then
    echo "  circum exists"
else
    step useradd --system --user-group --home-dir /var/lib/circum --no-create-home \
        --shell /usr/sbin/nologin circum
fi

echo "== binary: $bin_dir/circum"
step install -D -m 0755 "$binary" "$bin_dir/circum"

echo "== mission: $etc_dir/$name.toml, vehicle $vehicle in $etc_dir/$name.env"
step install -d -m 0755 "$etc_dir"
step install -m 0644 "$config" "$etc_dir/$name.toml"
env_text="CIRCUM_VEHICLE=$vehicle"
echo "+ write '$env_text' to $etc_dir/$name.env (mode 0644)"
if [ "$dry_run" -eq 0 ]; then
    printf '%s\n' "$env_text" >"$etc_dir/$name.env"
    chmod 0644 "$etc_dir/$name.env"
fi
step install -m 0644 "$here/README.md" "$etc_dir/README.md"

echo "== log and state directories: /var/log/circum/$name and /var/lib/circum, owned by circum"
step install -d -m 0755 "$prefix/var/log/circum"
step install -d -m 0750 -o circum -g circum "$prefix/var/log/circum/$name" "$prefix/var/lib/circum"

echo "== fleet key: $etc_dir/fleet.key (mode 0600, owner circum)"
if [ -n "$key_file" ]; then
    step install -m 0600 -o circum -g circum "$key_file" "$etc_dir/fleet.key"
elif [ -f "$etc_dir/fleet.key" ]; then
    # Already there: make sure of its owner and mode (a copy by hand may have left 0644).
    step chown circum:circum "$etc_dir/fleet.key"
    step chmod 0600 "$etc_dir/fleet.key"
else
    echo "  no --key-file and none installed: a mission with key_file = \"/etc/circum/fleet.key\" will be NO-GO"
fi

echo "== unit: $unit_dir/circum@.service, enabled as $unit"
step install -D -m 0644 "$here/circum@.service" "$unit_dir/circum@.service"
step systemctl daemon-reload
step systemctl enable "$unit"

echo "== done. Next: sudo -u circum $bin_dir/circum preflight $etc_dir/$name.toml --vehicle $vehicle --log-dir /var/log/circum/$name"
echo "   then: sudo systemctl start $unit; journalctl -u $unit -f"

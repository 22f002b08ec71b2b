#!/usr/bin/env bash
# Starts the machine's PostgreSQL 15 cluster for the tests (installing it if missing) and
# makes sure a role for them exists; prints the admin URL the tests read from
# LANDING_LAB_TEST_POSTGRES. Each test makes and drops its own throwaway database on it
# (landing_db::scratch). Idempotent; needs root (it runs the server as `postgres`).
#
#   export LANDING_LAB_TEST_POSTGRES="$(bash scripts/test-postgres.sh)"
set -euo pipefail
log() { printf '[postgres] %s\n' "$*" >&2; }

ROLE=landing_test
PASSWORD=landing_test
PORT=5432

# Standard output carries the URL alone: what the tools print (pg_ctlcluster says "Removed
# stale pid file." on stdout) goes to standard error, and no process started here (the
# server above all) keeps the caller's standard output open.
{
if ! command -v pg_ctlcluster >/dev/null || ! ls /usr/lib/postgresql/*/bin/postgres >/dev/null 2>&1; then
  log "installing PostgreSQL from Debian's packages"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null
fi
# The newest cluster on this machine (Debian's package creates 15/main).
read -r VERSION CLUSTER PORT STATUS _ < <(pg_lsclusters --no-header | sort -k1,1n | tail -1)
if [ -z "${VERSION:-}" ]; then
  log "no PostgreSQL cluster on this machine: creating 15/main"
  pg_createcluster 15 main >/dev/null
  read -r VERSION CLUSTER PORT STATUS _ < <(pg_lsclusters --no-header | sort -k1,1n | tail -1)
fi
if [ "$STATUS" != online ]; then
  log "starting cluster $VERSION/$CLUSTER on port $PORT"
  pg_ctlcluster "$VERSION" "$CLUSTER" start
fi
for _ in $(seq 1 30); do
  runuser -u postgres -- psql -p "$PORT" -qAtc 'SELECT 1' >/dev/null 2>&1 && break
  sleep 1
done
runuser -u postgres -- psql -p "$PORT" -v ON_ERROR_STOP=1 -qAt >/dev/null <<SQL
DO \$\$ BEGIN
  IF NOT EXISTS (SELECT FROM pg_roles WHERE rolname = '$ROLE') THEN
    CREATE ROLE $ROLE LOGIN CREATEDB PASSWORD '$PASSWORD';
  END IF;
END \$\$;
SQL
# Databases that earlier test runs left (named landing_test_<pid>_...; a test drops only its
# own, and only when it runs again): those of processes no longer alive.
for db in $(runuser -u postgres -- psql -p "$PORT" -qAtc "SELECT datname FROM pg_database WHERE datname LIKE 'landing\_test\_%'"); do
  pid="${db#landing_test_}"; pid="${pid%%_*}"
  if [ ! -d "/proc/$pid" ]; then
    runuser -u postgres -- psql -p "$PORT" -qc "DROP DATABASE IF EXISTS $db WITH (FORCE)" >/dev/null
  fi
done
} >&2
echo "postgres://$ROLE:$PASSWORD@127.0.0.1:$PORT/postgres"

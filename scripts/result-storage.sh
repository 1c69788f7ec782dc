#!/usr/bin/env bash
# The table of result column types in docs/performance.md ("Result storage in PostgreSQL"): a
# 20-speed cascade result made with the release binary, stored 20 times as jsonb (pglz and
# lz4), text and bytea (lz4) in a throwaway PostgreSQL cluster; prints psql's timings and
# pg_column_size.
#
#   bash scripts/result-storage.sh
#
# Needs Debian's postgresql package; run as root (the server runs as `postgres`) or as a user
# who may run initdb.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -n 1)
work=$(mktemp -d)
as_server() { if [ "$(id -u)" -eq 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi; }
[ "$(id -u)" -ne 0 ] || chown postgres "$work"
chmod 755 "$work"
cleanup() { as_server "$bin/pg_ctl" -D "$work/data" -m fast -w stop >/dev/null 2>&1 || true; rm -rf "$work"; }
trap cleanup EXIT

cargo build --release --quiet
./target/release/rotordiag cascade --preset dual-rotor-rig --lp-rpm 1000:3200 --steps 20 \
    --speed-ratio 1.58 --transient 0.5 --record 1 > "$work/cascade.json"
chmod 644 "$work/cascade.json"
echo "cascade result: $(stat -c %s "$work/cascade.json") bytes of JSON"

as_server "$bin/initdb" -D "$work/data" -A trust -U postgres --no-sync >/dev/null
as_server "$bin/pg_ctl" -D "$work/data" -o "-p 55432 -k $work -c listen_addresses=''" -w start >/dev/null
as_server psql -h "$work" -p 55432 -U postgres -q -v file="$work/cascade.json" <<'SQL'
CREATE TABLE j (id int, v jsonb);
CREATE TABLE jl (id int, v jsonb COMPRESSION lz4);
CREATE TABLE t (id int, v text);
CREATE TABLE bl (id int, v bytea COMPRESSION lz4);
\timing on
\echo write 20: jsonb, pglz
INSERT INTO j SELECT g, pg_read_file(:'file')::jsonb FROM generate_series(1, 20) g;
\echo write 20: jsonb, lz4
INSERT INTO jl SELECT g, pg_read_file(:'file')::jsonb FROM generate_series(1, 20) g;
\echo write 20: text, pglz
INSERT INTO t SELECT g, pg_read_file(:'file') FROM generate_series(1, 20) g;
\echo write 20: bytea, lz4
INSERT INTO bl SELECT g, convert_to(pg_read_file(:'file'), 'UTF8') FROM generate_series(1, 20) g;
\echo read 20: jsonb, pglz
COPY (SELECT v FROM j) TO '/dev/null';
\echo read 20: jsonb, lz4
COPY (SELECT v FROM jl) TO '/dev/null';
\echo read 20: text, pglz
COPY (SELECT v FROM t) TO '/dev/null';
\echo read 20: bytea, lz4
COPY (SELECT v FROM bl) TO '/dev/null';
\timing off
SELECT 'jsonb, pglz' AS column_type, avg(pg_column_size(v))::int AS stored_bytes FROM j
UNION ALL SELECT 'jsonb, lz4', avg(pg_column_size(v))::int FROM jl
UNION ALL SELECT 'text, pglz', avg(pg_column_size(v))::int FROM t
UNION ALL SELECT 'bytea, lz4', avg(pg_column_size(v))::int FROM bl;
SQL

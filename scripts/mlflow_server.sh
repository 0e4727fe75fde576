#!/usr/bin/env bash
# A shared MLflow tracking server as a lab runs one: PostgreSQL as the backend store, artifacts
# uploaded to and downloaded through the server (`--serve-artifacts`, so jobs on other nodes
# never need its filesystem), and MLflow's basic-auth app. Everything lives in one folder.
#
#   scripts/mlflow_server.sh start          # idempotent; prints the URL and the admin's login
#   scripts/mlflow_server.sh add-user NAME  # a lab member's login (needs the server running)
#   scripts/mlflow_server.sh status | stop
#
# Settings (environment): TRIP_EXP_SERVER_DIR (/tmp/trip_exp-mlflow), MLFLOW_HOST
# (127.0.0.1; see docs/cluster.md, "What to expose", before binding another address), MLFLOW_PORT (5000), PG_PORT
# (5433), MLFLOW_WORKERS (4), MLFLOW_AUTH (1: basic-auth; 0: no login, for a machine of one),
# MLFLOW_AUTH_CACHE_S (60: how long a worker trusts a checked login; 0: check every request).
# MLFLOW_DEFAULT_PERMISSION (EDIT: every user may log runs to every experiment, as a lab
# sharing `trip_exp-<profile>-<data>` needs; READ: only to their own and granted ones).
# Needs Debian's postgresql (installed when missing and run as root) and `pip install -e
# '.[dev]'` (mlflow[auth], psycopg 3). As root the database runs as the `postgres` user.
set -euo pipefail

DIR=${TRIP_EXP_SERVER_DIR:-/tmp/trip_exp-mlflow}
HOST=${MLFLOW_HOST:-127.0.0.1}
PORT=${MLFLOW_PORT:-5000}
PG_PORT=${PG_PORT:-5433}
WORKERS=${MLFLOW_WORKERS:-4}
AUTH=${MLFLOW_AUTH:-1}
AUTH_CACHE_S=${MLFLOW_AUTH_CACHE_S:-60}
PERMISSION=${MLFLOW_DEFAULT_PERMISSION:-EDIT}
PGDATA=$DIR/pg
URL=http://$HOST:$PORT

pg_bin() {
    local bin
    bin=$(ls -d /usr/lib/postgresql/*/bin 2>/dev/null | sort -V | tail -1)
    if [ -z "$bin" ]; then
        if [ "$(id -u)" = 0 ]; then
            echo "installing Debian's postgresql" >&2
            DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null
            bin=$(ls -d /usr/lib/postgresql/*/bin | sort -V | tail -1)
        else
            echo "mlflow_server.sh: PostgreSQL is not installed (apt-get install postgresql)" >&2
            exit 2
        fi
    fi
    echo "$bin"
}

as_db_owner() {  # PostgreSQL refuses to run as root
    if [ "$(id -u)" = 0 ]; then runuser -u postgres -- "$@"; else "$@"; fi
}

secret() {  # a generated password, kept (mode 600) in the folder
    local file=$DIR/$1
    [ -s "$file" ] || (umask 077 && python -c "import secrets; print(secrets.token_urlsafe(18))" >"$file")
    cat "$file"
}

pg_running() { as_db_owner "$BIN/pg_ctl" -D "$PGDATA" status >/dev/null 2>&1; }
server_running() { [ -f "$DIR/mlflow.pid" ] && kill -0 "$(cat "$DIR/mlflow.pid")" 2>/dev/null; }

start_db() {
    mkdir -p "$DIR"
    chmod 755 "$DIR"
    if [ "$(id -u)" = 0 ] && ! runuser -u postgres -- test -x "$DIR"; then
        echo "mlflow_server.sh: the postgres user cannot reach $DIR (a parent folder is" \
            "private); set TRIP_EXP_SERVER_DIR to a folder under /tmp or /srv" >&2
        exit 2
    fi
    local pw
    pw=$(secret db_password)
    if [ ! -f "$PGDATA/PG_VERSION" ]; then
        mkdir -p "$PGDATA"
        [ "$(id -u)" = 0 ] && chown postgres: "$PGDATA"
        chmod 700 "$PGDATA"
        local pwfile
        pwfile=$(mktemp)
        echo "$pw" >"$pwfile"
        [ "$(id -u)" = 0 ] && chown postgres: "$pwfile"
        as_db_owner "$BIN/initdb" -D "$PGDATA" -U mlflow --pwfile="$pwfile" \
            --auth-local=peer --auth-host=scram-sha-256 >"$DIR/initdb.log"
        rm -f "$pwfile"
    fi
    if ! pg_running; then
        as_db_owner "$BIN/pg_ctl" -D "$PGDATA" -l "$PGDATA/server.log" -w start \
            -o "-p $PG_PORT -k $PGDATA -c listen_addresses=127.0.0.1 -c max_connections=300" \
            >/dev/null
    fi
    for db in mlflow mlflow_auth; do
        PGPASSWORD=$pw "$BIN/psql" -h 127.0.0.1 -p "$PG_PORT" -U mlflow -d postgres -tAc \
            "SELECT 1 FROM pg_database WHERE datname = '$db'" | grep -q 1 ||
            PGPASSWORD=$pw "$BIN/createdb" -h 127.0.0.1 -p "$PG_PORT" -U mlflow "$db"
    done
}

start_server() {
    local pw store
    pw=$(secret db_password)
    store="postgresql+psycopg://mlflow:$pw@127.0.0.1:$PG_PORT/mlflow"  # psycopg 3, whatever SQLAlchemy's default
    local app=()
    if [ "$AUTH" = 1 ]; then
        (umask 077 && cat >"$DIR/auth.ini" <<INI
[mlflow]
default_permission = $PERMISSION
database_uri = postgresql+psycopg://mlflow:$pw@127.0.0.1:$PG_PORT/mlflow_auth
admin_username = admin
admin_password = $(secret admin_password)
authorization_function = mlflow.server.auth:authenticate_request_basic_auth
# Checking a password costs ~0.2 s of hashing: a worker remembers a good login this long
# (a changed or removed password takes up to this long to reach every worker).
auth_cache_ttl_seconds = $AUTH_CACHE_S
INI
        )
        export MLFLOW_AUTH_CONFIG_PATH=$DIR/auth.ini
        # CSRF protection of the UI's login: one key for every worker and restart
        MLFLOW_FLASK_SERVER_SECRET_KEY=$(secret flask_secret_key)
        export MLFLOW_FLASK_SERVER_SECRET_KEY
        app=(--app-name basic-auth)
    fi
    mkdir -p "$DIR/artifacts"
    # No usage telemetry: a lab's server should not phone home (nor can it here).
    MLFLOW_DISABLE_TELEMETRY=${MLFLOW_DISABLE_TELEMETRY:-true} \
        setsid python -m mlflow server --host "$HOST" --port "$PORT" --workers "$WORKERS" \
        --backend-store-uri "$store" --serve-artifacts --artifacts-destination "$DIR/artifacts" \
        "${app[@]}" >"$DIR/mlflow.log" 2>&1 </dev/null &
    echo $! >"$DIR/mlflow.pid"
    for _ in $(seq 240); do
        curl -sf "$URL/health" >/dev/null && return
        server_running || break
        sleep 0.5
    done
    echo "mlflow_server.sh: the server did not start; its log:" >&2
    tail -20 "$DIR/mlflow.log" >&2
    exit 1
}

case ${1:-start} in
start)
    BIN=$(pg_bin)
    start_db
    server_running || start_server
    echo "MLflow server $URL (PostgreSQL on 127.0.0.1:$PG_PORT, artifacts in $DIR/artifacts)"
    echo "python -m trip_exp ... tracking=server tracking.uri=$URL"
    if [ "$AUTH" = 1 ]; then
        echo "admin login: export MLFLOW_TRACKING_USERNAME=admin MLFLOW_TRACKING_PASSWORD=$(secret admin_password)"
    fi
    ;;
add-user)
    name=${2:?usage: scripts/mlflow_server.sh add-user NAME}
    if [ ! -s "$DIR/admin_password" ] || ! curl -sf "$URL/health" >/dev/null; then
        echo "mlflow_server.sh add-user: no server of $DIR answers at $URL (start it first)" >&2
        exit 2
    fi
    pw=$(python -c "import secrets; print(secrets.token_urlsafe(18))")
    curl -sf -u "admin:$(secret admin_password)" -H "Content-Type: application/json" \
        -d "{\"username\": \"$name\", \"password\": \"$pw\"}" \
        "$URL/api/2.0/mlflow/users/create" >/dev/null ||
        { echo "mlflow_server.sh add-user: the server refused to create $name (exists?)" >&2; exit 1; }
    echo "export MLFLOW_TRACKING_USERNAME=$name MLFLOW_TRACKING_PASSWORD=$pw"
    ;;
stop)
    BIN=$(pg_bin)
    if server_running; then
        pid=$(cat "$DIR/mlflow.pid")
        kill -- -"$pid" 2>/dev/null || kill "$pid"
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.2; done
    fi
    rm -f "$DIR/mlflow.pid"
    if pg_running; then as_db_owner "$BIN/pg_ctl" -D "$PGDATA" -m fast -w stop >/dev/null; fi
    echo "MLflow server and PostgreSQL stopped (data kept in $DIR)"
    ;;
status)
    BIN=$(pg_bin)
    pg_running && echo "PostgreSQL: running on 127.0.0.1:$PG_PORT" || echo "PostgreSQL: stopped"
    if server_running && curl -sf "$URL/health" >/dev/null; then
        echo "MLflow server: $URL"
    else
        echo "MLflow server: stopped"
        exit 1
    fi
    ;;
*)
    echo "usage: scripts/mlflow_server.sh start|add-user NAME|status|stop" >&2
    exit 2
    ;;
esac

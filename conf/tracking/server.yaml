# A shared MLflow server: `scripts/mlflow_server.sh start` (PostgreSQL store, artifacts served
# through it, basic auth; docs/cluster.md, "A shared tracking server"). Log in with MLFLOW_TRACKING_USERNAME and
# MLFLOW_TRACKING_PASSWORD; runs are tagged with that login as their user.
name: server
uri: http://127.0.0.1:5000
experiment: trip_exp-${profile.name}-${data.name}
timeout_s: 60      # an unreachable server: give up after this long (all retries), naming it

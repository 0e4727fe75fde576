# MLflow in a sqlite file at the project root (null: sqlite:///<project root>/mlflow.db).
name: local
uri: null
experiment: trip_exp-${profile.name}-${data.name}
timeout_s: 60      # an unreachable server: give up after this long (all retries), naming it

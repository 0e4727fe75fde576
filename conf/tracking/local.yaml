# MLflow in a sqlite file at the project root (null: sqlite:///<project root>/mlflow.db).
name: local
uri: null
experiment: null   # null: trip_exp-<profile>-<data>
timeout_s: 60      # an unreachable server: give up after this long (all retries), naming it
system_metrics: ${profile.system_metrics}   # CPU, memory and GPU use, every 10 s (on for profile=paper)

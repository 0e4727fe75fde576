# A shared MLflow server, e.g. `mlflow server --host 127.0.0.1 --port 5000` (see README).
name: server
uri: http://127.0.0.1:5000
experiment: null   # null: trip_exp-<profile>-<data>
timeout_s: 60      # an unreachable server: give up after this long (all retries), naming it
system_metrics: ${profile.system_metrics}   # CPU, memory and GPU use, every 10 s (on for profile=paper)

# MLflow in a sqlite file at the project root (null: sqlite:///<project root>/mlflow.db).
name: local
uri: null
